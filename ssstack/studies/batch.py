"""The metrics of a chunk of variants from the compiled assembly, computed in batches.

A chunk is cut into batches of a few megabytes; each batch's matrices are built as nominal +
updates (:meth:`~ssstack.frequency.parametric.ParametricAssembly.matrices`), its responses
solved once for every variant and frequency the metrics need (the sweep's grid where a
``worst_case`` or ``noise_rms`` looks, and each ``tf_magnitude``'s frequency), its modes
found by :func:`~ssstack.frequency.variant_modes.variant_modes`; every metric is then an
array operation over the batch: ``sigma_max`` by batched SVD, the noise RMS from the same
responses. The metrics are defined as in :mod:`ssstack.studies.metrics`.
"""

from __future__ import annotations

import numpy as np

from ..frequency.noise import ground_asd
from ..frequency.variant_modes import variant_modes
from ..model.errors import SsstackError
from ..model.stack import GroundMotion

#: Variants per batch (their matrices, responses and modes; the solves go in smaller blocks).
BATCH = 256
#: Steps of iterative refinement after the batched LU solve. The direct solve refines once
#: (it makes entries 1e-12 of the largest accurate); the metrics here (peaks, sigma_max over a
#: band, RMS) are set by the large entries, where the LU solve with partial pivoting is
#: already accurate to round-off, and each chunk's first variant is checked against the
#: refined rebuild. Refining would double the cost of a sweep.
REFINE = 0
#: The responses' engines (:func:`reduction.bordered.transfer`): ``"auto"`` takes the compiled
#: bordered-elimination kernel when numba is installed, numpy's LAPACK solve otherwise.
ENGINES = ("auto", "kernel", "lapack")


def _noise_band(m, f):
    top = 10.0 if m.get("ground", "nlnm") in ("nlnm", "nhnm") else f[-1]
    return (f >= float(m.get("fmin", f[0]))) & (f <= min(f[-1], top))


def _ground_dofs(stack):
    dofs = [e.name for e in stack.excitations if isinstance(e, GroundMotion) and e.dof in ("x", "y", "z")]
    if not dofs:
        raise SsstackError(f"stack '{stack.name}': no translational ground excitation (x_g, y_g or z_g)")
    return dofs


class Plan:
    """What the metrics need solved: frequencies, excitations and sensors (by name)."""

    def __init__(self, stack, metrics, f):
        self.stack, self.metrics, self.f = stack, metrics, f
        grid = np.zeros(len(f), bool)
        extra, exc, sens = [], [], []
        for m in metrics:
            kind = m["kind"]
            if kind == "worst_case":
                band = m.get("band", [f[0], f[-1]])
                grid |= (f >= band[0]) & (f <= band[1])
                exc += list(m["inputs"])
                sens += list(m["outputs"])
            elif kind == "tf_magnitude":
                t = stack.resolve_tf(m["tf"])
                extra.append(float(m["at_hz"]))
                exc.append(t.excitation)
                sens.append(t.sensor)
            elif kind == "noise_rms":
                grid |= _noise_band(m, f)
                exc += _ground_dofs(stack)
                sens.append(m["sensor"])
        self.grid = np.nonzero(grid)[0]
        self.freqs = np.concatenate([f[self.grid], np.array(extra, float)])
        self.exc = list(dict.fromkeys(exc))
        self.sens = list(dict.fromkeys(sens))
        self.modes = any(m["kind"] == "mode_frequency" for m in metrics)

    def at_grid(self, H, sel):
        """The responses at the grid points ``sel`` (booleans over the sweep's grid)."""
        pos = np.full(len(self.f), -1)
        pos[self.grid] = np.arange(len(self.grid))
        return H[:, pos[sel]]


class _Batch:
    """One batch's responses ``H`` (nv, n_freqs, n_sensors, n_excitations) and modes."""

    def __init__(self, plan: Plan, vm, engine: str, threads: int):
        self.plan = plan
        asm = vm.asm
        self.H = None
        if len(plan.freqs) and plan.exc:
            ie = [asm.exc_names.index(e) for e in plan.exc]
            js = [asm.sensor_names.index(s) for s in plan.sens]
            self.H = vm.responses(plan.freqs, ie, js, refine=REFINE, engine=engine, threads=threads)
        self.modes = variant_modes(vm, [b.name for b in plan.stack.bodies]) if plan.modes else None

    def block(self, H, outputs, inputs):
        p = self.plan
        return H[..., [p.sens.index(o) for o in outputs], :][..., [p.exc.index(i) for i in inputs]]


