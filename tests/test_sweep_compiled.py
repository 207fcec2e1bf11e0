"""Issue #23: the compiled sweep (variants as updates of the assembled matrices) against the
rebuild of every variant from its file data, on the same variants; key paths with indices
anywhere; the fallback for what the compiled path cannot express."""

import dataclasses
import warnings

import numpy as np
import pandas as pd
import pytest

from ssstack.io.examples import example_path
from ssstack.io.stackfile import stack_from_dict
from ssstack.model.errors import SsstackError
from ssstack.studies.keypaths import apply_change, locate
from ssstack.studies.spec import Parameter
from ssstack.studies.sweep import SweepFallback, read_spec, sweep

# the rebuild's modes come from a non-symmetric eigensolver (relative error ~1e-11 at 37 Hz);
# every other metric agrees to a few ulps of its size
MODE_RTOL, RTOL = 1e-9, 1e-12


def _agree(a, b):
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    for c in a.columns:
        rtol = MODE_RTOL if c.startswith("f_") else RTOL
        np.testing.assert_allclose(a[c].to_numpy(float), b[c].to_numpy(float), rtol=rtol, atol=0, err_msg=c)


def test_pad_tolerance_tables_agree_between_the_compiled_path_and_the_rebuild():
    """Every pad's kz, kx+ky and x, y position (48 parameters), five metrics: modes,
    sigma_max worst case, |TF| off the grid, noise RMS."""
    spec = dataclasses.replace(read_spec("pad-tolerance"), samples=24)
    a = sweep("40m-cubes", spec)
    b = sweep("40m-cubes", spec, path="rebuild")
    assert a.attrs["path"] == "compiled" and b.attrs["path"] == "rebuilt"
    assert a.attrs["compiled_check"] < 1e-9
    _agree(a, b)
    assert a["f_z1_hz"].std() > 0 and a["x_cm_rms_m"].std() > 0


DAMPED = """[stack]
name = "damped"
tfs = ["z_top/z_g", "x_top/x_g"]

[[body]]
name = "table"
shape = { type = "box", size = "[0.4, 0.3, 0.1] m", center = "[0, 0, 0.1] m" }
density = "2700 kg/m^3"

[[body]]
name = "top"
mass = 5
cm = [0, 0, 0.4]
inertia = [0.2, 0.25, 0.3]
""" + "".join(f"""
[[spring]]
name = "p{i}"
between = ["ground", "table"]
at = [{x}, {y}, 0.0]
k = ["2e5 N/m", "2e5 N/m", "1e6 N/m"]
eta = [0.05, 0.05, 0.05]
c = [20.0, 20.0, 50.0]

[[spring]]
name = "q{i}"
between = ["table", "top"]
at = [{x / 2}, {y / 2}, 0.3]
kx = "5e4 N/m"
ky = "5e4 N/m"
kz = "3e5 N/m"
cz = 10.0
""" for i, (x, y) in enumerate([(0.15, 0.1), (-0.15, 0.1), (-0.15, -0.1), (0.15, -0.1)], 1)) + """
[[excitation]]
name = "z_g"
ground = "z"

[[excitation]]
name = "x_g"
ground = "x"

[[excitation]]
name = "f_top"
body = "top"
force = "x"
at = [0.05, 0, 0.4]

[[sensor]]
name = "z_top"
body = "top"
dof = "z"

[[sensor]]
name = "x_top"
body = "top"
at = [0.05, 0, 0.45]
direction = "x"
quantity = "velocity"
"""


def test_damped_stack_with_every_kind_of_update_agrees_with_the_rebuild(tmp_path):
    """Loss factors and dampers (the damped eigenproblem, matched by MAC), constant springs,
    a damping scale, a body's density and mass, list indices (k[2], c[0]), a point load and a
    velocity sensor."""
    p = tmp_path / "damped.toml"
    p.write_text(DAMPED)
    rng = np.random.default_rng(3)
    spec = read_spec("pad-tolerance")
    params = (Parameter("spring[p1].k[2]", "scale", distribution="normal", a=0.1, name="k1z"),
              Parameter("spring[q2].kx", "set", distribution="uniform", a=4e4, b=6e4, name="q2x"),
              Parameter("spring[p3].c[0]", "scale", distribution="uniform", a=0.5, b=2.0, name="c3"),
              Parameter("spring[q4].cz", "offset", distribution="uniform", a=-5.0, b=5.0, name="cz4"),
              Parameter("spring[q1].at[1]", "offset", distribution="uniform", a=-0.01, b=0.01, name="y1"),
              Parameter("spring[p2].at", "offset", distribution="uniform", a=-0.005, b=0.005, name="at2"),
              Parameter("body[table].density", "scale", distribution="normal", a=0.05, name="rho"),
              Parameter("body[top].mass", "offset", distribution="uniform", a=-1.0, b=1.0, name="m_top"))
    metrics = ({"name": "f_1", "kind": "mode_frequency", "index": 0},
               {"name": "f_z", "kind": "mode_frequency", "starts_with": "z", "nth": 0},
               {"name": "f_rock", "kind": "mode_frequency", "label": "rocking"},
               {"name": "w", "kind": "worst_case", "inputs": ["z_g", "x_g"], "outputs": ["z_top", "x_top"],
                "band": [2.0, 50.0]},
               {"name": "t", "kind": "tf_magnitude", "tf": "x_top/f_top", "at_hz": 7.3},
               {"name": "n", "kind": "noise_rms", "sensor": "z_top", "ground": "nlnm", "fmin": 1.0})
    spec = dataclasses.replace(spec, parameters=params, metrics=metrics, samples=int(rng.integers(9, 13)), seed=5)
    a = sweep(str(p), spec)
    b = sweep(str(p), spec, path="rebuild")
    assert a.attrs["path"] == "compiled"
    _agree(a, b)
    assert a["f_1"].std() > 0 and a["w"].std() > 0


