"""Diagnosis: hide an effect in synthetic data, require the diagnosis to name it and recover it.

The truth is built by :mod:`ssstack.diagnosis.synthetic`, which applies each effect to the physics in
its own way (a rattling body on three springs, a heavy support body, random-phase pickup,
tabulated elastomers, a solved-and-superposed tilted drive) and never calls the
diagnosis's extension code. Parameters are drawn from wide physical ranges with seeded
generators; complex noise 1-3%. Tolerances as the issue sets them: frequencies within 2%,
factors (and levels) within 10%; offsets within 15%.
"""

import numpy as np
import pytest

from ssstack import example
from ssstack.diagnosis import synthetic as syn
from ssstack.diagnosis.diagnose import diagnose

TFS_40M = ["x_cm/x_g", "x_cm/z_g", "z_cm/z_g", "z_cm/x_g", "y_cm/x_g", "y_cm/z_g", "x_edge/z_g", "z_edge/z_g",
           "x_edge/x_g"]
TFS_SS = ["x_corner/fx_corner", "z_corner/fz_corner", "y_corner/fy_corner", "x_cm/x_g", "z_cm/z_g"]
F_40M = np.geomspace(1, 1000, 600)
F_SS = np.geomspace(0.5, 300, 500)


def _run(stack, truth_fn, tfs, f, seed, **measure):
    rng = np.random.default_rng(seed)
    truth, expect = truth_fn(stack, rng)
    data = syn.measure(truth, tfs, f, noise=rng.uniform(0.01, 0.03), rng=rng, **measure)
    return diagnose(stack, data), expect


def _only(d, cause):
    causes = [f.cause for f in d.findings]
    assert causes == [cause], f"expected [{cause}], found {[(f.cause, f.parameters) for f in d.findings]}"
    assert d.findings[0].gain_db > 0 and d.error_after_db < d.error_before_db
    return d.findings[0].parameters


def _sign(rng):
    return 1.0 if rng.random() < 0.5 else -1.0


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_internal_resonance_is_found(seed):
    def truth(st, rng):
        body = ["horseshoe1", "horseshoe2", "top"][int(rng.integers(3))]
        f0 = float(rng.uniform(60, 400))
        m = float(rng.uniform(0.04, 0.08)) * st.body(body).mass
        return syn.rattler(st, body, f0, float(rng.uniform(0.005, 0.02)), m, "z"), (body, f0)
    d, (body, f0) = _run(example("40m-cubes"), truth, TFS_40M, F_40M, seed)
    p = _only(d, "internal_resonance")
    assert p["frequency_hz"] == pytest.approx(f0, rel=0.02)
    assert p["body"] == body and p["direction"] == "z"


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_noise_floor_is_found(seed):
    rng = np.random.default_rng(seed)
    level = 10 ** rng.uniform(-4.3, -3.3)
    st = example("40m-cubes")
    data = syn.measure(st, TFS_40M, F_40M, noise=rng.uniform(0.01, 0.03), rng=rng, acoustic=(level, None))
    p = _only(diagnose(st, data), "noise_floor")
    assert p["level"] == pytest.approx(level, rel=0.1)


@pytest.mark.parametrize("name,seed", [("40m-cubes", 31), ("40m-cars", 32), ("40m-cubes", 33)])
def test_stiffness_scale_is_found(name, seed):
    def truth(st, rng):
        k = float(rng.uniform(0.6, 0.85) if rng.random() < 0.5 else rng.uniform(1.2, 1.7))
        return syn.scaled_elastomers(st, k), k
    d, k = _run(example(name), truth, TFS_40M, F_40M, seed)
    assert _only(d, "stiffness_scale")["factor"] == pytest.approx(k, rel=0.1)


@pytest.mark.parametrize("name,seed", [("single-stage-viton", 41), ("single-stage-viton", 42), ("40m-cubes", 43)])
def test_damping_scale_is_found(name, seed):
    def truth(st, rng):
        k = float(rng.uniform(1.5, 2.5) if rng.random() < 0.6 else rng.uniform(0.5, 0.7))
        return syn.scaled_elastomers(st, 1.0, k), k
    tfs, f = (TFS_SS, F_SS) if name == "single-stage-viton" else (TFS_40M, F_40M)
    d, k = _run(example(name), truth, tfs, f, seed)
    assert _only(d, "damping_scale")["factor"] == pytest.approx(k, rel=0.1)


@pytest.mark.parametrize("seed", [51, 52, 53])
def test_spring_nonuniformity_is_found(seed):
    def truth(st, rng):
        pad = st.springs[int(rng.integers(len(st.springs)))].name
        k = float(rng.uniform(1.3, 1.8) if rng.random() < 0.5 else rng.uniform(0.5, 0.75))
        return syn.scaled_elastomers(st, k, springs={pad}), (pad, k)
    d, (pad, k) = _run(example("40m-cubes"), truth, TFS_40M, F_40M, seed)
    p = _only(d, "spring_nonuniformity")
    assert p["spring"] == pad and p["factor"] == pytest.approx(k, rel=0.1)


