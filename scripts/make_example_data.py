"""Make the bundled measured-style data sets (SYNTHETIC: not measurements).

Each is a truth stack, a bundled example extended by effects the seeds report, "measured"
by :func:`ssstack.diagnosis.synthetic.measure` (complex noise, coherence) and written as a long CSV
with its provenance in ``#`` comment lines:

* ``40m-cubes-air.csv``: the 40 m stack with silicone cubes in air: two horseshoe internal
  resonances below the acoustic floor's reach (65 Hz, horseshoe1, z; 105 Hz, horseshoe2, z)
  and acoustic pickup at -75 dB (40m-stack-characterization.txt, section 3: "a constant
  -75 dB plateau due to acoustic pick-up" above 60 Hz).
* ``40m-cubes-vacuum.csv``: the same stack in vacuum, no pickup, only a -150 dB sensor
  floor, so internal resonances at 270 Hz (horseshoe1, z) and 420 Hz (horseshoe2, z) show
  (the report's Fig. 8.4: "features due to the horseshoe resonances around 270, 300, 420
  and 430 Hz").
* ``single-stage-viton-damping.csv``: the single-stage platform whose VITON dissipates 1.8
  times what Table 1 says (the seed: "damping underestimated").

Run from the repository root: ``python scripts/make_example_data.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ssstack import example
from ssstack.diagnosis import synthetic as syn
OUT = Path(__file__).resolve().parent.parent / "ssstack" / "data" / "measured"
TFS_40M = ["x_cm/x_g", "x_cm/z_g", "z_cm/z_g", "z_cm/x_g", "y_cm/x_g", "y_cm/z_g", "x_edge/z_g", "z_edge/z_g",
           "x_edge/x_g"]
TFS_SS = ["x_corner/fx_corner", "y_corner/fy_corner", "z_corner/fz_corner", "x_cm/x_g", "z_cm/z_g"]
HEAD = "SYNTHETIC data, not a measurement: made by scripts/make_example_data.py (ssstack.diagnosis.synthetic) from"


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    f = np.geomspace(1, 1000, 800)
    st = example("40m-cubes")
    air = syn.rattler(syn.rattler(st, "horseshoe1", 65.0, 0.015, 0.40, "z"), "horseshoe2", 105.0, 0.01, 0.35, "z")
    d = syn.measure(air, TFS_40M, f, noise=0.02, rng=2026, acoustic=(10 ** (-75 / 20), None))
    d.to_csv(OUT / "40m-cubes-air.csv", [
        f"{HEAD} 40m-cubes with internal resonances 65 Hz (horseshoe1 z, 0.40 kg, zeta 0.015) and",
        "105 Hz (horseshoe2 z, 0.35 kg, zeta 0.01), acoustic pickup of level 10^(-75/20) (random phase), 2% noise."])
    vac = syn.rattler(syn.rattler(st, "horseshoe1", 270.0, 0.01, 0.40, "z"), "horseshoe2", 420.0, 0.01, 0.35, "z")
    d = syn.measure(vac, TFS_40M, f, noise=0.02, rng=2027, acoustic=(10 ** (-150 / 20), None))
    d.to_csv(OUT / "40m-cubes-vacuum.csv", [
        f"{HEAD} 40m-cubes in vacuum with internal resonances 270 Hz (horseshoe1 z, 0.40 kg, zeta 0.01) and",
        "420 Hz (horseshoe2 z, 0.35 kg, zeta 0.01), a sensor floor of 10^(-150/20), 2% noise."])
    ss = example("single-stage-viton")
    d = syn.measure(syn.scaled_elastomers(ss, 1.0, 1.8), TFS_SS, np.geomspace(0.5, 300, 600), noise=0.02, rng=2028)
    d.to_csv(OUT / "single-stage-viton-damping.csv", [
        f"{HEAD} single-stage-viton whose VITON dissipates 1.8 x Table 1 (imaginary part x 1.8), 2% noise."])
    print(f"wrote {', '.join(sorted(p.name for p in OUT.glob('*.csv')))} in {OUT}")


if __name__ == "__main__":
    main()
