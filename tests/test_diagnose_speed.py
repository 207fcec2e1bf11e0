"""The diagnosis's fast paths give what the direct solve gives: low-rank updates of the current
model's factorization (an internal mode's added body condensed by a Schur complement, pads, CM and
sensor offsets by Woodbury on the sub-stack of what changed), predictions solved at a mask's
training frequencies only, and candidates evaluated on forked workers."""

import numpy as np
import pytest

from ssstack import example
from ssstack.diagnosis import synthetic as syn
from ssstack.diagnosis.geometry import corners
from ssstack.diagnosis.parallel import can_fork, pmap
from ssstack.diagnosis.problem import build_problem, columns, stack_for
from ssstack.diagnosis.sensitivity import Linearization
from ssstack.diagnosis.local import local_change
from ssstack.model import extensions as fx


def _relative_error(got: dict, ref: dict) -> float:
    """Largest error over the responses, relative to the largest response of the same excitation
    (responses zero by symmetry carry only round-off)."""
    big: dict = {}
    for k, v in ref.items():
        if k != "_ground":
            big[k[1]] = max(big.get(k[1], 0.0), float(np.nanmax(np.abs(v))))
    return max(float(np.nanmax(np.abs(got[k] - ref[k]))) / big[k[1]] for k in ref if k != "_ground")


@pytest.mark.parametrize("name", ["40m-cars", "mit-stack-a"])
def test_low_rank_updates_equal_the_direct_solve(name, monkeypatch):
    """The current model (a mode and a calibration already found) changed by a mode at a corner of
    another body (6 DOFs added), one pad x2.3, a CM offset and a sensor offset: the responses from
    the current factorization equal the changed stack's direct solve (the Woodbury and Schur
    identities are exact: round-off only), and each change is assembled from its sub-stack."""
    import ssstack.diagnosis.sensitivity as sensitivity
    monkeypatch.setattr(sensitivity, "ADDED_DOFS", True)     # (off in diagnoses; the identity is tested)
    st = example(name)
    tfs = [f"{s.name}/{e.name}" for e in st.excitations for s in st.sensors if s.kind == "point"][:6]
    data = syn.measure(st, tfs, np.geomspace(1, 300, 120), noise=0.0, rng=1)
    prob = build_problem(st, data)
    m = np.zeros(len(prob.f), bool)
    m[::2] = True
    b0, b1 = st.bodies[0], st.bodies[-1]
    applied = [fx.InternalResonance(b0.name, 150.0, 0.01, 0.02 * b0.mass, "x"), fx.Calibration(0.7, tfs[0].split("/")[0])]
    lin = Linearization(prob, st, applied, m)
    sensor = [s.name for s in st.sensors if s.kind == "point"][0]
    for e in (fx.InternalResonance(b1.name, 80.0, 0.01, 0.05 * b1.mass, "y", tuple(corners(st, b1.name)[0])),
              fx.SpringNonuniformity(st.springs[0].name, 2.3), fx.CmOffset(b1.name, (0.01, -0.02, 0.005)),
              fx.SensorOffset(sensor, (0.0, 0.03, 0.01))):
        changed = stack_for(st, applied + [e])
        assert local_change(lin.current, changed) is not None
        try:
            got = lin.columns(lin.exact(changed))
        except ValueError:           # (a change touching most DOFs of a small stack: solved directly)
            assert name != "mit-stack-a"
            continue
        assert _relative_error(got, columns(prob, changed, m)) < 1e-7, e.cause


def test_masked_predictions_are_solved_at_training_points_only():
    """A prediction on a mask is the direct solve at the mask's training frequencies and NaN at
    frequencies held out of every TF; the same effects give the same stack object."""
    st = example("40m-cubes")
    data = syn.measure(st, ["x_cm/x_g", "z_cm/z_g"], np.geomspace(1, 300, 80), noise=0.0, rng=1)
    prob = build_problem(st, data)
    m = np.zeros(len(prob.f), bool)
    m[::2] = True
    cols = columns(prob, st, m)
    full = columns(prob, st)
    held = np.all([prob.held[t.name] for t in data.tfs], axis=0)[m]
    v = cols[("x_cm", "x_g")]
    assert np.all(np.isnan(v[held])) and np.allclose(v[~held], full[("x_cm", "x_g")][m][~held], rtol=1e-12)
    e = fx.CmOffset("top", (0.01, 0.0, 0.0))
    assert stack_for(st, [e]) is stack_for(st, [fx.CmOffset("top", (0.01, 0.0, 0.0))])


def test_pmap_gives_the_serial_results_in_order():
    """Forked workers give what evaluating in process gives, in order, and add their solves to
    the tally; one worker evaluates in process."""
    from ssstack.diagnosis.problem import SolveCount
    counter = SolveCount()

    def work(k):
        counter.n += 1
        return k * k, np.arange(k)
    got = pmap(work, range(7), counter, n_workers=2)
    assert [g[0] for g in got] == [k * k for k in range(7)] and all(len(g[1]) == k for k, g in enumerate(got))
    assert counter.n == 7
    assert pmap(work, [3], counter, n_workers=2)[0][0] == 9 and counter.n == 8
    if can_fork():
        assert pmap(lambda k: __import__("os").getpid(), range(4), n_workers=1) == [__import__("os").getpid()] * 4
