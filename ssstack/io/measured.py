"""Measured transfer functions: long CSV and UFF 58 files, checked against the stack.

CSV: one row per TF and frequency, columns ``tf,freq_hz,re,im`` and optionally
``coherence`` and ``unit``; lines starting with ``#`` are comments. ``tf`` is ``sensor/excitation`` with names from the stack file
(or a TF name the stack declares). ``unit`` (e.g. ``m/m``, ``mm/N``, ``m/s^2/N``) is checked
against what the TF measures and converted to SI; without it the values are SI.

UFF 58 (read with pyuff): each function's response node and direction, and reference node
and direction, are mapped to a sensor and an excitation by their ``uff = [node, direction]``
keys in the stack file.

Nothing is silently dropped: unknown names, frequencies not strictly increasing within a TF,
NaN or infinite values, a coherence outside [0, 1], a TF given twice and units of the wrong
dimension are errors that name the file, the row or function, and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model import units
from ..model.errors import SsstackError
from ..model.stack import GroundMotion, Stack


@dataclass(frozen=True, eq=False)
class MeasuredTF:
    """One measured transfer function (SI units).

    Attributes
    ----------
    name : str
        ``sensor/excitation``.
    sensor, excitation : str
    freq_hz : (n,) array, strictly increasing
    values : (n,) complex array
    coherence : (n,) array in [0, 1], or None
    """

    name: str
    sensor: str
    excitation: str
    freq_hz: np.ndarray
    values: np.ndarray
    coherence: np.ndarray | None = None

    def weights(self) -> np.ndarray:
        """Relative weights of the points: ``coh / (1 - coh)`` (the inverse variance of an
        H1 estimate), capped at coherence 0.999, normalised to a mean of 1; ones without
        coherence."""
        if self.coherence is None:
            return np.ones(len(self.freq_hz))
        c = np.clip(self.coherence, 0.0, 0.999)
        w = c / (1 - c)
        m = w.mean()
        return w / m if m > 0 else np.ones_like(w)


@dataclass(frozen=True, eq=False)
class MeasuredData:
    """A set of measured TFs of one stack, and where they came from."""

    tfs: tuple
    source: str = ""

    @property
    def names(self) -> tuple:
        return tuple(t.name for t in self.tfs)

    def tf(self, name: str) -> MeasuredTF:
        for t in self.tfs:
            if t.name == name:
                return t
        raise SsstackError(f"{self.source}: no measured TF '{name}' (there are: {', '.join(self.names)})")

    def all_frequencies(self) -> np.ndarray:
        return np.unique(np.concatenate([t.freq_hz for t in self.tfs]))

    def to_csv(self, path, comments=()) -> None:
        """Write the long CSV (SI, with coherence when every TF has it), with ``comments`` as
        leading ``#`` lines; never a partial file."""
        from .atomic import atomic_write

        coh = all(t.coherence is not None for t in self.tfs)
        lines = [f"# {c}" for c in comments] + ["tf,freq_hz,re,im" + (",coherence" if coh else "")]
        for t in self.tfs:
            for k, (f, h) in enumerate(zip(t.freq_hz, t.values)):
                row = f"{t.name},{float(f)!r},{float(h.real)!r},{float(h.imag)!r}"
                if coh:
                    row += f",{float(t.coherence[k])!r}"
                lines.append(row)
        with atomic_write(path, encoding="utf-8") as fh:
            fh.write("\n".join(lines) + "\n")


def tf_unit(stack: Stack, sensor: str, excitation: str) -> str:
    """The SI unit of ``sensor/excitation`` (e.g. ``m/m``, ``m/N``, ``m/s^2/N``)."""
    s = next(x for x in stack.sensors if x.name == sensor)
    e = next(x for x in stack.excitations if x.name == excitation)
    out = ("rad" if s.kind == "rotation" else "m") + {"displacement": "", "velocity": "/s",
                                                      "acceleration": "/s^2"}[s.quantity]
    if isinstance(e, GroundMotion):
        inp = "rad" if e.dof.startswith("r") else "m"
    else:
        inp = "N" if e.kind == "force" else "N*m"
    return f"{out}/{inp}"


