"""The causality floor of a flat loss, and the fits reaching it (docs/state-space.md).

For the 2-body fixture (tests/data/two-body-eta.toml) with eta = 0.05 and 0.1 (and the
complex constant re + i re/10), prints per fitted stiffness: the floors (at the modal
frequencies and over the band), the fit's order, its storage and loss errors at the modal
frequencies and over the band, its DC stiffness; and the realization's z/z and x/x
transmissibility peaks against the direct solve. Run: ``python scripts/causality_floor.py``.
"""

from __future__ import annotations

import tomllib
import warnings
from pathlib import Path

import numpy as np

from ssstack import frequency_response
from ssstack.statespace.fitted import causality_floor
from ssstack.statespace.realization import realize_with_fits
from ssstack.io.stackfile import stack_from_dict

FIXTURE = Path(__file__).resolve().parent.parent / "tests" / "data" / "two-body-eta.toml"


def variants():
    txt = FIXTURE.read_text()
    yield "eta = 0.05", txt
    yield "eta = 0.1", txt.replace("eta = [0.05, 0.05, 0.05]", "eta = [0.1, 0.1, 0.1]")
    c = txt.replace("eta = [0.05, 0.05, 0.05]\n", "")
    for key, k in (("kx", 1000.0), ("ky", 1000.0), ("kz", 5000.0)):
        c = c.replace(f"{key} = {k}", f"{key} = {{ re = {k}, im = {k / 10} }}")
    yield "re + i re/10", c


def main():
    print("| case | floor at modes | floor over band | order | storage at modes | loss at modes | "
          "storage over band | loss over band | DC / k | x/x peak: mag, freq | z/z peak: mag, freq | check |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    f = np.geomspace(0.3, 50, 6000)
    for name, txt in variants():
        st = stack_from_dict(tomllib.loads(txt))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sys_, fits = realize_with_fits(st)
        ft = fits[0]
        r = ft.result
        H = r.model.at(r.freq_hz)
        band_st = np.max(np.abs(H.real - r.data.real) / np.abs(r.data.real))
        band_ls = np.max(np.abs(H.imag - r.data.imag) / np.abs(r.data.imag))
        Hs, R = sys_.freqresp(f), frequency_response(st, f).values
        peaks = []
        for tf in ("x_cm/x_g", "z_cm/z_g"):
            o, i = sys_.outputs.index(tf.split("/")[0]), sys_.inputs.index(tf.split("/")[1])
            a, b = np.abs(Hs[:, o, i]), np.abs(R[:, o, i])
            peaks.append(f"{a.max() / b.max() - 1:+.1%}, {f[a.argmax()] / f[b.argmax()] - 1:+.1%}")
        v = sys_.verification
        print(f"| {name} | {ft.floor:.2%} | {causality_floor(r.freq_hz, r.data):.2%} | {r.order} | "
              f"{ft.modal_storage_error:.2%} | {ft.modal_loss_error:.2%} | {band_st:.1%} | {band_ls:.1%} | "
              f"{ft.dc_stiffness / ft.dc_reference:.3f} | {peaks[0]} | {peaks[1]} | "
              f"{v.max_error:.2f} at {v.at_hz:.3g} Hz ({v.at}) |")


if __name__ == "__main__":
    main()
