"""The bundled example stacks (the seeds' stacks)."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from ..model.errors import SsstackError
from ..model.stack import Stack
from .stackfile import read_stack, stack_from_dict


def _folder():
    return resources.files("ssstack").joinpath("data/examples")


def example_names() -> tuple[str, ...]:
    """Names of the bundled examples."""
    return tuple(sorted(p.name[:-5] for p in _folder().iterdir() if p.name.endswith(".toml")))


def example_path(name: str):
    """Path of a bundled example's stack file."""
    if name not in example_names():
        raise SsstackError(f"no bundled example '{name}' (examples: {', '.join(example_names())})")
    return _folder().joinpath(f"{name}.toml")


def example(name: str) -> Stack:
    """Load a bundled example stack by name."""
    p = example_path(name)
    return stack_from_dict(tomllib.loads(p.read_text(encoding="utf-8")), f"examples/{name}.toml")


def load(stack: str) -> Stack:
    """A stack from a stack-file path or a bundled example name."""
    p = Path(stack)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise SsstackError(f"{stack}: no such file")
        return read_stack(p)
    return example(stack)


def _measured_folder():
    return resources.files("ssstack").joinpath("data/measured")


def measured_names() -> tuple[str, ...]:
    """Names of the bundled (synthetic) measured data sets, e.g. ``40m-cubes-air``."""
    return tuple(sorted(p.name[:-4] for p in _measured_folder().iterdir() if p.name.endswith(".csv")))


def measured_path(name: str):
    """Path of a bundled data set by name (with or without ``.csv``), or None."""
    name = name[:-4] if name.endswith(".csv") else name
    if name not in measured_names():
        return None
    return Path(str(_measured_folder().joinpath(f"{name}.csv")))
