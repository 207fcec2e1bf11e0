"""The differential harness: every model path against the direct solve, on random stacks.

Random stacks of 1-6 bodies (chains and branched; masses 1e-2..1e4 kg, sizes 0.05..2 m,
pads tuned to 0.1..300 Hz; :func:`strategies.scaled_stacks`) whose springs draw from every
stiffness model of the package are solved five ways, and every pair that must agree is
compared:

1. the direct solve ``frequency_response`` vs the realization ``realize(stack).freqresp``,
   within the realization's reported error (``sys_.verification``) — exact models to
   round-off, fitted ones to the fit's accuracy;
2. the realization vs python-control on ``sys_.to_control()``, to round-off;
3. balanced truncation vs the full realization on a dense grid (poles' frequencies
   included), within the bound when the bound is claimed guaranteed;
4. ``modes(stack)`` vs the poles of the realization, where damping is light;
5. reciprocity (collocated receptances) and the rigid-body DC limits, for the direct
   solve and the realization.

Every random stack must give agreement or a clear refusal (an ``SsstackError`` whose
message names the stack's spring, body or sensor) — never a mismatch, a NaN or a deep
exception.

What it found (issue #16, census of ~1000 random stacks, ``python tests/test_differential.py N``):
exact models (constant, viscous, four-pole, rational) agree with the direct solve to
round-off on every stack, as do reciprocity and the DC limits; balanced truncation stayed
within its bound on every random stack, but on nearly undamped ones (zeta 1e-6) its reported
``achieved_error`` (an H-infinity norm) fell below what a grid through the poles sees
(0.74 vs 0.89). The failures are all fitted springs or refusals:
loss factors and complex constants realized without their damping (unstable, or a vector
fit with a pole at s = 0: "divide by zero" / "Array must not contain infs or NaNs"); fits
of tables and fractional springs that miss their 5 % target silently (VITON Table 1 itself:
8.8 %; its shape moved down a decade: 29 %) over a fixed 0.01-1000 Hz band that ignores
the stack's modes, giving TF errors of 12 % to 3x the peak; ``frequency_response`` solving
unrestrained stacks and returning NaN; a band-limited bound without a ``reason``. The tests
below assert the correct behaviour for each; until the fixes are merged they fail there.

Example counts: a CI-sized default (a few hundred examples in all; the ``ci`` profile of
the conftest makes them reproducible); ``SSSTACK_DIFFERENTIAL=long`` (x10) or
``SSSTACK_DIFFERENTIAL=<factor>`` for benchmark runs.
"""

import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import event as _event
from hypothesis import note as _note
from hypothesis.errors import InvalidArgument
from hypothesis import strategies as st

from elastomers.fractional import FractionalZener
from elastomers.models import Constant, FourPole, FrequencyTable
from elastomers.rational import RationalStiffness
from elastomers.viton import viton_table
from reduction.balanced import ReductionError, balanced_truncation
from ssstack import (Axis, Body, GroundMotion, PointLoad, Sensor, Spring, SsstackError, Stack,
                     StackError, frequency_response, modes, realize)
from strategies import ALL_KINDS, EXACT_KINDS, FITTED_KINDS, scaled_stacks

_F = os.environ.get("SSSTACK_DIFFERENTIAL", "")
FACTOR = 10 if _F == "long" else (int(_F) if _F.isdigit() else 1)

#: Exact models (constant, viscous, four-pole, rational) realize to round-off: agreement
#: with the direct solve to this fraction of each TF's peak.
EXACT_TOL = 1e-8
#: Fitted models (table, complex constant, loss factor, fractional) until the realization
#: reports its own error (``sys_.verification``): each TF within 10 % of its peak — the
#: acceptance of issue #16 for the transmissibility peaks of a fitted stack.
FITTED_TOL = 0.10
#: The realization vs python-control (the same matrices, E^-1 applied): round-off.
CONTROL_TOL = 1e-8
#: Round-off floor of an H-infinity error, relative to ||G|| on the grid: a bound below
#: it cannot be checked by evaluating G - G_r (G - G_r cancels to eps * ||G||).
HINF_FLOOR = 1e-9