def _with_resonance(tmp_path, f_hz=60.0):
    text = example_path("40m-cubes").read_text()
    text += (f'\n[[extension]]\ncause = "internal_resonance"\nbody = "top"\nfrequency_hz = {f_hz}\n'
             'damping_ratio = 0.02\nmodal_mass_kg = 0.2\ndirection = "z"\n')
    p = tmp_path / "resonant.toml"
    p.write_text(text)
    return p


def test_a_sweep_over_an_internal_resonance_frequency_moves_its_mode(tmp_path):
    """`extension[0].frequency_hz` (an index in the middle of a key path) is sweepable; the
    compiled path cannot express it and says so once; the first metric moves with it."""
    p = _with_resonance(tmp_path)
    spec = dataclasses.replace(read_spec("pad-tolerance"), samples=0, metrics=(
        {"name": "f_internal", "kind": "mode_frequency", "label": "~mode"},
        {"name": "f_z1", "kind": "mode_frequency", "starts_with": "z"}),
        parameters=(Parameter("extension[0].frequency_hz", "set", grid=(45.0, 60.0, 80.0), name="f_set"),))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = sweep(str(p), spec)
    fallbacks = [w for w in caught if issubclass(w.category, SweepFallback)]
    assert len(fallbacks) == 1 and "extension[0].frequency_hz" in str(fallbacks[0].message)
    assert t.attrs["path"] == "rebuilt"
    f = t["f_internal"].to_numpy()
    assert np.all(np.diff(f) > 0)
    np.testing.assert_allclose(f, [45.0, 60.0, 80.0], rtol=0.1)    # a 0.2 kg mode on the 5.35 kg top plate


def test_key_paths_take_indices_anywhere(tmp_path):
    import tomllib
    d = tomllib.loads(_with_resonance(tmp_path).read_text())
    apply_change(d, "extension[0].frequency_hz", "scale", 1.5)
    assert d["extension"][0]["frequency_hz"] == 90.0
    d["spring"][0]["k"] = ["1 N/m", "2 N/m", "3 N/m"]
    apply_change(d, "spring[pad11].k[2]", "scale", 2.0)
    assert d["spring"][0]["k"] == ["1 N/m", "2 N/m", "6.0 N/m"]
    del d["spring"][0]["k"]
    d["measurement"] = [{"cause": "support_resonance", "frequency_hz": 30.0}]
    apply_change(d, "measurement[0].frequency_hz", "offset", 5.0)
    assert stack_from_dict(d).measurement[0].frequency_hz == 35.0
    assert stack_from_dict(d).body("top~mode90z").mass == pytest.approx(0.2)
    loc = locate(d, "spring[pad11].at[1]")
    assert loc.name == "at" and loc.component == 1
    for key, msg in (("extension[3].frequency_hz", "index 3 out of range"), ("extension[0]", "names a table"),
                     ("spring[pad11].at[0].x", "indexes something that is not a list"),
                     ("stack.name[0]", "not a number, quantity or vector")):
        with pytest.raises(SsstackError, match=msg):
            apply_change(d, key, "scale", 1.1)


