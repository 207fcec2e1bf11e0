"""Errors raised for bad input.

Every error that reaches a user names what was wrong and what was expected:
the file, the key path, the body or the spring.
"""

from __future__ import annotations


class SsstackError(Exception):
    """Base class of every error ssstack raises on purpose."""


class StackError(SsstackError, ValueError):
    """A stack, body, spring, excitation or sensor is not valid."""


class StackFileError(StackError):
    """A stack file is not valid.

    Parameters
    ----------
    source : str
        The file (or ``"<dict>"`` for data given in Python).
    key : str
        The key path inside the file, e.g. ``spring[2] 'pad3'.between``.
    message : str
        What was wrong and what was expected.
    """

    def __init__(self, source: str, key: str, message: str):
        key, message = _one_line(key), _one_line(message)
        self.source = source
        self.key = key
        self.message = message
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {message}")


def _one_line(text: str) -> str:
    """Escape line breaks that user values may carry, so an error is one line."""
    return str(text).replace("\r", "\\r").replace("\n", "\\n")


class UnrestrainedError(StackError):
    """The stack has a rigid-body motion that no spring resists."""


class UnstableError(StackError):
    """The stack has a negative stiffness or a negative damping: no steady response exists."""


class NonFiniteError(StackError):
    """A mass, stiffness or computed response is not finite (an overflow or a NaN)."""
