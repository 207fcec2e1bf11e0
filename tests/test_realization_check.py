"""Every realization is checked against the direct solve (issue #16, Build 2).

The loss-factor and complex-constant stacks are realized through passive causal fits
over the stack's band; the realization, read back from the npz and evaluated with
plain numpy, must show the direct solve's transmissibility peaks (``ssstack frf``).
Exact realizations check at round-off, and a wrong one is flagged.
"""

from __future__ import annotations

import csv
import json
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from reduction.descriptor import DescriptorSystem, Verification
from ssstack import example, frequency_response, read_stack, realize
from ssstack.app.cli import main
from ssstack.model.errors import StackError
from ssstack.statespace.fitted import causality_floor, fit_springs, stack_band
from ssstack.io.stackfile import stack_from_dict
from ssstack.statespace.realization import RealizationError, RealizationWarning, check_grid, realize_with_fits, verify

FIXTURE = Path(__file__).parent / "data" / "two-body-eta.toml"


def _variant(tmp_path, kind: str) -> Path:
    """The 2-body fixture, or its eta = 0.1 and complex-constant ({re, im = re/10}) variants."""
    txt = FIXTURE.read_text()
    if kind == "eta0.1":
        txt = txt.replace("eta = [0.05, 0.05, 0.05]", "eta = [0.1, 0.1, 0.1]")
    elif kind == "complex":
        txt = txt.replace("eta = [0.05, 0.05, 0.05]\n", "")
        for key, k in (("kx", 1000.0), ("ky", 1000.0), ("kz", 5000.0)):
            txt = txt.replace(f"{key} = {k}", f"{key} = {{ re = {k}, im = {k / 10} }}")
    p = tmp_path / f"{kind}.toml"
    p.write_text(txt)
    return p


def _plain_numpy_frf(npz: Path, f_hz):
    """C (s E - A)^-1 B + D from the npz, one frequency at a time (not the package)."""
    z = np.load(npz, allow_pickle=False)
    E, A, B, C, D = (z[k] for k in "EABCD")
    H = np.empty((len(f_hz), C.shape[0], B.shape[1]), complex)
    for k, f in enumerate(f_hz):
        H[k] = C @ np.linalg.solve(2j * np.pi * f * E - A, B) + D
    return H, [str(x) for x in z["outputs"]], [str(x) for x in z["inputs"]]


def _frf_csv(path: Path):
    out = {}
    for r in csv.DictReader(path.open()):
        out.setdefault(r["tf"], []).append((float(r["freq_hz"]), complex(float(r["re"]), float(r["im"]))))
    return {k: (np.array([a for a, _ in v]), np.array([b for _, b in v])) for k, v in out.items()}


def _peak(f, h):
    k = int(np.argmax(np.abs(h)))
    return f[k], abs(h[k])


def _realize_and_compare(tmp_path, stack_file: Path, fmin: float, fmax: float, n: int = 1500):
    npz, js, frf_csv = tmp_path / "ss.npz", tmp_path / "ss.json", tmp_path / "frf.csv"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["ss", str(stack_file), "--out", str(npz), "--json"]) == 0
    info = json.loads(buf.getvalue())
    js.write_text(buf.getvalue())
    assert main(["frf", str(stack_file), "--fmin", str(fmin), "--fmax", str(fmax), "--n", str(n),
                 "--out", str(frf_csv)]) == 0
    ref = _frf_csv(frf_csv)
    f = next(iter(ref.values()))[0]
    H, outs, ins = _plain_numpy_frf(npz, f)
    return info, ref, f, H, outs, ins


