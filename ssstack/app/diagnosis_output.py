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


def write_diagnosis(stack: Stack, data: MeasuredData, out, **kwargs) -> tuple[Diagnosis, dict]:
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
    ensure_directory(out)
    write_text(out / ext_name, dumps(res.extended))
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