@pytest.mark.parametrize("seed", [61, 62, 63])
def test_cm_offset_is_found(seed):
    def truth(st, rng):
        body = ["horseshoe1", "horseshoe2", "top"][int(rng.integers(3))]
        off = np.zeros(3)
        off[0] = _sign(rng) * rng.uniform(0.005, 0.015)
        return syn.moved_cm(st, body, off), (body, off)
    d, (body, off) = _run(example("40m-cubes"), truth, TFS_40M, F_40M, seed)
    p = _only(d, "cm_offset")
    assert p["body"] == body
    assert np.linalg.norm(np.subtract(p["offset_m"], off)) <= 0.15 * np.linalg.norm(off)


@pytest.mark.parametrize("seed", [71, 72, 73])
def test_sensor_offset_is_found(seed):
    def truth(st, rng):
        sensor, axis = [("x_cm", 2), ("z_cm", 0), ("x_edge", 2), ("z_edge", 0)][int(rng.integers(4))]
        off = np.zeros(3)
        off[axis] = _sign(rng) * rng.uniform(0.01, 0.03)
        return syn.moved_sensor(st, sensor, off), (sensor, off)
    d, (sensor, off) = _run(example("40m-cubes"), truth, TFS_40M, F_40M, seed)
    p = _only(d, "sensor_offset")
    assert p["sensor"] == sensor
    assert np.linalg.norm(np.subtract(p["offset_m"], off)) <= 0.15 * np.linalg.norm(off)


@pytest.mark.parametrize("seed", [81, 82, 83])
def test_support_resonance_is_found(seed):
    def truth(st, rng):
        f0 = float(rng.uniform(20, 80))
        return syn.support(st, f0, float(rng.uniform(0.02, 0.08))), f0
    d, f0 = _run(example("40m-cubes"), truth, TFS_40M, F_40M, seed)
    assert _only(d, "support_resonance")["frequency_hz"] == pytest.approx(f0, rel=0.02)


@pytest.mark.parametrize("seed", [91, 92, 93])
def test_drive_cross_coupling_is_found(seed):
    rng = np.random.default_rng(seed)
    e, into = [("z_g", "x_g"), ("x_g", "z_g")][int(rng.integers(2))]
    k = _sign(rng) * rng.uniform(0.02, 0.1)
    st = example("40m-cubes")
    data = syn.measure(st, TFS_40M, F_40M, noise=rng.uniform(0.01, 0.03), rng=rng, cross=[(e, into, k)])
    p = _only(diagnose(st, data), "drive_cross_coupling")
    assert (p["excitation"], p["into"]) == (e, into) and p["factor"] == pytest.approx(k, rel=0.1)


@pytest.mark.parametrize("seed", [101, 102, 103])
def test_base_rocking_is_found(seed):
    rng = np.random.default_rng(seed)
    a = _sign(rng) * rng.uniform(0.2, 1.0)
    st = example("40m-cubes")
    data = syn.measure(st, TFS_40M, F_40M, noise=rng.uniform(0.01, 0.03), rng=rng, cross=[("x_g", "ry_g", a)])
    p = _only(diagnose(st, data), "base_rocking")
    assert p["excitation"] == "x_g" and p["factor"] == pytest.approx(a, rel=0.1)


def test_two_effects_internal_resonance_under_an_acoustic_floor():
    st = example("40m-cubes")
    truth = syn.rattler(st, "horseshoe1", 65.0, 0.015, 0.4, "z")
    data = syn.measure(truth, TFS_40M, F_40M, noise=0.02, rng=5, acoustic=(10 ** (-75 / 20), None))
    d = diagnose(st, data)
    found = {f.cause: f.parameters for f in d.findings}
    assert set(found) == {"noise_floor", "internal_resonance"}
    assert found["noise_floor"]["level"] == pytest.approx(10 ** (-75 / 20), rel=0.1)
    assert found["internal_resonance"]["frequency_hz"] == pytest.approx(65.0, rel=0.02)


def test_two_effects_stiffness_and_cross_coupling():
    st = example("40m-cubes")
    data = syn.measure(syn.scaled_elastomers(st, 1.4), TFS_40M, F_40M, noise=0.02, rng=6,
                       cross=[("z_g", "x_g", 0.04)])
    d = diagnose(st, data)
    found = {f.cause: f.parameters for f in d.findings}
    assert set(found) == {"stiffness_scale", "drive_cross_coupling"}
    assert found["stiffness_scale"]["factor"] == pytest.approx(1.4, rel=0.1)
    assert found["drive_cross_coupling"]["factor"] == pytest.approx(0.04, rel=0.1)


