"""Frequency response functions: a result object that plots and writes itself."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np

from ..model.errors import SsstackError
from ..io.atomic import atomic_write
from ..model.stack import GroundMotion


def signal_units(stack) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """SI units of a stack's sensors (outputs) and excitations (inputs): ``m``, ``m/s``,
    ``rad``, ``N``, ``N m``, ...

    Returns
    -------
    (output_units, input_units) : tuple of str, tuple of str
    """
    powers = {"displacement": "", "velocity": "/s", "acceleration": "/s^2"}
    out = tuple(("rad" if s.kind == "rotation" else "m") + powers[s.quantity] for s in stack.sensors)
    inp = []
    for e in stack.excitations:
        if isinstance(e, GroundMotion):
            inp.append("rad" if e.dof.startswith("r") else "m")
        else:
            inp.append("N" if e.kind == "force" else "N m")
    return out, tuple(inp)


@dataclass(frozen=True, eq=False)
class FRF:
    """Complex frequency responses from named inputs to named outputs.

    Attributes
    ----------
    freq_hz : ndarray, shape (nf,)
    outputs, inputs : tuple of str
        Sensor and excitation names.
    values : ndarray, shape (nf, n_outputs, n_inputs), complex
    title : str
        Usually the stack's name.
    aliases : tuple of (name, output, input)
        Declared TF names (e.g. ``Rxx``) and what they stand for.
    output_units, input_units : tuple of str
        SI unit of each output and input (``m``, ``m/s``, ``rad``, ``N``, ...).
    """

    freq_hz: np.ndarray
    outputs: tuple
    inputs: tuple
    values: np.ndarray
    title: str = ""
    aliases: tuple = ()
    output_units: tuple = ()
    input_units: tuple = ()

    def units(self, name: str) -> str:
        """Unit of a TF's magnitude, e.g. ``m/N`` for a receptance."""
        i, j = self._pair(name)
        if not self.output_units or not self.input_units:
            return ""
        out, inp = self.output_units[i], self.input_units[j]
        out = f"({out})" if "/" in out else out
        inp = f"({inp})" if " " in inp or "/" in inp else inp
        return f"{out}/{inp}"

    def _pair(self, name: str) -> tuple[int, int]:
        for alias, out, inp in self.aliases:
            if alias == name:
                return self.outputs.index(out), self.inputs.index(inp)
        parts = name.split("/")
        if len(parts) == 2 and parts[0] in self.outputs and parts[1] in self.inputs:
            return self.outputs.index(parts[0]), self.inputs.index(parts[1])
        known = [a for a, _, _ in self.aliases] or [f"{o}/{i}" for o in self.outputs for i in self.inputs][:12]
        raise SsstackError(f"no transfer function '{name}' (known: {', '.join(known)})")

    def tf(self, name: str) -> np.ndarray:
        """The complex response of one TF, by declared name or ``sensor/excitation``."""
        i, j = self._pair(name)
        return self.values[:, i, j]

    @property
    def names(self) -> tuple[str, ...]:
        """Declared TF names, or every ``output/input`` pair when none were declared."""
        if self.aliases:
            return tuple(a for a, _, _ in self.aliases)
        return tuple(f"{o}/{i}" for o in self.outputs for i in self.inputs)

    def to_csv(self, path, tfs=None) -> None:
        """Write long-format CSV with the header ``tf,freq_hz,re,im``."""
        names = tuple(tfs) if tfs else self.names
        data = [(n, self.tf(n)) for n in names]
        with atomic_write(path, newline="") as fh:
            self._write(fh, data)

    def write_csv(self, fh, tfs=None) -> None:
        """Write the same CSV to an open text stream."""
        names = tuple(tfs) if tfs else self.names
        self._write(fh, [(n, self.tf(n)) for n in names])

    def _write(self, fh, data):
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["tf", "freq_hz", "re", "im"])
        for name, h in data:
            for f, v in zip(self.freq_hz, h):
                w.writerow([name, repr(float(f)), repr(float(v.real)), repr(float(v.imag))])

    @classmethod
    def from_csv(cls, path, title: str = "") -> "FRF":
        """Read long-format CSV ``tf,freq_hz,re,im`` (each TF on its own frequencies
        is not supported here: all TFs must share one frequency grid)."""
        from ..io.atomic import read_csv_rows

        rows: dict = {}
        for k, r in read_csv_rows(path, ("tf", "freq_hz", "re", "im"))[1]:
            try:
                f, re_, im_ = float(r["freq_hz"]), float(r["re"]), float(r["im"])
            except (TypeError, ValueError):
                raise SsstackError(f"{path}: line {k}: freq_hz, re and im must be numbers") from None
            if not all(math.isfinite(x) for x in (f, re_, im_)):
                raise SsstackError(f"{path}: line {k}: NaN or infinite value")
            rows.setdefault(r["tf"], []).append((f, complex(re_, im_)))
        if not rows:
            raise SsstackError(f"{path}: no data rows")
        names = list(rows)
        freq = np.array([f for f, _ in rows[names[0]]])
        vals = np.zeros((len(freq), len(names), 1), dtype=complex)
        for j, n in enumerate(names):
            fr = np.array([f for f, _ in rows[n]])
            if len(fr) != len(freq) or np.any(fr != freq):
                raise SsstackError(f"{path}: TF '{n}' is not on the same frequencies as '{names[0]}'")
            vals[:, j, 0] = [v for _, v in rows[n]]
        aliases = tuple((n, n, "in") for n in names)
        return cls(freq, tuple(names), ("in",), vals, title, aliases)

    def bode(self, tfs=None, axes=None, label_prefix: str = ""):
        """Bode diagram (magnitude on log axes, phase in degrees) of the chosen TFs.

        Returns the matplotlib figure.
        """
        from ..app.plots import bode

        return bode(self, tfs=tfs, axes=axes, label_prefix=label_prefix)