@pytest.mark.parametrize("kind", ["eta0.05", "eta0.1", "complex"])
def test_loss_factor_stack_realization_shows_the_direct_solve_peaks(tmp_path, kind):
    path = FIXTURE if kind == "eta0.05" else _variant(tmp_path, kind)
    info, ref, f, H, outs, ins = _realize_and_compare(tmp_path, path, 0.3, 50.0)
    assert info["stable"]
    for key in ("max_error_vs_direct", "max_error_at_hz", "max_error_tf", "check_band_hz", "check_tolerance",
                "check_ok"):
        assert key in info
    assert info["check_ok"] and info["max_error_vs_direct"] <= info["check_tolerance"]
    # the fits: passive, DC sane, and at the causality floor of a flat loss over the modal frequencies
    for fit in info["fits"]:
        assert fit["passive"] and fit["stable"]
        assert abs(fit["dc_stiffness"] / fit["dc_reference"] - 1) < 0.4
        assert fit["modal_loss_error"] < 0.05
        assert fit["modal_storage_error"] <= 1.25 * fit["causality_floor"] + 0.005
    floor = max(fit["causality_floor"] for fit in info["fits"])
    for tf in ("z_cm/z_g", "x_cm/x_g"):
        o, i = outs.index(tf.split("/")[0]), ins.index(tf.split("/")[1])
        f_ss, m_ss = _peak(f, H[:, o, i])
        f_d, m_d = _peak(*ref[tf])
        assert abs(m_ss / m_d - 1) < 0.10, (tf, m_ss, m_d)
        # the frequency error of a peak is half the storage error at it: within 2 % when the
        # causality floor allows it (eta = 0.05: floor 3.4 %), within half the floor otherwise
        assert abs(f_ss / f_d - 1) < max(0.02, 0.5 * floor + 0.002), (tf, f_ss, f_d)
        if floor <= 0.04:
            assert abs(f_ss / f_d - 1) < 0.02


def test_the_direct_solve_peaks_are_what_the_fixture_says():
    """The reference itself: the z bounce of the upper body at 4.40 Hz, peak ~ 1/eta."""
    st = read_stack(FIXTURE)
    f = np.geomspace(3, 6, 3001)
    h = frequency_response(st, f).tf("z_cm/z_g")
    fp, mp = _peak(f, h)
    assert fp == pytest.approx(4.40, rel=0.01) and 15 < mp < 40


def _scale_stack(tmp_path) -> Path:
    """A 0.1 kg block on soft pads on a 1000 kg table on stiff pads, eta = 0.05: modes
    from ~1 Hz to ~50 Hz, masses and stiffnesses 4 and 6 orders of magnitude apart."""
    pads = []
    for name, lower, upper, z, r in (("t", "ground", "table", 0.0, 0.5), ("b", "table", "block", 0.2, 0.02)):
        for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
            pads.append(f'[[spring]]\nname = "{name}{k}"\ntype = "{name}pad"\nbetween = ["{lower}", "{upper}"]\n'
                        f"at = [{sx * r}, {sy * r}, {z}]\n")
    txt = f"""[stack]
name = "scales"
[spring_type.tpad]
kx = 2.5e6
ky = 2.5e6
kz = 1.0e7
eta = [0.05, 0.05, 0.05]
[spring_type.bpad]
kx = 0.8
ky = 0.8
kz = 3.0
eta = [0.05, 0.05, 0.05]
[[body]]
name = "table"
mass = 1000.0
shape = {{ type = "box", size = [1.2, 1.2, 0.2], center = [0, 0, 0.1] }}
[[body]]
name = "block"
mass = 0.1
shape = {{ type = "box", size = [0.05, 0.05, 0.05], center = [0, 0, 0.225] }}
{''.join(pads)}
[[excitation]]
name = "x_g"
ground = "x"
[[excitation]]
name = "z_g"
ground = "z"
[[sensor]]
name = "x_cm"
body = "block"
dof = "x"
[[sensor]]
name = "z_cm"
body = "block"
dof = "z"
[[sensor]]
name = "z_table"
body = "table"
dof = "z"
"""
    p = tmp_path / "scales.toml"
    p.write_text(txt)
    return p


def test_loss_factors_on_a_stack_of_very_different_scales(tmp_path):
    path = _scale_stack(tmp_path)
    sb = stack_band(read_stack(path))
    assert sb.modal_hz[0] < 2 and sb.modal_hz[-1] > 30      # both scales are in the band
    info, ref, f, H, outs, ins = _realize_and_compare(tmp_path, path, 0.05, 200.0, n=2000)
    assert info["stable"] and info["check_ok"]
    floor = max(fit["causality_floor"] for fit in info["fits"])
    for tf in ("z_cm/z_g", "x_cm/x_g", "z_table/z_g"):
        o, i = outs.index(tf.split("/")[0]), ins.index(tf.split("/")[1])
        f_ss, m_ss = _peak(f, H[:, o, i])
        f_d, m_d = _peak(*ref[tf])
        assert abs(m_ss / m_d - 1) < 0.10, (tf, m_ss, m_d)
        assert abs(f_ss / f_d - 1) < max(0.02, 0.5 * floor + 0.002), (tf, f_ss, f_d)