def test_two_effects_support_resonance_and_a_soft_pad():
    st = example("40m-cubes")
    truth = syn.scaled_elastomers(syn.support(st, 45.0, 0.04), 0.6, springs={"pad31"})
    data = syn.measure(truth, TFS_40M, F_40M, noise=0.015, rng=7)
    d = diagnose(st, data)
    found = {f.cause: f.parameters for f in d.findings}
    assert set(found) == {"support_resonance", "spring_nonuniformity"}
    assert found["support_resonance"]["frequency_hz"] == pytest.approx(45.0, rel=0.02)
    assert found["spring_nonuniformity"]["spring"] == "pad31"
    assert found["spring_nonuniformity"]["factor"] == pytest.approx(0.6, rel=0.1)


@pytest.mark.parametrize("name,seed", [("40m-cubes", 1), ("40m-cars", 2), ("single-stage-viton", 3)])
def test_clean_data_gives_no_finding(name, seed):
    st = example(name)
    tfs, f = (TFS_SS, F_SS) if name == "single-stage-viton" else (TFS_40M, F_40M)
    data = syn.measure(st, tfs, f, noise=0.03, rng=seed)
    d = diagnose(st, data)
    assert d.findings == (), [(x.cause, x.parameters) for x in d.findings]
    assert d.error_after_db == d.error_before_db


def test_uncertainties_are_consistent_with_the_error():
    """The stiffness factor's standard error: the truth lies within 5 sigma, and sigma is small."""
    st = example("40m-cubes")
    data = syn.measure(syn.scaled_elastomers(st, 1.3), TFS_40M, F_40M, noise=0.02, rng=9)
    f = diagnose(st, data).findings[0]
    sd = f.uncertainties["factor"]
    assert 0 < sd < 0.01 and abs(f.parameters["factor"] - 1.3) < 5 * sd + 1e-3


COH_PATTERNS = ["uniform", "alternating", "random", "half at 1e-3"]


