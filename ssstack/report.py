"""The report: modes table, Bode plots of every declared TF and an HTML summary."""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .io_utils import atomic_directory
from .model import Stack
from .modes import modes
from .solve import frequency_response


@dataclass(frozen=True)
class Report:
    """Where a report was written and what it holds."""

    directory: Path
    html: Path
    figures: tuple


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def write_report(stack: Stack, out, *, fmin: float = 0.1, fmax: float = 1000.0, n: int = 600) -> Report:
    """Write the report of ``stack`` into directory ``out`` (replaced whole, never partial).

    The page is self-contained (figures embedded); the PNGs are also written beside it.
    """
    m = modes(stack)
    f = np.logspace(np.log10(fmin), np.log10(fmax), n)
    frf = frequency_response(stack, f)
    names = frf.names
    out = Path(out)
    figures = []
    with atomic_directory(out) as tmp:
        blocks = []
        for k, name in enumerate(names):
            data = _png(frf.bode([name]))
            fname = f"bode-{k + 1:02d}-{_safe(name)}.png"
            (tmp / fname).write_bytes(data)
            figures.append(out / fname)
            blocks.append(f'<figure><img alt="Bode {html.escape(name)}" src="data:image/png;base64,'
                          f'{base64.b64encode(data).decode()}"><figcaption>{html.escape(name)}'
                          f' — {html.escape(_tf_text(stack, name))}</figcaption></figure>')
        rows = "\n".join(
            f"<tr><td>{i}</td><td>{r['frequency_hz']:.4g}</td><td>{r['damping_ratio']:.3g}</td>"
            f"<td>{html.escape(r['label'])}</td></tr>" for i, r in enumerate(m.table(), 1))
        notes = "".join(f"<li>{html.escape(s)}</li>" for s in stack.notes)
        bodies = "".join(f"<tr><td>{html.escape(b.name)}</td><td>{b.mass:.4g}</td>"
                         f"<td>{', '.join(f'{c * 1e3:.1f}' for c in b.cm)}</td></tr>" for b in stack.bodies)
        page = _PAGE.format(
            name=html.escape(stack.name), description=html.escape(stack.description),
            nb=len(stack.bodies), ns=len(stack.springs), rows=rows, figures="\n".join(blocks),
            notes=notes or "<li>none</li>", bodies=bodies, fmin=fmin, fmax=fmax)
        (tmp / "index.html").write_text(page, encoding="utf-8")
    return Report(out, out / "index.html", tuple(figures))


def _tf_text(stack, name):
    t = stack.resolve_tf(name)
    return f"{t.sensor}/{t.excitation}"


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>ssstack report: {name}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 8px;text-align:left}}
figure{{display:inline-block;margin:0.5em}}img{{max-width:28em}}</style></head>
<body><h1>{name}</h1><p>{description}</p>
<p>{nb} bodies, {ns} springs.</p>
<h2>Bodies</h2><table><tr><th>body</th><th>mass (kg)</th><th>CM (mm)</th></tr>{bodies}</table>
<h2>Modes (springs at their DC properties)</h2>
<table><tr><th>#</th><th>frequency (Hz)</th><th>damping ratio</th><th>motion</th></tr>
{rows}</table>
<h2>Transfer functions ({fmin:g}–{fmax:g} Hz, direct frequency solve)</h2>
{figures}
<h2>Assumptions</h2><ul>{notes}</ul>
<p><small>Made by ssstack.</small></p></body></html>
"""
