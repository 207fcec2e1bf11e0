"""The diagnosis written out: the extended stack file, ``diagnosis.json`` and a comparison plot
per TF (the ``diagnose`` command's files)."""

from __future__ import annotations

import json

from ..diagnosis.diagnose import Diagnosis, diagnose_and_compare
from ..io.atomic import check_directory, ensure_directory, save_figure, write_text
from ..io.measured import MeasuredData, tf_unit
from ..io.stackfile import dumps
from ..model.stack import Stack
from .plots import comparison_plot


def write_diagnosis(stack: Stack, data: MeasuredData, out, *, flexible: bool = False,
                    **kwargs) -> tuple[Diagnosis, dict]:
    """Diagnose and write into directory ``out`` (created if missing).

    Parameters
    ----------
    stack : Stack
        The model.
    data : MeasuredData
        The measured TFs.
    out : path-like
        The directory: it gets the extended stack file ``<name>-extended.toml``,
        ``diagnosis.json`` and a comparison plot per TF (model, extended model, data and
        residuals). Each file is written whole; nothing else in ``out`` is touched.
    flexible : bool
        Also refit each internal resonance's body as its flexible model
        (:mod:`ssstack.diagnosis.flexible_refit`): ``flexible_refits`` in the JSON, with the held-out
        gain against the resonance, and each refitted extended stack as
        ``<name>-refit-<body>-<finding number>.toml``.
    **kwargs
        Passed to :func:`ssstack.diagnosis.diagnose.diagnose`.

    Returns
    -------
    (Diagnosis, dict)
        The diagnosis and the JSON written.
    """
    out = check_directory(out)
    res, before, after = diagnose_and_compare(stack, data, **kwargs)
    ext_name = f"{stack.name}-extended.toml"
    info = res.to_json(str(out / ext_name))
    info["comparison_before"] = before.to_json()
    info["comparison_after"] = after.to_json()
    links = body_mode_links(stack, res.findings)
    if links:
        info["predicted_body_modes"] = links
    refits = _flexible_refits(stack, data, res) if flexible else []
    files = {}
    for r in refits:
        if r.stack is not None:
            files[r.finding] = out / f"{stack.name}-refit-{r.body}-{r.finding + 1}.toml"
    if flexible:
        info["flexible_refits"] = [r.to_json(str(files[r.finding]) if r.finding in files else None) for r in refits]
    ensure_directory(out)
    write_text(out / ext_name, dumps(res.extended))
    for r in refits:
        if r.finding in files:
            write_text(files[r.finding], dumps(r.stack))
    write_text(out / "diagnosis.json", json.dumps(info, indent=1))
    import matplotlib.pyplot as plt     # here, as in the plots: only when figures are drawn
    for k, t in enumerate(data.tfs):
        fig = comparison_plot(before.tf(t.name), after.tf(t.name), title=f"{stack.name}: {t.name}",
                              unit=tf_unit(stack, t.sensor, t.excitation))
        try:
            save_figure(fig, out / f"compare-{k + 1:02d}-{t.name.replace('/', '_')}.png", dpi=100)
        finally:
            plt.close(fig)
    return res, info


def _flexible_refits(stack: Stack, data: MeasuredData, res: Diagnosis) -> list:
    from ..diagnosis.diagnose import problem_for
    from ..diagnosis.flexible_refit import flexible_refits

    return flexible_refits(problem_for(stack, data), stack, res.findings, res.error_after_db)


def body_mode_links(stack: Stack, findings) -> list[dict]:
    """Each ``internal_resonance`` finding beside its body's predicted modes: the nearest free-free elastic
    mode (its effective mass ``1 / phi_d(p)^2`` at the finding's point along its direction) and the nearest
    in-stack internal mode of that body; for a rigid body, a note saying how to predict them."""
    import numpy as np

    from ..frequency.flexible import body_modes
    from ..frequency.modes import modes
    from ..model.geometry import AXIS_VECTORS

    out, stack_modes = [], None
    for k, f in enumerate(findings):
        if f.cause != "internal_resonance" or f.parameters.get("body") not in {b.name for b in stack.bodies}:
            continue
        body = stack.body(f.parameters["body"])
        fhz = float(f.parameters["frequency_hz"])
        entry = {"finding": k, "body": body.name, "finding_hz": fhz}
        if body.flexible is None:
            entry["note"] = "the body is rigid in the model: give it a flexible table to predict its internal modes"
            out.append(entry)
            continue
        bm = body_modes(stack, body.name)
        j = int(np.argmin(np.abs(bm.frequency_hz - fhz)))
        d = np.asarray(AXIS_VECTORS.get(str(f.parameters.get("direction", "z")), (0.0, 0.0, 1.0)))
        point = getattr(f.effect, "point", None)
        phi = body.free_modes().at([body.cm if point is None else point])[0][:, j] @ d
        entry["free_mode"] = {"number": j + 1, "frequency_hz": float(bm.frequency_hz[j]), "label": bm.labels[j],
                              "effective_mass_kg": float(1 / phi ** 2) if phi else None}
        stack_modes = modes(stack) if stack_modes is None else stack_modes
        own = [(fq, lab) for fq, lab in zip(stack_modes.frequency_hz, stack_modes.labels)
               if lab.startswith(f"{body.name} internal")]
        if own:
            fq, lab = min(own, key=lambda x: abs(x[0] - fhz))
            entry["in_stack_mode"] = {"frequency_hz": float(fq), "label": lab}
        out.append(entry)
    return out
