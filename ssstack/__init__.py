"""ssstack: seismic isolation stacks — rigid bodies on elastomer pads.

Describe a stack (bodies, springs, excitations, sensors), predict its
transfer functions by the direct frequency solve and its modes, and read
and write it as a TOML stack file.
"""

from .frequency.assembly import Assembly, assemble
from .model.errors import SsstackError, StackError, StackFileError, UnrestrainedError
from .io.examples import example, example_names, load
from .frequency.frf import FRF
from .model.stack import (Axis, Body, GroundMotion, Node, PointLoad, Sensor, Spring, Stack,
                    TransferFunction)
from .statespace.realization import NotRealizableError, realize, state_space_frf
from .frequency.modes import Modes, modes
from .frequency.solve import frequency_response
from .io.stackfile import read_stack, stack_from_dict, stack_to_dict, write_stack

__version__ = "0.1.0"

__all__ = [
    "Assembly", "assemble", "SsstackError", "StackError", "StackFileError", "UnrestrainedError",
    "example", "example_names", "load", "FRF", "Axis", "Body", "GroundMotion", "Node", "PointLoad",
    "NotRealizableError", "realize", "state_space_frf",
    "Sensor", "Spring", "Stack", "TransferFunction", "Modes", "modes", "frequency_response",
    "read_stack", "stack_from_dict", "stack_to_dict", "write_stack",
]