def _b_mode(b: _Batch, m, f):
    fr = b.modes.frequency_hz
    if "index" in m:
        return fr[:, int(m["index"])]
    if "starts_with" in m:
        hit = b.modes.matching(lambda s: s.startswith(m["starts_with"]))
    else:
        hit = b.modes.matching(lambda s: m["label"] in s)
    nth = int(m.get("nth", 0))
    count = np.cumsum(hit, axis=1)
    ok = hit & (count == nth + 1)
    if not np.all(ok.any(axis=1)):
        raise SsstackError(f"metric '{m['name']}': no mode labelled '{m.get('label', m.get('starts_with'))}' "
                           f"(number {nth})")
    return fr[np.arange(len(fr)), np.argmax(ok, axis=1)]


def _b_tf(b: _Batch, m, f):
    t = b.plan.stack.resolve_tf(m["tf"])
    k = len(b.plan.grid) + [x["name"] for x in b.plan.metrics if x["kind"] == "tf_magnitude"].index(m["name"])
    return np.abs(b.block(b.H[:, k], [t.sensor], [t.excitation])[:, 0, 0])


def _b_worst(b: _Batch, m, f):
    band = m.get("band", [f[0], f[-1]])
    H = b.block(b.plan.at_grid(b.H, (f >= band[0]) & (f <= band[1])), m["outputs"], m["inputs"])
    if H.shape[-1] == 1 and H.shape[-2] == 1:
        s = np.abs(H[..., 0, 0])
    else:
        s = np.linalg.svd(H, compute_uv=False)[..., 0]
    return s.max(axis=1)


def _b_noise(b: _Batch, m, f):
    sel = _noise_band(m, f)
    fn = f[sel]
    g = ground_asd(m.get("ground", "nlnm"), fn)
    if np.any(~np.isfinite(g)):
        raise SsstackError(f"the ground spectrum does not cover {fn.min():g}-{fn.max():g} Hz")
    T = b.block(b.plan.at_grid(b.H, sel), [m["sensor"]], _ground_dofs(b.plan.stack))[:, :, 0, :]
    contrib = np.abs(T) * g[None, :, None]
    asd = np.sqrt(np.sum(contrib ** 2, axis=2))
    return np.sqrt(np.trapezoid(asd ** 2, fn, axis=1))


BATCH_METRICS = {"mode_frequency": _b_mode, "tf_magnitude": _b_tf, "worst_case": _b_worst, "noise_rms": _b_noise}


def evaluate_compiled(compiled, plan: Plan, params, chunk, *, engine: str = "auto", threads: int = 1) -> dict:
    """Every metric of the variants ``chunk``: {name: (n_variants,) array}, or None where a
    batch gives a non-finite value or a singular system (the caller rebuilds those).

    ``engine``: the responses' (one of :data:`ENGINES`; ``"auto"``: the compiled kernel when
    numba is installed); ``threads``: the kernel's threads over a batch's variants (it
    releases the GIL; the same numbers bit for bit); 1 by default."""
    x = compiled.values(params, chunk)
    if np.any(x[:, [c.kind == "factor" for c in compiled.columns]] <= 0) or not np.all(np.isfinite(x)):
        return None                      # a non-positive stiffness or mass: the rebuild says what is wrong
    out = {m["name"]: np.empty(len(chunk)) for m in plan.metrics}
    step = BATCH
    f = plan.f
    for a in range(0, len(chunk), step):
        vm = compiled.parametric.matrices(x[a:a + step])
        try:
            if not vm.restrained(6 * len(plan.stack.bodies)):
                return None
            b = _Batch(plan, vm, engine, threads)
        except np.linalg.LinAlgError:
            return None
        for m in plan.metrics:
            out[m["name"]][a:a + step] = BATCH_METRICS[m["kind"]](b, m, f)
    if not all(np.all(np.isfinite(v)) for v in out.values()):
        return None
    return out