def _resolve(stack: Stack, name: str, where: str):
    sensors = {s.name for s in stack.sensors}
    excs = {e.name for e in stack.excitations}
    declared = {t.name: (t.sensor, t.excitation) for t in stack.tfs if t.name}
    if name in declared:
        return declared[name]
    parts = name.split("/")
    if len(parts) != 2:
        raise SsstackError(f"{where}: TF '{name}' is not 'sensor/excitation' nor a TF declared in stack "
                           f"'{stack.name}'")
    s, e = parts
    if s not in sensors:
        raise SsstackError(f"{where}: TF '{name}': no sensor '{s}' in stack '{stack.name}' "
                           f"(sensors: {', '.join(sorted(sensors))})")
    if e not in excs:
        raise SsstackError(f"{where}: TF '{name}': no excitation '{e}' in stack '{stack.name}' "
                           f"(excitations: {', '.join(sorted(excs))})")
    return s, e


def _unit_factor(unit: str, expected: str, where: str) -> float:
    """Factor converting values in ``unit`` to the SI ``expected`` unit
    (:func:`ssstack.model.units.conversion_factor`), or an error naming ``where``."""
    try:
        return units.conversion_factor(unit, expected)
    except units.UnitMismatchError as exc:
        raise SsstackError(f"{where}: unit {unit!r} has dimension {exc.dimension}, but this TF is in "
                           f"{expected} ({exc.target_dimension})") from None
    except units.QuantityError:
        raise SsstackError(f"{where}: unknown unit {unit!r}") from None


def _finish(stack, rows_by_tf, where_of, source):
    out = []
    for name, rows in rows_by_tf.items():
        s, e = _resolve(stack, name, where_of(name))
        f = np.array([r[0] for r in rows])
        h = np.array([r[1] for r in rows])
        c = [r[2] for r in rows]
        if any(x is None for x in c) and not all(x is None for x in c):
            raise SsstackError(f"{where_of(name)}: TF '{name}': coherence given on some rows only")
        coh = None if c[0] is None else np.array(c, float)
        d = np.diff(f)
        if np.any(d <= 0):
            k = int(np.nonzero(d <= 0)[0][0])
            raise SsstackError(f"{where_of(name)}: TF '{name}': frequencies must be strictly increasing "
                               f"({f[k]:g} Hz is followed by {f[k + 1]:g} Hz)")
        if np.any(f < 0):
            raise SsstackError(f"{where_of(name)}: TF '{name}': negative frequency")
        tfname = f"{s}/{e}"
        if any(t.name == tfname for t in out):
            raise SsstackError(f"{where_of(name)}: TF '{tfname}' is given twice (as '{name}' too)")
        out.append(MeasuredTF(tfname, s, e, f, h, coh))
    if not out:
        raise SsstackError(f"{source}: no transfer functions")
    return MeasuredData(tuple(out), source)


def read_csv(path, stack: Stack) -> MeasuredData:
    """Read a long CSV of measured TFs (see the module docstring)."""
    from .atomic import read_csv_rows

    src = str(path)
    cols, rows = read_csv_rows(path, ("tf", "freq_hz", "re", "im"))
    need = {"tf", "freq_hz", "re", "im"}
    extra = set(cols) - need - {"coherence", "unit"}
    if extra:
        raise SsstackError(f"{src}: unknown column(s) {', '.join(sorted(extra))} (expected tf,freq_hz,re,im,"
                           "coherence,unit)")
    rows_by_tf: dict = {}
    factor: dict = {}
    for i, row in rows:
        where = f"{src}, line {i}"
        name = (row.get("tf") or "").strip()
        if not name:
            raise SsstackError(f"{where}: empty tf")
        try:
            f = float(row["freq_hz"])
            re_, im_ = float(row["re"]), float(row["im"])
            coh = float(row["coherence"]) if "coherence" in cols and (row["coherence"] or "").strip() else None
        except (TypeError, ValueError):
            raise SsstackError(f"{where}: freq_hz, re, im and coherence must be numbers") from None
        if not all(np.isfinite([f, re_, im_])):
            raise SsstackError(f"{where}: TF '{name}': freq_hz, re and im must be finite (got "
                               f"{row['freq_hz']}, {row['re']}, {row['im']})")
        if coh is not None and not 0.0 <= coh <= 1.0:
            raise SsstackError(f"{where}: TF '{name}': coherence must be in [0, 1], got {coh:g}")
        if name not in factor:
            s, e = _resolve(stack, name, where)
            unit = (row.get("unit") or "").strip() if "unit" in cols else ""
            factor[name] = (_unit_factor(unit, tf_unit(stack, s, e), f"{where}: TF '{name}'") if unit else 1.0,
                            unit)
        elif "unit" in cols and (row.get("unit") or "").strip() != factor[name][1]:
            raise SsstackError(f"{where}: TF '{name}': unit changes from {factor[name][1]!r} to "
                               f"{(row.get('unit') or '').strip()!r}")
        rows_by_tf.setdefault(name, []).append((f, complex(re_, im_) * factor[name][0], coh))
    return _finish(stack, rows_by_tf, lambda n: src, src)


