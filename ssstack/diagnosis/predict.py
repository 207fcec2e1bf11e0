"""What a measurement of a stack shows: the direct solve with the stack's measurement effects applied."""

from __future__ import annotations

from dataclasses import replace

from ..frequency.solve import frequency_response
from ..model.extensions import BaseRocking, DriveCrossCoupling
from ..model.stack import GroundMotion, Stack


def responses(stack: Stack, f_hz, sensors, extra_ground=()):
    """Direct-solve responses of ``sensors`` to every excitation of the stack and to the ground
    DOFs ``extra_ground`` (added as ground excitations if the stack lacks them).

    Returns
    -------
    dict
        ``(sensor, excitation) -> (nf,) complex``, and ``"_ground"``: the names of the ground
        excitations.
    """

    have = {e.dof + "_g": e.name for e in stack.excitations if isinstance(e, GroundMotion)}
    names = {e.name for e in stack.excitations}
    extra = [GroundMotion(d, d[:-2]) for d in extra_ground if d not in have and d not in names]
    st = replace(stack, excitations=tuple(stack.excitations) + tuple(extra), tfs=()) if extra else replace(stack, tfs=())
    frf = frequency_response(st, f_hz)
    out = {"_ground": tuple(e.name for e in st.excitations if isinstance(e, GroundMotion))}
    for s in sensors:
        i = frf.outputs.index(s)
        for j, e in enumerate(frf.inputs):
            out[(s, e)] = frf.values[:, i, j]
    for d, name in have.items():            # ground DOFs by their DOF name too
        for s in sensors:
            out.setdefault((s, d), out[(s, name)])
    return out


def predict(stack: Stack, f_hz, tfs, *, columns=None):
    """What a measurement of ``stack`` shows for the TFs ``tfs`` (``sensor/excitation``):
    the direct solve with ``stack.measurement`` applied in order. Returns ``name -> (nf,)``."""
    need = set()
    for e in stack.measurement:
        if isinstance(e, BaseRocking):
            need.add(e.rot_axis())
        if isinstance(e, DriveCrossCoupling):
            need.add(e.into)
    if columns is None:
        columns = responses(stack, f_hz, sorted({t.split("/")[0] for t in tfs}), sorted(need))
    out = {}
    for name in tfs:
        s, e = name.split("/")
        H = columns[(s, e)]
        for eff in stack.measurement:
            H = eff.measure(name, f_hz, H, columns)
        out[name] = H
    return out