@pytest.mark.parametrize("name", ["40m-cubes", "40m-cars"])
def test_exact_realizations_check_at_round_off(name):
    sys_ = realize(example(name))
    v = sys_.verification
    assert isinstance(v, Verification) and v.ok and v.max_error < 1e-8
    assert v.n_points <= 400 and v.fmin_hz < v.fmax_hz
    assert v.at.split("/")[0] in sys_.outputs and v.at.split("/")[1] in sys_.inputs


def test_a_perturbed_realization_is_flagged():
    st = example("40m-cubes")
    sys_ = realize(st)
    A = sys_.A.copy()
    n = st.n_dofs
    A[n:n + 6, :n] *= 1.001         # the first body's stiffness rows 0.1 % off
    bad = DescriptorSystem(sys_.E, A, sys_.B, sys_.C, sys_.D, sys_.states, sys_.inputs, sys_.outputs, sys_.plan)
    sb = stack_band(st)
    v = verify(bad, st, sb, 1e-6)
    assert not v.ok and v.max_error > 1e-4
    assert verify(sys_, st, sb, 1e-6).ok


def test_a_fit_forced_to_order_one_warns_and_strict_refuses():
    st = read_stack(FIXTURE)
    with pytest.warns(RealizationWarning, match=r"TF \S+/\S+ at [0-9.]+ Hz"):
        sys_, fits = realize_with_fits(st, fit_order=1)
    assert not sys_.verification.ok and sys_.verification.max_error > sys_.verification.tolerance
    with pytest.raises(RealizationError, match=r"differs from the direct solve by .* of the peak of TF .* Hz"):
        realize(st, fit_order=1, strict=True)


def test_ss_strict_refuses_with_one_line(tmp_path, capsys):
    assert main(["ss", str(FIXTURE), "--fit-order", "1", "--strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssstack: error:") and "Hz" in err[0]


def test_verification_survives_npz_and_is_dropped_by_derived_systems(tmp_path):
    sys_ = realize(example("40m-cubes"))
    p = tmp_path / "s.npz"
    sys_.to_npz(p)
    back = DescriptorSystem.from_npz(p)
    assert back.verification == sys_.verification
    assert sys_.select(inputs=["x_g"]).verification is None
    plain = realize(example("40m-cubes"), check=False)
    assert plain.verification is None
    with np.load(p, allow_pickle=False) as z:
        assert json.loads(str(z["verification_json"]))["ok"] is True


def test_the_band_comes_from_the_modes_or_the_user():
    st = read_stack(FIXTURE)
    sb = stack_band(st)
    assert sb.source == "modes"
    assert sb.fmin_hz == pytest.approx(sb.modal_hz[0] / 10) and sb.fmax_hz == pytest.approx(sb.modal_hz[-1] * 10)
    user = stack_band(st, (1.0, 10.0))
    assert user.source == "user" and all(1 <= f <= 10 for f in user.modal_hz)
    with pytest.raises(StackError, match="band needs 0 < fmin < fmax"):
        stack_band(st, (10.0, 1.0))
    with pytest.raises(StackError, match="tolerance must be > 0"):
        realize(st, tolerance=-1.0)
    g = check_grid(sb)
    assert len(g) <= 400 and g.min() >= sb.fmin_hz and g.max() <= sb.fmax_hz
    # the grid resolves every lightly damped peak: points within one half-power bandwidth
    for fm, z in zip(sb.modal_hz, sb.damping):
        assert np.min(np.abs(g - fm)) < 2 * z * fm


def test_causality_floor_is_the_kramers_kronig_half_range():
    f = np.array([1.0, 10.0])
    assert causality_floor(f, np.full(2, 1 + 0.1j)) == pytest.approx(0.1 / np.pi * np.log(10))
    assert causality_floor(f, np.full(2, 1 + 0j)) == 0.0


def test_fits_say_when_the_target_cannot_be_met():
    st = read_stack(FIXTURE)
    _, fits = fit_springs(st)
    for ft in fits:
        assert not ft.met and ft.floor > ft.target         # 3.4 % > 2 %: the floor, said
        assert any("causality floor" in n for n in ft.notes)
        assert ft.modal_storage_error <= 1.25 * ft.floor + 0.005
    # a small loss has a floor below the target: the target is met
    txt = FIXTURE.read_text().replace("eta = [0.05, 0.05, 0.05]", "eta = [0.01, 0.01, 0.01]")
    small = stack_from_dict(tomllib.loads(txt))
    _, fits = fit_springs(small)
    assert all(ft.met and ft.modal_storage_error <= 0.02 and ft.modal_loss_error <= 0.02 for ft in fits)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RealizationWarning)
        assert realize(small).verification.ok