def read_uff(path, stack: Stack) -> MeasuredData:
    """Read UFF 58 functions; nodes and directions map to sensors and excitations by their
    ``uff = [node, direction]`` keys in the stack file."""
    try:
        import pyuff
    except ImportError:
        raise SsstackError("reading UFF files needs pyuff (pip install pyuff)") from None
    src = str(path)
    if not Path(path).is_file():
        raise SsstackError(f"{src}: no such file")
    sensors = {tuple(s.uff): s.name for s in stack.sensors if getattr(s, "uff", None)}
    excs = {tuple(e.uff): e.name for e in stack.excitations if getattr(e, "uff", None)}
    if not sensors or not excs:
        raise SsstackError(f"{src}: stack '{stack.name}' maps no sensors or excitations to UFF nodes "
                           "(give them uff = [node, direction])")
    try:
        sets = pyuff.UFF(src).read_sets()
    except Exception as exc:      # pyuff raises bare Exception (and TypeError, ValueError...) on a malformed file
        raise SsstackError(f"{src}: not a readable UFF file ({type(exc).__name__}: {exc})") from None
    if isinstance(sets, dict):
        sets = [sets]
    rows_by_tf: dict = {}
    where = {}
    for k, d in enumerate(sets):
        if int(d.get("type", 0)) != 58:
            continue
        w = f"{src}, function {k + 1}"
        rsp = (int(d["rsp_node"]), int(d["rsp_dir"]))
        ref = (int(d["ref_node"]), int(d["ref_dir"]))
        if rsp not in sensors:
            raise SsstackError(f"{w}: response node {rsp[0]} direction {rsp[1]} is no sensor's uff "
                               f"(mapped: {sorted(sensors)})")
        if ref not in excs:
            raise SsstackError(f"{w}: reference node {ref[0]} direction {ref[1]} is no excitation's uff "
                               f"(mapped: {sorted(excs)})")
        name = f"{sensors[rsp]}/{excs[ref]}"
        f = np.asarray(d["x"], float)
        h = np.asarray(d["data"])
        if not np.iscomplexobj(h):
            raise SsstackError(f"{w}: TF '{name}': expected complex data (ordinate data type 5 or 6)")
        if len(f) != len(h) or not np.all(np.isfinite(f)) or not np.all(np.isfinite(h)):
            raise SsstackError(f"{w}: TF '{name}': frequencies and values must be finite and of equal length")
        if name in rows_by_tf:
            raise SsstackError(f"{w}: TF '{name}' is given twice")
        rows_by_tf[name] = [(float(a), complex(b), None) for a, b in zip(f, h)]
        where[name] = w
    if not rows_by_tf:
        raise SsstackError(f"{src}: no UFF 58 functions")
    return _finish(stack, rows_by_tf, lambda n: where.get(n, src), src)


def read_measured(path, stack: Stack) -> MeasuredData:
    """A CSV or UFF file (by extension: .uff, .unv, .58 are UFF), or a bundled data set name."""
    p = Path(path)
    if not p.exists():
        from .examples import measured_path
        bundled = measured_path(str(path))
        if bundled is None:
            from .examples import measured_names
            raise SsstackError(f"{path}: no such file (nor a bundled data set: {', '.join(measured_names())})")
        p = bundled
    if p.suffix.lower() in (".uff", ".unv", ".58"):
        return read_uff(p, stack)
    return read_csv(p, stack)