def test_what_the_compiled_path_cannot_express_is_rebuilt_with_one_warning():
    spec = dataclasses.replace(read_spec("pad-layout"), samples=3, parameters=(
        Parameter("stiffness.compression.k1", "scale", distribution="normal", a=0.05, name="k1"),))
    spec = dataclasses.replace(spec, metrics=spec.metrics[1:])
    with pytest.warns(SweepFallback, match="stiffness.compression.k1"):
        a = sweep("40m-cubes", spec)
    b = sweep("40m-cubes", spec, path="rebuild")
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_the_kernel_and_lapack_engines_give_the_same_table():
    """The compiled path's responses by the bordered-elimination kernel (numba) and by numpy's
    LAPACK solve, on the same variants: the same to round-off; the kernel on two threads: the
    same table bit for bit."""
    from reduction.bordered import kernel
    if kernel() is None:
        pytest.skip("numba is not installed")
    spec = dataclasses.replace(read_spec("pad-tolerance"), samples=20)
    a = sweep("40m-cubes", spec)
    b = sweep("40m-cubes", spec, engine="lapack")
    assert a.attrs["path"] == b.attrs["path"] == "compiled"
    _agree(a, b)
    pd.testing.assert_frame_equal(a, sweep("40m-cubes", spec, threads=2), check_exact=True)
    with pytest.raises(SsstackError, match="engine"):
        sweep("40m-cubes", spec, engine="gpu")
    with pytest.raises(SsstackError, match="threads"):
        sweep("40m-cubes", spec, threads=0)


def test_a_measurement_effect_is_swept_and_a_measured_metric_sees_it(tmp_path):
    """`measurement[0].frequency_hz` of a support resonance: the measured |x_cm/x_g| at 30 Hz is
    the stack's times the support's transmissibility |(1 + 2i z r) / (1 - r^2 + 2i z r)| (r = 30 Hz
    / f_s), the closed form; the stack's own TF does not move; the compiled path says once why
    it rebuilds."""
    text = example_path("40m-cubes").read_text()
    text += '\n[[measurement]]\ncause = "support_resonance"\nfrequency_hz = 30.0\ndamping_ratio = 0.05\n'
    p = tmp_path / "supported.toml"
    p.write_text(text)
    grid = (25.0, 30.0, 36.0)
    spec = dataclasses.replace(read_spec("pad-tolerance"), samples=0, metrics=(
        {"name": "measured", "kind": "tf_magnitude", "tf": "x_cm/x_g", "at_hz": 30.0, "measured": True},
        {"name": "stack", "kind": "tf_magnitude", "tf": "x_cm/x_g", "at_hz": 30.0}),
        parameters=(Parameter("measurement[0].frequency_hz", "set", grid=grid, name="f_support"),))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = sweep(str(p), spec)
    assert len([w for w in caught if issubclass(w.category, SweepFallback)]) == 1
    r, z = 30.0 / np.array(grid), 0.05
    support = np.abs((1 + 2j * z * r) / (1 - r * r + 2j * z * r))
    np.testing.assert_allclose(t["measured"] / t["stack"], support, rtol=1e-12)
    assert np.ptp(t["stack"]) == 0 and t["measured"].idxmax() == 1


FLEX_BAR = """[stack]
name = "flexible-bar"
[spring_type.soft]
kx = "1e4 N/m"
ky = "1e4 N/m"
kz = "1e4 N/m"
[[body]]
name = "bar"
density = "7850 kg/m^3"
shape = { type = "box", size = "[0.6, 0.05, 0.04] m", center = "[0, 0, 0.5] m" }
flexible = { E = "200 GPa", nu = 0.3, damping_ratio = 0.01, fmax = "3 kHz", mesh = { size = "2 cm", divisions = 1 } }
""" + "".join(f'[[spring]]\nname = "s{i}"\ntype = "soft"\nbetween = ["ground", "bar"]\nat = "[{x}, {y}, 0.48] m"\n'
              for i, (x, y) in enumerate([(-0.25, -0.02), (0.25, -0.02), (0.25, 0.02), (-0.25, 0.02)]))


def test_flexible_body_material_and_geometry_are_swept(tmp_path):
    """`body[bar].flexible.E` and the shape's `size[2]` (its thickness: a list index in a shape
    key): the free modes scale as sqrt(E) on the same mesh (the closed form of a linear FE
    model); the first mode, bending across the thickness, rises with it (Euler-Bernoulli: f ~ h;
    less on this short, coarsely meshed bar); rebuilt, with one warning."""
    p = tmp_path / "bar.toml"
    p.write_text(FLEX_BAR)
    spec = dataclasses.replace(read_spec("flexible-rule"), parameters=(
        Parameter("body[bar].flexible.E", "scale", grid=(1.0, 4.0), name="E_scale"),
        Parameter("body[bar].shape.size[2]", "scale", grid=(1.0, 1.5), name="thickness_scale")),
        metrics=({"name": "f1", "kind": "body_mode", "body": "bar"},))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = sweep(str(p), spec)
    assert len([w for w in caught if issubclass(w.category, SweepFallback)]) == 1 and t.attrs["path"] == "rebuilt"
    f = t.set_index(["E_scale", "thickness_scale"])["f1"]
    np.testing.assert_allclose(f[4.0, 1.0] / f[1.0, 1.0], 2.0, rtol=1e-9)
    np.testing.assert_allclose(f[4.0, 1.5] / f[1.0, 1.5], 2.0, rtol=1e-9)
    assert 1.15 < f[1.0, 1.5] / f[1.0, 1.0] < 1.5