def examples(n):
    return settings(max_examples=n * FACTOR, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


# -- helpers --------------------------------------------------------------------------

def note(text):
    """hypothesis' note inside a property test; nothing in the deterministic ones."""
    try:
        _note(text)
    except InvalidArgument:
        pass


def event(text):
    try:
        _event(text)
    except InvalidArgument:
        pass


def names_of(stack):
    return ([b.name for b in stack.bodies] + [s.name for s in stack.springs]
            + [s.name for s in stack.sensors] + [e.name for e in stack.excitations])


def assert_clear_refusal(exc, stack):
    """A refusal is an SsstackError, one line, naming something of the stack."""
    msg = str(exc)
    assert isinstance(exc, SsstackError), f"not an SsstackError: {type(exc).__name__}: {msg}"
    assert "\n" not in msg, msg
    assert any(f"'{n}'" in msg for n in names_of(stack)), f"the message names nothing of the stack: {msg}"


def realize_or_refuse(stack):
    """``realize(stack)``, or None after checking that a refusal is a clear one.

    The warnings ``realize`` gave are kept as ``sys_`` 's attribute-free companion in
    :data:`LAST_WARNINGS` (a realization above its tolerance must warn).
    """
    LAST_WARNINGS.clear()
    try:
        # NaN/inf stay errors (as pyproject's RuntimeWarning filter), whatever category
        # realize() chooses for its own warnings
        with warnings.catch_warnings(record=True) as caught, np.errstate(divide="raise", invalid="raise",
                                                                         over="raise"):
            warnings.simplefilter("always")
            sys_ = realize(stack)
        LAST_WARNINGS.extend(str(w.message) for w in caught)
        return sys_
    except SsstackError as exc:
        assert_clear_refusal(exc, stack)
        event(f"refused: {type(exc).__name__}")
        return None


LAST_WARNINGS = []


def check_grid(stack, n=160, pad=10.0, extra=()):
    """A log grid a decade (``pad``) beyond the stack's modes, with the mode frequencies."""
    fm = modes(stack).frequency_hz
    f = np.logspace(np.log10(fm.min() / pad), np.log10(fm.max() * pad), n)
    extra = np.asarray([x for x in extra if fm.min() / pad <= x <= fm.max() * pad])
    return np.unique(np.concatenate([f, fm, extra]))


def pole_hz(p):
    return np.abs(np.asarray(p).imag) / (2 * np.pi)


#: A TF whose peak is below this fraction of the largest response to the same input (in
#: consistent units, see :func:`tf_errors`) is compared at that fraction of the largest: a
#: coupling that the stack's symmetry makes (nearly) zero is round-off in both solves.
ZERO_TF = 1e-3


def stack_length(stack):
    """The stack's length scale: the farthest CM or pad from the ground reference (m)."""
    ref = np.asarray(stack.ground_reference)
    pts = [b.cm for b in stack.bodies] + [s.point_b for s in stack.springs]
    return max(float(np.linalg.norm(np.asarray(p) - ref)) for p in pts)


def tf_errors(H, Href, stack, f):
    """Per TF ``max_f |H - Href| / max_f |Href|`` (p, m), with the floor :data:`ZERO_TF`.

    For the floor the outputs are brought to consistent units: rotations times the
    stack's length, velocities and accelerations divided by ``w^1, w^2`` at the geometric
    mean ``w`` of the grid.
    """
    assert np.all(np.isfinite(H)), "non-finite values"
    power = np.array([("displacement", "velocity", "acceleration").index(s.quantity) for s in stack.sensors])
    length = np.array([stack_length(stack) if s.kind == "rotation" else 1.0 for s in stack.sensors])
    fp = np.asarray(f, float)
    w = 2 * np.pi * np.exp(np.mean(np.log(fp[fp > 0])))
    unit = (length / w ** power)[:, None]          # output i in consistent units
    err = np.abs(H - Href).max(axis=0)
    peak = np.abs(Href).max(axis=0)
    floor = ZERO_TF * (peak * unit).max(axis=0, keepdims=True) / unit
    den = np.maximum(peak, floor)
    return err / np.where(den > 0, den, 1.0)


def worst(err, sys_):
    i, j = np.unravel_index(int(np.argmax(err)), err.shape)
    return f"{sys_.outputs[i]}/{sys_.inputs[j]}: {err[i, j]:.3g}"


def is_exact(stack):
    return all(_axis_exact(a) for s in stack.springs for a in s.axes)


def _axis_exact(a):
    m = a.stiffness
    if a.loss_factor:
        return False
    if isinstance(m, Constant):
        return m.value.imag == 0
    return isinstance(m, (FourPole, RationalStiffness))


def allowed_vs_direct(stack, sys_):
    """The agreement the realization promises with the direct solve (fraction of each TF's peak)."""
    v = getattr(sys_, "verification", None)
    if is_exact(stack):
        return EXACT_TOL, "exact"
    if v is None:
        return FITTED_TOL, "fitted (no verification record yet)"
    assert np.isfinite(v.max_error) and v.tolerance > 0
    assert v.ok == (v.max_error <= v.tolerance), f"verification.ok {v.ok} with max_error {v.max_error:.3g}, tolerance {v.tolerance:.3g}"
    if not v.ok:
        # an explained mismatch: realize() said so (and refuses with strict)
        assert LAST_WARNINGS, f"realization error {v.max_error:.3g} above tolerance {v.tolerance:.3g} without a warning"
        event("fitted: reported above tolerance")
    # our grid is not the realization's check grid: allow a quarter more than it reports
    return 1.25 * v.max_error + EXACT_TOL, f"fitted (reported {v.max_error:.3g} at {v.at_hz} Hz)"


# -- 1. direct solve vs realization; 5. reciprocity and DC ------------------------------

def compare_direct(stack):
    sys_ = realize_or_refuse(stack)
    if sys_ is None:
        return None, None
    assert sys_.is_stable(), f"realization not stable: pole {sys_.poles()[np.argmax(sys_.poles().real)]:.4g}"
    f = check_grid(stack, extra=pole_hz(sys_.poles()))
    Hd = frequency_response(stack, f).values
    Hs = sys_.freqresp(f)
    tol, what = allowed_vs_direct(stack, sys_)
    v = getattr(sys_, "verification", None)
    if v is not None and not is_exact(stack):
        # a fitted realization claims its error over its check band only (the fits' band)
        inside = (f >= v.fmin_hz) & (f <= v.fmax_hz)
        f, Hd, Hs = f[inside], Hd[inside], Hs[inside]
    err = tf_errors(Hs, Hd, stack, f)
    note(f"{what}: worst {worst(err, sys_)} (allowed {tol:.3g})")
    assert err.max() <= tol, f"{what} realization vs direct solve: {worst(err, sys_)} > {tol:.3g}"
    return sys_, (f, Hd, Hs)


@examples(30)
@given(scaled_stacks())
def test_realization_matches_the_direct_solve(drawn):
    stack, info = drawn
    event("exact" if is_exact(stack) else "fitted")
    compare_direct(stack)


@examples(25)
@given(scaled_stacks(kinds=EXACT_KINDS))
def test_exact_models_match_the_direct_solve_to_round_off(drawn):
    compare_direct(drawn[0])


def assert_reciprocal(stack, H, tol, what):
    i0, i1 = (stack.sensors.index(next(s for s in stack.sensors if s.name == n)) for n in ("u0", "u1"))
    j0, j1 = (stack.excitations.index(next(e for e in stack.excitations if e.name == n)) for n in ("f0", "f1"))
    a, b = H[:, i0, j1], H[:, i1, j0]
    scale = max(np.abs(a).max(), np.abs(b).max())
    assert np.abs(a - b).max() <= tol * scale, f"{what}: u0/f1 != u1/f0 ({np.abs(a - b).max() / scale:.3g})"


def dc_expected(stack):
    """Rigid-body DC transmissibility of ground translations (and rz to rotation sensors):
    {(sensor index, excitation index): value}, for displacement sensors."""
    out = {}
    for j, e in enumerate(stack.excitations):
        if not isinstance(e, GroundMotion) or e.dof not in ("x", "y", "z", "rz"):
            continue
        for i, s in enumerate(stack.sensors):
            if s.quantity != "displacement":
                out[(i, j)] = 0.0
            elif e.dof == "rz":
                if s.kind == "rotation":
                    out[(i, j)] = s.direction[2]
            elif s.kind == "point":
                out[(i, j)] = s.direction["xyz".index(e.dof)]
            else:
                out[(i, j)] = 0.0
    return out


def assert_dc(stack, H0, tol, what):
    for (i, j), v in dc_expected(stack).items():
        assert abs(H0[i, j] - v) <= tol, (f"{what}: {stack.sensors[i].name}/{stack.excitations[j].name} "
                                          f"at DC is {H0[i, j]:.6g}, expected {v:.6g}")


@examples(20)
@given(scaled_stacks())
def test_reciprocity_and_dc_limits(drawn):
    stack, _ = drawn
    f = check_grid(stack, n=60)
    Hd = frequency_response(stack, f).values
    assert_reciprocal(stack, Hd, 1e-9, "direct solve")
    assert_dc(stack, frequency_response(stack, [0.0]).values[0], 1e-9, "direct solve")
    sys_ = realize_or_refuse(stack)
    if sys_ is None:
        return
    # a realization of a stack of symmetric springs is reciprocal whatever its fits' accuracy,
    # and its DC transmissibility is the rigid-body one whenever its DC stiffness holds the stack
    assert_reciprocal(stack, sys_.freqresp(f), 1e-8, "realization")
    assert_dc(stack, sys_.dc_gain(), 1e-7, "realization")


# -- 2. realization vs python-control -------------------------------------------------

@examples(20)
@given(scaled_stacks(max_bodies=4))
def test_realization_matches_python_control(drawn):
    stack, _ = drawn
    sys_ = realize_or_refuse(stack)
    if sys_ is None:
        return
    f = check_grid(stack, n=80, extra=pole_hz(sys_.poles()))
    with warnings.catch_warnings():
        warnings.simplefilter("error")      # no algebraic states here: nothing to eliminate
        ctrl = sys_.to_control()
    Hc = np.moveaxis(ctrl(2j * np.pi * f), -1, 0)
    Hs = sys_.freqresp(f)
    err = tf_errors(Hc, Hs, stack, f)
    # python-control evaluates C (sI - A)^-1 B with A = E^-1 A as given: accurate to
    # eps * cond(sI - A) (the realization's own solve is structured and checked against
    # the direct solve above); light damping and fast fitted poles make that large
    A = np.asarray(ctrl.A)
    cond = max(np.linalg.cond(2j * np.pi * x * np.eye(len(A)) - A) for x in f)
    tol = max(CONTROL_TOL, 10 * np.finfo(float).eps * cond)
    note(f"max cond(sI - A) {cond:.3g}, worst {worst(err, sys_)}")
    assert err.max() <= tol, f"python-control vs realization: {worst(err, sys_)} > {tol:.3g}"


# -- 3. balanced truncation -----------------------------------------------------------

def sigma_max(H):
    return np.linalg.norm(H, ord=2, axis=(1, 2))


def check_reduction(stack, sys_, res, band):
    f0 = check_grid(stack, n=400, pad=100.0)
    f = np.unique(np.concatenate([f0, pole_hz(sys_.poles()), pole_hz(res.reduced.poles())]))
    f = f[f > 0]
    H, Hr = sys_.freqresp(f), res.reduced.freqresp(f)
    assert np.all(np.isfinite(Hr))
    norm = sigma_max(H).max()
    err = sigma_max(H - Hr).max()
    note(f"order {res.order}/{res.full_order}: error {err:.4g}, bound {res.bound:.4g}, "
         f"achieved {res.achieved_error:.4g}, ||G|| {norm:.4g}, guaranteed {res.bound_guaranteed}")
    # the reported H-infinity error is a supremum: never below what the grid sees, except
    # by the rounding the result itself computes (both sides are noise below that floor)
    floor = HINF_FLOOR * norm + res.roundoff_floor
    assert res.achieved_error >= err * (1 - 1e-6) - floor, \
        f"achieved_error {res.achieved_error:.4g} below the grid's {err:.4g} (round-off floor {res.roundoff_floor:.3g})"
    if res.bound_guaranteed:
        assert err <= res.bound * (1 + 1e-6) + HINF_FLOOR * norm, \
            f"bound {res.bound:.4g} claimed guaranteed, error {err:.4g} (||G|| {norm:.4g})"
        assert res.achieved_error <= res.bound * (1 + 1e-6) + HINF_FLOOR * norm, \
            f"bound {res.bound:.4g} claimed guaranteed, achieved_error {res.achieved_error:.4g}"
    else:
        assert getattr(res, "reason", ""), "bound not guaranteed but no reason given"


@examples(25)
@given(scaled_stacks(max_bodies=4), st.data())
def test_balanced_truncation_within_its_bound(drawn, data):
    stack, _ = drawn
    sys_ = realize_or_refuse(stack)
    if sys_ is None:
        return
    n = sys_.order
    order = data.draw(st.integers(1, max(n - 1, 1)), label="order")
    fm = modes(stack).frequency_hz
    band = data.draw(st.sampled_from([None, None, (fm.min() / 2, fm.max() * 2)]), label="band")
    try:
        res = balanced_truncation(sys_, order=order, band=band)
    except ReductionError as e:
        assert_unstable_only_at_roundoff(sys_, e)
        return
    event("guaranteed" if res.bound_guaranteed else "not guaranteed")
    check_reduction(stack, sys_, res, band)


def assert_unstable_only_at_roundoff(sys_, e):
    # truncating a balanced stable model is stable when sigma_r > sigma_r+1 (Pernebo and
    # Silverman): a refusal is right only where rounding can close that gap, i.e. the kept
    # values are at round-off of the largest or a near-equal pair is split; the lower order
    # the error names must then reduce without a refusal
    assert e.order is not None, str(e)
    r, hsv = e.order, e.hsv
    gap = hsv[r - 1] - (hsv[r] if r < len(hsv) else 0.0)
    assert hsv[r - 1] <= 1e-9 * hsv[0] or gap <= 1e-6 * hsv[r - 1], f"{e} (HSVs {hsv[:r + 1]})"
    assert e.stable_order is not None and f"truncation to order {e.stable_order} is stable" in str(e), str(e)
    balanced_truncation(sys_, order=e.stable_order)
    event("refused: unstable at round-off")


@examples(10)
@given(scaled_stacks(max_bodies=3, light=True, min_damping=1e-6), st.data())
def test_balanced_truncation_bound_on_nearly_undamped_stacks(drawn, data):
    # damping ratios down to 1e-6: nearly uncontrollable/unobservable directions, Hankel
    # singular values at round-off (issue #16, "a guaranteed bound that does not hold")
    test_balanced_truncation_within_its_bound.hypothesis.inner_test(drawn, data)


# -- 4. modes vs poles ----------------------------------------------------------------

def assert_modes_are_poles(stack, info):
    m = modes(stack)
    sys_ = realize_or_refuse(stack)
    if sys_ is None:
        return
    p = sys_.poles()
    p = p[p.imag > 0]
    viscous_only = "loss" not in info["kinds"]
    v = getattr(sys_, "verification", None)
    if not viscous_only and v is not None and not v.ok:
        event("loss factors: the realization's own check says it is off (explained)")
        return
    dmax = max(info["damping"])
    for k, (fk, zk) in enumerate(zip(m.frequency_hz, m.damping_ratio)):
        if viscous_only:
            # the same quadratic eigenproblem: |s| and the damping ratio agree to round-off
            j = int(np.argmin(np.abs(np.abs(p) / (2 * np.pi) - fk)))
            assert abs(np.abs(p[j]) / (2 * np.pi) - fk) <= 1e-6 * fk, f"mode {k + 1} ({fk:.6g} Hz): nearest pole {p[j]:.6g}"
            assert abs(-p[j].real / abs(p[j]) - zk) <= 1e-6, f"mode {k + 1}: zeta {zk:.4g} vs pole {p[j]:.6g}"
        else:
            # a loss factor eta shifts the damped frequency by O(eta^2); its causal fit's
            # storage cannot be flat over the modes: the causality floor (eta / pi) ln(f_max /
            # f_min) of the modal span (docs/state-space.md), half of it in frequency
            j = int(np.argmin(np.abs(pole_hz(p) - fk)))
            span = float(np.log(m.frequency_hz.max() / m.frequency_hz.min()))
            tol = 2 * dmax + dmax / np.pi * span + 1e-6
            assert abs(pole_hz(p[j]) - fk) <= tol * fk, \
                f"mode {k + 1} ({fk:.6g} Hz): nearest pole at {pole_hz(p[j]):.6g} Hz (tolerance {tol:.3g})"


@examples(30)
@given(scaled_stacks(light=True))
def test_light_damping_modes_are_poles_of_the_realization(drawn):
    stack, info = drawn
    event("viscous only" if "loss" not in info["kinds"] else "with loss factors")
    assert_modes_are_poles(stack, info)


# -- refusals -------------------------------------------------------------------------

def _unrestrained(stack, how):
    b = stack.bodies[-1]
    if how == "no springs":
        extra = Body("loose", 1.0, (0.0, 0.0, -5.0), ((1, 0, 0), (0, 1, 0), (0, 0, 1)))
        return Stack(stack.name, stack.bodies + (extra,), stack.springs, stack.excitations, stack.sensors), "loose"
    springs = []
    for s in stack.springs:
        if s.body_b == b.name:
            # every pad of the top body at one point: it spins freely about that point
            s = Spring(s.name, s.body_a, s.body_b, b.cm, b.cm, s.axes)
        springs.append(s)
    return Stack(stack.name, stack.bodies, tuple(springs), stack.excitations, stack.sensors), b.name


@examples(10)
@given(scaled_stacks(max_bodies=3), st.sampled_from(["no springs", "one point"]))
def test_unrestrained_stacks_are_refused_by_every_solve(drawn, how):
    stack, body = _unrestrained(drawn[0], how)
    for solve in (modes, lambda s: frequency_response(s, [0.5, 5.0])):
        with pytest.raises(StackError) as exc:
            solve(stack)
        assert_clear_refusal(exc.value, stack)
        assert f"'{body}'" in str(exc.value)


def test_a_non_finite_response_is_refused_not_returned():
    # issue #16, "What was seen" 4: a 1e308 kg body gave rows of nan with rc 0
    base = four_pad_stack("constant")
    b = base.bodies[0]
    heavy = Body(b.name, 1e308, b.cm, tuple(tuple(1e306 * np.asarray(b.inertia)[i]) for i in range(3)))
    stack = Stack(base.name, (heavy,), base.springs, base.excitations, base.sensors)
    try:
        H = frequency_response(stack, [0.1, 1.0, 10.0]).values
    except SsstackError as exc:
        assert_clear_refusal(exc, stack)
    else:
        assert np.all(np.isfinite(H)), "non-finite response returned"


# -- deterministic stacks, one per stiffness model ------------------------------------

def explicit_axis(kind, k, f_hz=3.0):
    w = 2 * np.pi * f_hz
    return {
        "constant": lambda: Axis(Constant(k), 0.01 * k / w),
        "viscous": lambda: Axis(Constant(k), 0.2 * k / w),
        "complex": lambda: Axis(Constant(complex(k, 0.1 * k))),
        "loss": lambda: Axis(Constant(k), 0.0, 0.05),
        "table": lambda: Axis(viton_table(k)),
        "four-pole": lambda: Axis(FourPole(k, k, k / (2 * np.pi * 10.0))),
        "fractional": lambda: Axis(FractionalZener(k, 3 * k, 1 / (2 * np.pi * 5.0), 0.5)),
        "rational": lambda: Axis(RationalStiffness(2 * k, 0.0, (-2 * np.pi * 8.0,), (-k * 2 * np.pi * 8.0,))),
    }[kind]()


def four_pad_stack(kind, m=20.0, k=2e4):
    """One body on 4 pads in its CM plane: z decouples, ``H_z = 4K / (4K - m w^2)``."""
    J = np.diag([1.0, 1.2, 1.5]) * m / 12
    body = Body("m", m, (0.0, 0.0, 0.0), tuple(map(tuple, J)))
    springs = [Spring(f"p{i}", "ground", "m", (x, y, 0.0), (x, y, 0.0),
                      (explicit_axis(kind, k / 3), explicit_axis(kind, k / 3), explicit_axis(kind, k)))
               for i, (x, y) in enumerate([(0.3, 0.2), (-0.3, 0.2), (-0.3, -0.2), (0.3, -0.2)])]
    exc = (GroundMotion("z_g", "z"), GroundMotion("x_g", "x"), PointLoad("f0", "m", (0.1, 0.0, 0.0), (0, 0, 1)),
           PointLoad("f1", "m", (0.0, 0.1, 0.0), (1, 0, 0)))
    sens = (Sensor.dof("z", body, "z"), Sensor("u0", "m", "point", (0.1, 0.0, 0.0), (0, 0, 1)),
            Sensor("u1", "m", "point", (0.0, 0.1, 0.0), (1, 0, 0)))
    return Stack(f"four-pad {kind}", (body,), tuple(springs), exc, sens)


def two_body_stack(kind_low, kind_high):
    """A chain: a 50 kg body on the ground, a 5 kg body on it (3 pads each)."""
    bodies = (Body("low", 50.0, (0, 0, 0.1), tuple(map(tuple, np.diag([1.0, 1.3, 2.0])))),
              Body("high", 5.0, (0.05, 0, 0.4), tuple(map(tuple, np.diag([0.05, 0.06, 0.08])))))
    springs = []
    for j, ang in enumerate((0.2, 2.3, 4.3)):
        for lower, upper, z, k, kind in (("ground", "low", 0.0, 3e5, kind_low), ("low", "high", 0.3, 2e4, kind_high)):
            p = (0.25 * np.cos(ang), 0.25 * np.sin(ang), z)
            springs.append(Spring(f"{upper}{j}", lower, upper, p, p,
                                  (explicit_axis(kind, k / 4), explicit_axis(kind, k / 4), explicit_axis(kind, k))))
    exc = tuple(GroundMotion(f"{d}_g", d) for d in ("x", "y", "z", "rz")) + (
        PointLoad("f0", "low", (0.1, 0, 0.1), (0, 0, 1)), PointLoad("f1", "high", (0, 0.05, 0.4), (1, 0, 0)))
    sens = (Sensor("u0", "low", "point", (0.1, 0, 0.1), (0, 0, 1)), Sensor("u1", "high", "point", (0, 0.05, 0.4), (1, 0, 0)),
            Sensor.dof("top_rz", bodies[1], "rz"))
    return Stack(f"chain {kind_low}/{kind_high}", bodies, tuple(springs), exc, sens)


@pytest.mark.parametrize("kind", ALL_KINDS)
def test_four_pads_closed_form_for_every_model(kind):
    stack = four_pad_stack(kind)
    f = np.logspace(-1, 2.5, 300)
    K = 4 * explicit_axis(kind, 2e4).complex_stiffness(f)
    H = K / (K - 20.0 * (2 * np.pi * f) ** 2)
    Hd = frequency_response(stack, f).tf("z/z_g")
    assert np.abs(Hd - H).max() <= 1e-10 * np.abs(H).max()
    sys_, _ = compare_direct(stack)
    Hs = sys_.freqresp(f)[:, 0, 0]
    tol = EXACT_TOL if kind in EXACT_KINDS else allowed_vs_direct(stack, sys_)[0]
    assert np.abs(Hs - H).max() <= tol * np.abs(H).max()


@pytest.mark.parametrize("kinds", [(k, k) for k in ALL_KINDS] + [("four-pole", "loss"), ("table", "fractional")],
                         ids="/".join)
def test_two_body_chain_for_every_model(kinds):
    stack = two_body_stack(*kinds)
    sys_, (f, Hd, Hs) = compare_direct(stack)
    assert_reciprocal(stack, Hd, 1e-9, "direct solve")
    assert_reciprocal(stack, Hs, 1e-8, "realization")
    assert_dc(stack, sys_.dc_gain(), 1e-7, "realization")
    assert_dc(stack, frequency_response(stack, [0.0]).values[0], 1e-9, "direct solve")


def test_fitted_kinds_are_fitted_and_exact_kinds_are_not():
    # the harness's split of the models is the package's: only fitted ones get new states
    for kind in ALL_KINDS:
        assert is_exact(four_pad_stack(kind)) == (kind in EXACT_KINDS), kind
    assert set(FITTED_KINDS).isdisjoint(EXACT_KINDS)


# -- census: every check on many stacks, failures classified (not run by pytest) ------------

def _census_checks():
    def direct(drawn, data):
        compare_direct(drawn[0])

    def reciprocity(drawn, data):
        test_reciprocity_and_dc_limits.hypothesis.inner_test(drawn)

    def control_(drawn, data):
        test_realization_matches_python_control.hypothesis.inner_test(drawn)

    def reduction(drawn, data):
        test_balanced_truncation_within_its_bound.hypothesis.inner_test(drawn, data)

    return {"direct": (direct, scaled_stacks()), "exact": (direct, scaled_stacks(kinds=EXACT_KINDS)),
            "reciprocity-dc": (reciprocity, scaled_stacks()), "control": (control_, scaled_stacks(max_bodies=4)),
            "reduction": (reduction, scaled_stacks(max_bodies=4)),
            "reduction-light": (reduction, scaled_stacks(max_bodies=3, light=True, min_damping=1e-6)),
            "modes": (lambda drawn, data: assert_modes_are_poles(*drawn), scaled_stacks(light=True))}


def census(n, which=None, seed=0):
    """Run each check on ``n`` random stacks; print each failure class with its first stack."""
    import re
    import time
    from collections import Counter

    from hypothesis import Phase, seed as hseed

    for name, (check, strat) in _census_checks().items():
        if which and name not in which:
            continue
        counts, first, t0 = Counter(), {}, time.time()

        @hseed(seed)
        @settings(max_examples=n, deadline=None, phases=[Phase.generate], database=None,
                  suppress_health_check=list(HealthCheck))
        @given(strat, st.data())
        def run(drawn, data):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("error", RuntimeWarning)
                    check(drawn, data)
                counts["ok"] += 1
            except Exception as exc:  # noqa: BLE001 - classified, not hidden
                msg = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                fitted = sorted(drawn[1]["kinds"] & set(FITTED_KINDS))
                key = f"[fitted: {','.join(fitted) or '-'}] " + re.sub(r"[-+]?\d[\d.e+-]*", "#", msg)[:150]
                counts[key] += 1
                if key not in first:
                    stack, info = drawn
                    first[key] = (msg[:300], sorted(info["kinds"]), len(stack.bodies), info["m0"], info["f0"],
                                  info["L0"], info["parents"])

        run()
        print(f"== {name}: {sum(counts.values())} stacks in {time.time() - t0:.0f} s")
        for key, c in counts.most_common():
            print(f"  {c:5d}  {key}")
            if key in first:
                print(f"         first: {first[key]}")


if __name__ == "__main__":
    import sys

    census(int(sys.argv[1]) if len(sys.argv) > 1 else 50, sys.argv[2].split(",") if len(sys.argv) > 2 else None)
