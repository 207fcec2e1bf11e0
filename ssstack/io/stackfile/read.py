"""Reading a whole stack file: the ``[stack]`` head, then each section in order."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from ...model.errors import StackFileError
from ...model.stack import Stack
from ..atomic import InputFileError, parse_toml
from .bodies import read_bodies, read_nodes
from .extensions import apply_extensions, read_measurement
from .reader import FileReader
from .signals import (
    read_actuator,
    read_control_sensor,
    read_excitation,
    read_sensor,
    read_tfs,
)
from .springs import read_models, read_spring, read_templates

_TOP_KEYS = {"stack", "stiffness", "spring_type", "body", "node", "spring", "excitation", "sensor", "measurement",
             "extension", "actuator", "control_sensor"}
_STACK_KEYS = {"name", "description", "notes", "ground_reference", "tfs"}


class _Head(NamedTuple):
    """The ``[stack]`` table: name, description, notes, ground reference (its ``tfs`` are
    read after the sensors)."""

    table: dict
    name: str
    description: str
    notes: tuple[str, ...]
    ground_reference: tuple[float, ...]


def _head(r: FileReader, data: dict) -> _Head:
    head = r.table(data.get("stack", {}), "stack")
    r.keys(head, _STACK_KEYS, "stack")
    name = r.string(head, "name", "stack")
    description = r.string(head, "description", "stack", default="")
    notes = head.get("notes", [])
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise r.error("stack.notes", "expected a list of strings")
    ref = r.vec(head.get("ground_reference", [0, 0, 0]), "length", "stack.ground_reference")
    return _Head(head, name, description, tuple(notes), ref)


def _each(r: FileReader, data: dict, section: str, read, *args) -> tuple:
    """``read(r, table, key, *args)`` for each table of the array ``section``."""
    return tuple(read(r, r.table(t, f"{section}[{i}]"), f"{section}[{i}]", *args)
                 for i, t in enumerate(r.array(data, section)))


def stack_from_dict(data: dict, source: str = "<dict>") -> Stack:
    """Build a :class:`Stack` from parsed stack-file data.

    Parameters
    ----------
    data : dict
        The file's tables (as :mod:`tomllib` gives them).
    source : str, optional
        The file named in errors.

    Returns
    -------
    Stack

    Raises
    ------
    StackFileError
        Naming ``source``, the key path and what was expected.
    """
    r = FileReader(source)
    data = r.table(data, "")
    r.keys(data, _TOP_KEYS, "")
    head = _head(r, data)
    r = read_templates(read_models(r, data), data)
    bodies = read_bodies(r, data)
    names = {b.name: b for b in bodies}
    nodes = read_nodes(r, data, bodies)
    springs = _each(r, data, "spring", read_spring, set(names) | {n.name for n in nodes})
    excitations = _each(r, data, "excitation", read_excitation, set(names))
    sensors = _each(r, data, "sensor", read_sensor, names)
    tfs = read_tfs(r, head.table.get("tfs", []), "stack.tfs")
    measurement = read_measurement(r, data)
    actuators = _each(r, data, "actuator", read_actuator, set(names))
    control_sensors = _each(r, data, "control_sensor", read_control_sensor, set(names))
    stack = r.build("", Stack, head.name, bodies, springs, excitations, sensors, tfs, head.ground_reference,
                    head.description, head.notes, nodes, measurement, actuators, control_sensors)
    return apply_extensions(r, data, stack)


def read_stack(path) -> Stack:
    """Read a stack file (TOML).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Stack

    Raises
    ------
    StackFileError
        If the file cannot be read, is not TOML, or is not a valid stack file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise StackFileError(str(path), "", f"cannot read the file ({exc.__class__.__name__}: {exc})") from None
    try:
        data = parse_toml(text, str(path))
    except InputFileError as exc:
        raise StackFileError(str(path), "", exc.detail) from None
    return stack_from_dict(data, str(path))
