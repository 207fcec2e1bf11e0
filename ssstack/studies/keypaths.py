"""Key paths into a stack file's data, and changes made through them.

A key path names a number, quantity or vector in the stack file: ``stack.mass``,
``spring[pad11].at[0]`` (springs and bodies by name, vector components by index),
``stiffness.compression.k1``. :func:`apply_change` scales, offsets or sets the value in
place, keeping the unit it is written in.
"""

from __future__ import annotations

import copy
import re
import tomllib
from pathlib import Path
from typing import NamedTuple

from ..model import units
from ..model.errors import SsstackError

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*)(?:\[([^\]]+)\])?(?:\[(\d+)\])?$")


class Location(NamedTuple):
    """Where a key path points: ``container[name]``, component ``component`` of a vector
    (None: the whole value)."""

    container: dict
    name: str
    component: int | None


class _Part(NamedTuple):
    name: str
    selector: str | None      # a table's name in an array of tables, or an index
    component: str | None


def _part(key: str, text: str) -> _Part:
    m = _PART.match(text)
    if not m:
        raise SsstackError(f"parameter key '{key}': cannot read '{text}'")
    return _Part(m.group(1), m.group(2), m.group(3))


def _own_copy(data: dict, cur, name: str) -> None:
    """A spring's key that comes from its ``[spring_type]`` template is copied into the
    spring first, so that one pad can be changed alone (``spring[pad11].kz.scale``)."""
    if isinstance(cur, dict) and name not in cur and "type" in cur:
        tmpl = data.get("spring_type", {}).get(cur["type"], {})
        if name in tmpl:
            cur[name] = copy.deepcopy(tmpl[name])


def _named(key: str, name: str, tables, sel: str) -> dict:
    if not isinstance(tables, list):
        raise SsstackError(f"parameter key '{key}': '{name}' is not an array of tables")
    hits = [t for t in tables if isinstance(t, dict) and t.get("name") == sel]
    if not hits:
        known = ", ".join(str(t.get("name")) for t in tables if isinstance(t, dict))
        raise SsstackError(f"parameter key '{key}': no {name} named '{sel}' ({known})")
    return hits[0]


def locate(data: dict, key: str) -> Location:
    """Where the key path ``key`` (like ``spring[pad11].at[0]``) points in ``data``."""
    parts = key.split(".")
    cur = data
    for k, text in enumerate(parts):
        part = _part(key, text)
        last = k == len(parts) - 1
        _own_copy(data, cur, part.name)
        if not isinstance(cur, dict) or part.name not in cur:
            raise SsstackError(f"parameter key '{key}': no '{part.name}' in the stack file")
        nxt = cur[part.name]
        if part.selector is not None and not part.selector.isdigit():
            if last:
                _named(key, part.name, nxt, part.selector)
                raise SsstackError(f"parameter key '{key}': names a table, not a value")
            cur = _named(key, part.name, nxt, part.selector)
            continue
        comp = part.selector if part.selector is not None else part.component   # a plain index
        if last:
            return Location(cur, part.name, None if comp is None else int(comp))
        if comp is not None:
            raise SsstackError(f"parameter key '{key}': an index only on the last part")
        cur = nxt
    raise SsstackError(f"parameter key '{key}': empty")


def read_value(value, key: str) -> units.Reading:
    """The numbers and unit of a stack-file value: 1.5, "2 in", "[1, 2, 3] in", [1, 2, 3]."""
    try:
        return units.reading(value)
    except units.QuantityError:
        raise SsstackError(f"parameter key '{key}': {value!r} is not a number, quantity or vector") from None


def to_file_unit(value, unit: str, key: str) -> float:
    """A spec value (a number in SI or a quantity string) in the file's ``unit``."""
    si = units.quantity(value, None, f"parameter '{key}'", _error)
    return units.from_si(si, unit)


def _error(where: str, message: str) -> SsstackError:
    return SsstackError(f"{where}: {message}")


def _changed(x: float, how: str, value, unit: str, key: str) -> float:
    if how == "scale":
        return x * float(value)
    if how == "offset":
        return x + to_file_unit(value, unit, key)
    if how == "set":
        return to_file_unit(value, unit, key)
    raise SsstackError(f"parameter '{key}': expected scale, offset or set")


def apply_change(data: dict, key: str, how: str, value) -> None:
    """Change the stack-file data in place: ``how`` is scale, offset or set."""
    loc = locate(data, key)
    old = read_value(loc.container[loc.name], key)
    nums = list(old.numbers)
    if loc.component is not None and not (old.is_vector and loc.component < len(nums)):
        raise SsstackError(f"parameter key '{key}': index {loc.component} out of range")
    for i in range(len(nums)) if loc.component is None else [loc.component]:
        nums[i] = _changed(nums[i], how, value, old.unit, key)
    loc.container[loc.name] = old._replace(numbers=tuple(nums)).text()


def stack_data(stack_name: str) -> dict:
    """The data of a stack file or of a bundled example, as read from its TOML."""
    from ..io.atomic import parse_toml, read_text
    from ..io.examples import example_names, example_path
    p = Path(stack_name)
    if p.exists():
        return parse_toml(read_text(p), str(p))
    if stack_name in example_names():
        return tomllib.loads(example_path(stack_name).read_text(encoding="utf-8"))
    raise SsstackError(f"{stack_name}: no such stack file or bundled example")
