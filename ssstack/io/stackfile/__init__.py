"""Stack files: TOML a person writes by hand, with units on any quantity.

See ``docs/stack-files.md`` for the format. :func:`read_stack` and
:func:`write_stack` round-trip exactly (the writer emits SI numbers with full
precision). Every error names the file, the key path and what was expected.
No eval, no pickle: TOML is parsed by :mod:`tomllib` and quantities by pint's
unit parser.

One module per job: :mod:`.reader` (the immutable reader context: the file, key paths,
allowed keys, quantities), :mod:`.bodies` (bodies, shapes, nodes), :mod:`.springs`
(springs, axes, stiffness models, pads), :mod:`.signals` (excitations, sensors, TFs,
actuators, control sensors, UFF keys), :mod:`.extensions` (``[[measurement]]`` and
``[[extension]]`` effects), :mod:`.read` (the whole file) and :mod:`.writer`.

Stiffness models are parsed by the one model parser, :func:`elastomers.serialize.parse_model`
(the reader converts the file's quantities to SI and names the file and key in errors) and
written by :func:`elastomers.serialize.model_to_dict`.

A spring given by a pad's geometry (``[spring.pad]``) costs a finite-element solve when the
file is read (:func:`.springs.pad_models` calls :func:`elastomers.pad_fe.pad_stiffness`): the
stack holds stiffness models, not geometry, so the file's pads become numbers here, once. The
solve takes a fraction of a second on the default axisymmetric mesh (cylinders, cones) and
several seconds on the 3D one (blocks, pyramids); results are cached by geometry, Poisson
ratio and mesh (an ``lru_cache`` in :mod:`elastomers.pad_fe`), so reading the same file
again, or many springs with the same pad, solves once. A file without ``pad`` tables never
solves; to skip the solve, give the spring's ``k`` (e.g. from ``ssstack pad --json``).
"""

from __future__ import annotations

from ...model.errors import StackFileError
from .read import read_stack, stack_from_dict
from .writer import dumps, stack_to_dict, write_stack

__all__ = ["StackFileError", "dumps", "read_stack", "stack_from_dict", "stack_to_dict", "write_stack"]