def _scaled_viton(pattern, factor, n=301):
    """single-stage-viton's own TFs times ``factor`` (no noise), with a coherence ``pattern``."""
    from ssstack import frequency_response
    from ssstack.io.measured import MeasuredData, MeasuredTF
    st = example("single-stage-viton")
    f = np.geomspace(0.5, 300, n)
    frf = frequency_response(st, f)
    rng = np.random.default_rng(5)
    coh = {"uniform": np.full(n, 0.9), "alternating": np.where(np.arange(n) % 2, 1.0, 0.5),
           "random": rng.uniform(0.05, 1.0, n), "half at 1e-3": np.where(np.arange(n) < n // 2, 1e-3, 0.99)}[pattern]
    tfs = []
    for name in ("x_corner/fx_corner", "z_corner/fz_corner", "x_cm/x_g", "z_cm/z_g"):
        s, e = name.split("/")
        H = frf.values[:, frf.outputs.index(s), frf.inputs.index(e)]
        tfs.append(MeasuredTF(name, s, e, f.copy(), factor * H, np.roll(coh, len(tfs))))
    return st, MeasuredData(tuple(tfs), "scaled")


@pytest.mark.parametrize("pattern", COH_PATTERNS)
def test_error_measures_are_one_weighted_mean_whatever_the_coherence(pattern):
    """Data exactly 0.5 x the model: every error measure is 20 log10 2 = 6.0206 dB, whatever the
    coherence pattern (the held-out mean square is normalised by its own points' weights)."""
    from ssstack.diagnosis.compare import compare
    st, data = _scaled_viton(pattern, 0.5)
    exact = 20 * np.log10(2.0)      # to 1e-5: both sides carry the 1e-10 zero floor of the residual
    d = diagnose(st, data, max_findings=0)
    assert d.findings == ()
    assert d.error_before_db == pytest.approx(exact, rel=1e-5)
    assert d.error_after_db == pytest.approx(exact, rel=1e-5)
    for v in (*d.per_tf_before_db.values(), *d.per_tf_after_db.values()):
        assert v == pytest.approx(exact, rel=1e-5)
    c = compare(st, data)
    assert c.rms_db == pytest.approx(exact, rel=1e-5)
    assert all(t.rms_db == pytest.approx(exact, rel=1e-5) for t in c.tfs)


@pytest.mark.parametrize("pattern", ["random", "half at 1e-3"])
def test_half_the_model_is_one_calibration_finding(pattern):
    """Data exactly 0.5 x the model (the issue's case: once explained as base rocking): one
    finding, a calibration of every TF, factor 0.5 within 2%, with the data's 6.02 dB gained."""
    st, data = _scaled_viton(pattern, 0.5, n=201)
    d = diagnose(st, data)
    p = _only(d, "calibration")
    assert p["factor"] == pytest.approx(0.5, rel=0.02) and p["sensor"] == "all"
    assert d.findings[0].gain_db == pytest.approx(20 * np.log10(2.0), abs=0.05)


def test_a_unit_label_off_by_a_thousand_is_a_calibration(tmp_path):
    """The model's TFs written in SI but labelled mm/m and mm/N: the reader converts them to
    1e-3 of the truth, and the diagnosis names a calibration of 1e-3 (within 2%), not stiffness
    and damping."""
    from ssstack.io.measured import read_csv
    st, data = _scaled_viton("uniform", 1.0, n=201)
    rows = ["tf,freq_hz,re,im,coherence,unit"]
    for t in data.tfs:
        unit = "mm/m" if t.excitation.endswith("_g") else "mm/N"
        rows += [f"{t.name},{float(f)!r},{float(h.real)!r},{float(h.imag)!r},{float(c)!r},{unit}"
                 for f, h, c in zip(t.freq_hz, t.values, t.coherence)]
    p = tmp_path / "labelled.csv"
    p.write_text("\n".join(rows) + "\n")
    d = diagnose(st, read_csv(p, st))
    assert _only(d, "calibration")["factor"] == pytest.approx(1e-3, rel=0.02)


def test_weighted_mean_is_normalised_by_its_own_points():
    from ssstack.diagnosis.compare import weighted_mean
    x = np.array([1.0, 4.0, 9.0, 16.0])
    w = np.array([0.5, 1.0, 0.5, 1.0])
    assert weighted_mean(x, w) == pytest.approx((0.5 + 4 + 4.5 + 16) / 3.0)
    assert weighted_mean(x[::2], w[::2]) == pytest.approx(5.0)     # a subset: its own weight sum
    assert np.isnan(weighted_mean(x, np.zeros(4))) and np.isnan(weighted_mean([], []))


def test_floor_levels_combine_as_the_prediction_does():
    from ssstack.model import extensions as fx
    from ssstack.diagnosis.diagnose import floor_levels
    effs = (fx.NoiseFloor(1e-4, ("a/b",)), fx.NoiseFloor(3e-4, ()), fx.NoiseFloor(5e-4, ("c/d",)))
    lv = floor_levels(effs, ("a/b", "c/d", "e/f"))
    assert lv == {"a/b": 3e-4, "c/d": 5e-4, "e/f": 3e-4}
    # the prediction's floor: NoiseFloor.measure in turn gives max(|H|, levels)
    H = np.array([1e-5 + 0j, 1e-3 + 0j])
    out = H
    for e in effs:
        out = e.measure("a/b", None, out, None)
    np.testing.assert_allclose(np.abs(out), np.maximum(np.abs(H), lv["a/b"]))


# -- issue 18: causes that scale with the stack, effects anywhere on a body, calibration ------

from ssstack.diagnosis import hidden  # noqa: E402
from ssstack.model import extensions as fx  # noqa: E402


def _only_hidden(st, c):
    d = diagnose(st, c.data)
    causes = [(f.cause, f.parameters) for f in d.findings]
    if c.cause is None:
        assert d.findings == (), causes
        return d
    assert [f.cause for f in d.findings] == [c.cause], (c.truth, causes)
    assert c.check(d.findings[0].parameters), (c.truth, causes)
    assert all(f.gain_db > 0 for f in d.findings)
    return d


@pytest.mark.parametrize("seed", [181, 182, 183])
def test_calibration_of_one_sensor_is_found(seed):
    """A sensor read 0.3-3 times its true gain (single-stage-viton, force and ground drives)."""
    st = example("single-stage-viton")
    _only_hidden(st, hidden.case(st, "calibration", seed))


@pytest.mark.parametrize("seed", [184, 185])
def test_a_floor_that_rises_in_has_its_plateau_within_1_db(seed):
    """Pickup that grows in below an onset inside the band (a hard knee, not the diagnosis's
    smooth form): the plateau level within 1 dB, the onset found in the band."""
    rng = np.random.default_rng(seed)
    st = example("40m-cubes")
    level, onset = 10 ** rng.uniform(-4.0, -3.5), float(rng.uniform(40, 200))
    data = syn.measure(st, TFS_40M, F_40M, noise=0.02, rng=rng, acoustic=(level, None, onset, float(rng.uniform(1.5, 3))))
    p = _only(diagnose(st, data), "noise_floor")
    assert abs(20 * np.log10(p["level"] / level)) < 1.0
    assert F_40M[0] < p["onset_hz"] < F_40M[-1]


def test_an_internal_mode_at_a_corner_of_the_table():
    """The issue's case: a mode hung at a corner of the optical table (it couples rocking) is
    found on that corner's line of action, frequency within 2%, modal mass within 25% (a z mode's
    height along its own direction moves no moment arm: the data cannot see it)."""
    from ssstack.diagnosis.geometry import corners
    st = example("single-stage-viton")
    corner = corners(st, "table")[5]
    truth = syn.rattler(st, "table", 60.0, 0.01, 0.05 * st.body("table").mass, "z", point=corner)
    f = np.geomspace(*hidden.band(st), 500)
    data = syn.measure(truth, hidden.default_tfs(st), f, noise=0.02, rng=8)
    p = _only(diagnose(st, data), "internal_resonance")
    assert p["frequency_hz"] == pytest.approx(60.0, rel=0.02)
    assert p["modal_mass_kg"] == pytest.approx(0.05 * st.body("table").mass, rel=0.25)
    assert p["direction"] == "z"
    np.testing.assert_allclose(p["at_m"][:2], corner[:2], atol=1e-9)


@pytest.mark.parametrize("kind", ["deep floor", "mode above"])
def test_effects_the_data_cannot_see_give_no_finding(kind):
    st = example("single-stage-viton")
    _only_hidden(st, hidden.invisible_case(st, kind, 186))


STACKS = ("40m-cubes", "40m-cars", "single-stage-viton", "mit-stack-a")


def _stack_case(name, cause, k=0):
    """The seeded case ``k`` of ``cause`` on a bundled stack (the benchmark's seeds)."""
    st = example(name)
    return st, hidden.case(st, cause, 10000 * STACKS.index(name) + 100 * hidden.CAUSES.index(cause) + k)


@pytest.mark.parametrize("cause", hidden.CAUSES)
def test_hidden_effect_on_the_table(cause):
    """Every cause hidden on single-stage-viton (force-driven receptances and ground drives),
    ranges proportional to the table: the hidden cause the only finding, its parameter in
    tolerance (or no finding when the data cannot see it)."""
    _only_hidden(*_stack_case("single-stage-viton", cause))


@pytest.mark.parametrize("name,cause", [("40m-cars", "drive_cross_coupling"), ("40m-cubes", "internal_resonance"),
                                        ("40m-cars", "base_rocking"), ("mit-stack-a", "cm_offset")])
def test_hidden_effect_on_the_multi_stage_stacks(name, cause):
    """A few of the every-stack cases in the default suite, among them the ones that once
    failed: a drive error on a drive the data measure, a mode at a pad point of the top, a CM
    offset of one leg mass of the ten-body stack (whose zero-by-symmetry TFs once pulled the
    noise estimate to zero)."""
    _only_hidden(*_stack_case(name, cause))


@pytest.mark.parametrize("name,cause,k", [("mit-stack-a", "sensor_offset", 1), ("40m-cars", "internal_resonance", 1),
                                          ("mit-stack-a", "internal_resonance", 2)])
def test_every_stack_cases_that_once_failed(name, cause, k):
    """Slow cases that failed before: a sensor offset of mit-stack-a's x_top along z (its
    y component, a yaw lever no drive excites, ran away to -5.3 m before offsets had a prior and
    hard limits; now reported among ``unobserved_axes``), a heavy corner mode of the 40m-cars top
    at 329.6 Hz started from the rigid resonance it moved to 133 Hz (fitted 2.5% off, at a widened
    range's edge, before a mode that leaves its band was searched on every fit frequency), and a
    343.7 Hz mode of a mit-stack-a leg along y that changes the TFs the model resolves by 1 dB at
    0.18 dB of noise (under a fixed 3 dB feature threshold: nanometre CM offsets fitted the
    symmetry-zero TFs instead)."""
    d = _only_hidden(*_stack_case(name, cause, k))
    if cause == "sensor_offset":
        assert d.findings[0].parameters["unobserved_axes"] == ["y"]


def test_a_mode_above_the_band_of_the_ten_body_stack_gives_no_finding():
    """mit-stack-a's mode four times above the band changes the TFs the model resolves by 1e-8
    (0.000 dB) and breaks the three-fold symmetry only at 1e-9 of the largest TF, which no
    material asymmetry of the catalogue makes (nanometre offsets had fitted it): no finding."""
    st = example("mit-stack-a")
    _only_hidden(st, hidden.invisible_case(st, "mode above", 10000 * STACKS.index("mit-stack-a") + 99))


def test_offsets_have_a_prior_and_hard_limits_from_the_body():
    """An offset's range is widened at most to its body's size (a CM) or twice it (a sensor), and
    its prior (one body size) pins a direction the data cannot see: the prior residual of a
    2-body-size offset is 2 noise units per component."""
    from ssstack.diagnosis.candidates import OFFSET_LIMIT, candidates, prior_residual
    from ssstack.diagnosis.features import Features
    from ssstack.diagnosis.geometry import body_size
    from ssstack.diagnosis.problem import build_problem
    st = example("single-stage-viton")
    data = syn.measure(st, hidden.default_tfs(st), np.geomspace(*hidden.band(st), 40), noise=0.0, rng=1)
    cands = candidates(build_problem(st, data), st, Features((), (), ()), set())
    size = body_size(st, "table")
    cm = next(c for c in cands if c.cause == "cm_offset")
    so = next(c for c in cands if c.cause == "sensor_offset")
    np.testing.assert_allclose(cm.hard_upper, OFFSET_LIMIT["cm_offset"] * size)
    np.testing.assert_allclose(so.hard_lower, -OFFSET_LIMIT["sensor_offset"] * size)
    np.testing.assert_allclose(prior_residual(cm, np.full(3, 2 * size), 0.5), np.full(3, 2 * 0.5))


@pytest.mark.slow
@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize("name", STACKS)
@pytest.mark.parametrize("cause", hidden.CAUSES)
def test_hidden_effect_on_every_bundled_stack(name, cause, k):
    """Every cause on every bundled stack, three seeds, ranges proportional to the stack
    (minutes: slow; seed 0 of each is the benchmark's case)."""
    _only_hidden(*_stack_case(name, cause, k))


def test_effects_the_data_do_not_measure_are_known_invisible():
    """The generator computes what the data can see: a drive error of a drive no TF measures,
    or a sensor offset along the sensor's own direction, has zero visibility (the case then
    expects no finding); the same drive error on a measured drive is visible."""
    st = example("40m-cars")
    f = np.geomspace(*hidden.band(st), 200)
    tfs = ["x_cm/x_g", "z_cm/x_g"]
    assert hidden.visibility(st, st, tfs, f, 0.02, {"cross": [("z_g", "y_g", 0.1)]}) < 1e-12
    assert hidden.visibility(st, st, tfs, f, 0.02, {"cross": [("x_g", "z_g", 0.1)]}) > 1e3
    along = syn.moved_sensor(st, "x_cm", (0.05, 0.0, 0.0))        # along its own direction: measures the same
    assert hidden.visibility(st, along, tfs, f, 0.02) < 1e-12


def test_a_rank_one_mode_matches_the_direct_solve():
    """An internal mode at a pad point of the 40 m top by the rank-one (Sherman-Morrison) change
    of one factorization equals the direct solve of the stack with the mode, to the
    modelling difference of the mode's stiff cross springs (0.5%) on every TF that is not
    zero by symmetry."""
    from ssstack.diagnosis.modescreen import ModeProbe
    from ssstack.diagnosis.predict import responses
    from ssstack.diagnosis.problem import build_problem
    from ssstack.diagnosis.sensitivity import Linearization
    st = example("40m-cubes")
    f = np.geomspace(200, 500, 40)
    prob = build_problem(st, syn.measure(st, hidden.default_tfs(st), f, noise=0.0, rng=1))
    lin = Linearization(prob, st, [], np.ones(len(prob.f), bool))
    eff = fx.InternalResonance("top", 329.0, 0.01, 0.4, "x", (0.12065, -0.12065, 0.1016))
    Y = ModeProbe(lin, {}).responses(eff)
    direct = responses(eff.apply(st), lin.f, list(lin.sensors), tuple(lin.exc))
    moved = 0.0
    big = max(float(np.max(np.abs(v))) for k, v in direct.items() if isinstance(k, tuple))
    for i, s in enumerate(lin.sensors):
        for j, e in enumerate(lin.exc[:3]):
            ref = direct[(s, e)]
            if np.max(np.abs(ref)) > 1e-2 * big:
                assert np.max(np.abs(Y[:, i, j] - ref)) <= 5e-3 * np.max(np.abs(ref)), (s, e)
                moved = max(moved, np.max(np.abs(lin.Y0[:, i, j] - ref)) / np.max(np.abs(ref)))
    assert moved > 0.3          # the mode changes the responses: the comparison is not vacuous


def test_body_size_and_offset_ranges_come_from_the_stack():
    """A box outline's largest edge is the body's size (closed form), an inertia-only body gets
    the edges of the box of its principal moments, and offsets are sought over 30% of it."""
    from ssstack.diagnosis.candidates import OFFSET_RANGE, candidates
    from ssstack.diagnosis.features import Features
    from ssstack.diagnosis.geometry import body_size, inertia_box
    from ssstack.diagnosis.problem import build_problem
    from ssstack.model.stack import Body
    st = example("single-stage-viton")
    table = st.body("table")
    edges = np.asarray(table.outline.size)
    assert body_size(st, "table") == pytest.approx(max(edges.max(), body_size(st, "table")))
    np.testing.assert_allclose(np.sort(inertia_box(table)), np.sort(edges), rtol=1e-9)
    bare = Body("b", 12.0, (0, 0, 0), tuple(map(tuple, np.diag([12 * (4 + 9) / 12, 12 * (1 + 9) / 12,
                                                                    12 * (1 + 4) / 12]))))
    np.testing.assert_allclose(np.sort(inertia_box(bare)), [1.0, 2.0, 3.0], rtol=1e-12)
    data = syn.measure(st, TFS_SS, F_SS[::5], noise=0.02, rng=1)
    cands = candidates(build_problem(st, data), st, Features((), (), ()), set())
    cm = next(c for c in cands if c.cause == "cm_offset")
    assert cm.upper[0] == pytest.approx(OFFSET_RANGE * body_size(st, "table"))


def test_the_least_material_offset_scales_with_the_body():
    """An offset is material above 0.25% of its body's size, not above a fixed length: 2 mm of a
    CM or sensor offset is material on a 0.16 m MIT mass, not on a 1.4 m table (whose threshold is
    3.5 mm, the same claim in the body's own units)."""
    from ssstack.diagnosis.geometry import body_size
    from ssstack.diagnosis.selection import MATERIAL_OFFSET, material, material_offset_m
    from ssstack.model.errors import SsstackError
    mit, table = example("mit-stack-a"), example("single-stage-viton")
    m1 = mit.bodies[0].name
    assert material(fx.CmOffset(m1, (0.002, 0.0, 0.0)), mit)
    assert not material(fx.CmOffset("table", (0.002, 0.0, 0.0)), table)
    sensor = next(s for s in table.sensors if s.kind == "point")
    assert not material(fx.SensorOffset(sensor.name, (0.0, 0.002, 0.0)), table)
    assert material(fx.SensorOffset(sensor.name, (0.0, 0.004, 0.0)), table)
    assert material_offset_m(table, fx.CmOffset("table", (0, 0, 0))) == pytest.approx(
        MATERIAL_OFFSET * body_size(table, "table"))
    with pytest.raises(SsstackError, match="no sensor 'nowhere'"):
        material(fx.SensorOffset("nowhere", (0.0, 0.004, 0.0)), table)


def test_a_value_at_the_edge_of_its_range_is_refitted_wider():
    from dataclasses import replace
    from ssstack.diagnosis.candidates import _scalar
    from ssstack.diagnosis.fitting import widened
    c = _scalar("stiffness_scale", lambda k: fx.StiffnessScale(k), 1.0, 0.2, 5.0)
    w = widened(c, c.upper.copy())
    assert w is not None and w.upper[0] > c.upper[0] and w.lower[0] == c.lower[0]
    assert widened(c, np.array([0.3])) is None
    hard = replace(c, hard_upper=c.upper.copy())
    assert widened(hard, hard.upper.copy()) is None       # a hard limit does not move


def test_sensitivity_screening_matches_the_direct_solve():
    """One pad's factor 2.8 from the current model's factorization (Woodbury) equals the direct
    solve of the changed stack; a CM offset's first-order change is within O(dp^2) of it."""
    from ssstack.diagnosis.problem import build_problem
    from ssstack.diagnosis.sensitivity import Linearization, scaled_responses
    from ssstack.diagnosis.predict import responses
    st = example("40m-cubes")
    data = syn.measure(st, TFS_40M, F_40M[::10], noise=0.0, rng=1)
    prob = build_problem(st, data)
    m = np.ones(len(prob.f), bool)
    lin = Linearization(prob, st, [], m)
    k1 = fx.SpringNonuniformity("pad22", 2.0).apply(st)
    Y = scaled_responses(lin, k1, [(2.8 - 1) / (2 - 1)])[0]
    # (the factorization is at the mask's training frequencies: a masked prediction is judged there only)
    direct = responses(fx.SpringNonuniformity("pad22", 2.8).apply(st), lin.f, list(lin.sensors),
                       ("x_g", "y_g", "z_g", "rx_g", "ry_g", "rz_g"))
    j = lin.exc.index("z_g")
    for i, s in enumerate(lin.sensors):
        np.testing.assert_allclose(Y[:, i, j], direct[(s, "z_g")], rtol=1e-7, atol=1e-12)
    i = lin.sensors.index("x_cm")

    def first_order_error(dp):
        changed = fx.CmOffset("top", (dp, 0, 0)).apply(st)
        exact = responses(changed, lin.f, list(lin.sensors), ("x_g",))[("x_cm", "x_g")]
        change = exact - lin.Y0[:, i, 0]
        return np.max(np.abs(lin.Y0[:, i, 0] + lin.delta(changed)[:, i, 0] - exact)), np.max(np.abs(change))
    e1, c1 = first_order_error(1e-4)
    e2, c2 = first_order_error(5e-5)
    assert e1 < 0.05 * c1 and 3.0 < e1 / e2 < 5.0        # a first-order error: quarters when dp halves


def test_new_causes_in_stack_files_read_back_the_same_model():
    """Calibration, a rising floor, a sensor block moved and a mode at a point: the extended
    stack file reads back as the same model."""
    import tomllib
    from ssstack.io.stackfile import dumps, stack_from_dict
    st = example("40m-cubes")
    ext = st
    for e in (fx.Calibration(0.5, sensor="x_cm"), fx.Calibration(1e-3, excitation="z_g"), fx.Calibration(2.0),
              fx.NoiseFloor(1e-4, (), 80.0, 2.5), fx.SensorOffset(offset_m=(0.01, 0, 0), body="top"),
              fx.InternalResonance("top", 150.0, 0.01, 0.2, "x", (0.1, 0.0, 0.2))):
        ext = fx.extend(ext, e)
    back = stack_from_dict(tomllib.loads(dumps(ext)))
    assert back == ext and len(back.measurement) == 4
    p = fx.InternalResonance("top", 150.0, 0.01, 0.2, "x", (0.1, 0.0, 0.2)).parameters()
    assert p["at_m"] == [0.1, 0.0, 0.2]
    assert fx.effect_from_dict({"cause": "internal_resonance", "body": "top", "frequency_hz": 150.0,
                                "at_m": [0.1, 0.0, 0.2]}).point == (0.1, 0.0, 0.2)


def test_held_out_residuals_from_the_kept_factorization_are_the_direct_solve():
    """A candidate judged on held-out points (no frequency mask) after the current model's
    factorization is kept (the second time it is asked for) has the direct solve's held-out
    residuals, finite: the factorization once held the training frequencies only, and the
    held-out errors of the CM offsets it served were NaN."""
    from ssstack.diagnosis.fitting import Evaluator
    from ssstack.diagnosis.problem import build_problem, residuals, solve_predict, stack_for
    st = example("40m-cubes")
    prob = build_problem(st, syn.measure(st, TFS_40M, F_40M[::6], noise=0.02, rng=3))
    eff = fx.CmOffset("top", (0.004, 0.0, 0.0))
    direct = residuals(prob, solve_predict(prob, stack_for(st, [eff])), "held")
    for _ in range(3):                 # the first asks solve directly, then the factorization serves
        held = Evaluator(prob, st, []).residual(eff, "held")
        for n, r in held.items():
            assert np.all(np.isfinite(r.db))
            np.testing.assert_allclose(r.db, direct[n].db, atol=1e-6)
    assert prob.counter.updates > 0          # (the factorization did serve)


def test_calibration_candidates_leave_out_tfs_the_model_keeps_at_zero():
    """A sensor whose every TF the model keeps at zero by symmetry (y_cm of 40m-cubes under x and z
    drives) has no calibration candidate: there is nothing for a gain to scale; the others do."""
    from ssstack.diagnosis.candidates import candidates
    from ssstack.diagnosis.features import Features
    from ssstack.diagnosis.problem import build_problem, solve_predict
    st = example("40m-cubes")
    prob = build_problem(st, syn.measure(st, TFS_40M, F_40M[::6], noise=0.02, rng=3))
    cands = candidates(prob, st, Features((), (), ()), set(), solve_predict(prob, st))
    labels = {c.label for c in cands if c.cause == "calibration"}
    assert "sensor x_cm" in labels and "sensor y_cm" not in labels


def test_a_pads_factor_is_scanned_about_its_probe_at_the_datas_resolution():
    """The fine scan of one pad's factor spans the best probe's neighbours (1 among them) in log
    steps no wider than the data's frequency step (a valley 3% wide lay between two probes)."""
    from types import SimpleNamespace
    from ssstack.diagnosis.fitting import FACTOR_PROBES, fine_factors
    f = np.geomspace(2.0, 1000.0, 600)
    k = min(FACTOR_PROBES, key=lambda v: abs(v - 1.9))
    got = np.asarray(fine_factors(SimpleNamespace(f=f), k))
    grid = np.sort(np.append(FACTOR_PROBES, 1.0))
    i = int(np.argmin(np.abs(grid - k)))
    assert got[0] == pytest.approx(grid[i - 1]) and got[-1] == pytest.approx(grid[i + 1])
    assert np.max(np.diff(np.log(got))) <= np.log(f[1] / f[0]) * (1 + 1e-9)
    assert np.all(np.abs(np.log(got)) > 1e-9)          # the factor 1 (no change) is not a probe
