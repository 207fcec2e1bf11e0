"""What the commands of the ``ssstack`` command line share: the parser class, argument types, the
``--json [FILE]`` option and the one place that emits JSON, the frequency grid, CSV output, and the
error printing and exit codes of :func:`exit_status`."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterable, Sequence
from contextlib import contextmanager

import numpy as np

from ..model.errors import SsstackError, StackError


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line ``ssstack: error: ...`` and exit 2."""

    def error(self, message):  # one line, non-zero exit, no traceback
        self.exit(2, f"ssstack: error: {message}\n")


Command = Callable[[argparse.Namespace], int]


def add_command(sub, name: str, run: Command, **kwargs) -> argparse.ArgumentParser:
    """Add the subcommand ``name`` to ``sub``, run by ``run``.

    Parameters
    ----------
    sub : argparse subparsers action
        The ``add_subparsers`` result of the ``ssstack`` parser.
    name : str
        The command, as typed.
    run : callable
        ``run(args) -> int``, the exit status; called by :func:`dispatch`.
    **kwargs
        ``add_parser`` arguments (``help``, ...).

    Returns
    -------
    argparse.ArgumentParser
        The command's parser, for its arguments.
    """
    parser = sub.add_parser(name, **kwargs)
    parser.set_defaults(run=run)
    return parser


def dispatch(args: argparse.Namespace) -> int:
    """Run the command that parsed ``args`` (set by :func:`add_command`); return its exit status."""
    return args.run(args)


def positive(text: str) -> float:
    """An argparse type: a positive finite number."""
    try:
        x = float(text)
    except ValueError:
        x = float("nan")
    if not (np.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return x


def json_option(parser, what: str) -> None:
    """``--json [FILE]``: no value or ``-`` prints to standard output, FILE is written whole."""
    parser.add_argument("--json", nargs="?", const="-", metavar="FILE",
                        help=f"{what} as JSON: to standard output (no value or '-') or to FILE")


# the arguments that name a command's input files: --json never writes onto one
INPUTS = ("stack", "data", "table", "spec", "ground")


def emit_json(args, obj, indent=1) -> None:
    """The one place that emits a command's JSON: to standard output when ``--json`` has no value
    or ``-``, else written whole to the file (never onto one of the command's input files)."""
    text = json.dumps(obj, indent=indent)
    if args.json == "-":
        print(text)
        return
    import os

    for name in INPUTS:
        src = getattr(args, name, None)
        if isinstance(src, str) and os.path.isfile(src) and os.path.exists(args.json) \
                and os.path.samefile(src, args.json):
            raise SsstackError(f"--json {args.json}: that is the {name} file read by this command; "
                               "give another file name (or '-' for standard output)")
    from ..io.atomic import atomic_write

    with atomic_write(args.json, encoding="utf-8") as fh:
        fh.write(text + "\n")
    print(f"wrote JSON to {args.json}", file=sys.stderr)


def frequency_options(parser, fmin: float, fmax: float, n: int, helps: bool = False) -> None:
    """``--fmin``, ``--fmax`` (Hz) and ``--n`` (log-spaced points), read by :func:`frequencies`."""
    parser.add_argument("--fmin", type=float, default=fmin, help=f"Hz (default {fmin:g})" if helps else None)
    parser.add_argument("--fmax", type=float, default=fmax, help=f"Hz (default {fmax:g})" if helps else None)
    parser.add_argument("--n", type=int, default=n, help=f"log-spaced frequencies (default {n})" if helps else None)


def frequencies(args) -> np.ndarray:
    """The log-spaced grid of ``--fmin``, ``--fmax``, ``--n``; refuses a bad one (``SsstackError``)."""
    if not (args.fmin > 0 and args.fmax > args.fmin and np.isfinite(args.fmax)):
        raise SsstackError(f"need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}")
    if not 1 <= args.n <= 10_000_000:
        raise SsstackError(f"--n must be between 1 and 1e7, got {args.n}")
    return np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.n)


def write_csv(out: str | None, header: Sequence[str], rows: Iterable[Iterable[float]]) -> None:
    """Numbers as CSV (each written exactly, by ``repr``) to the file ``out``, whole, or to
    standard output when ``out`` is None."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([repr(float(x)) for x in row])
    if out:
        from ..io.atomic import atomic_write

        with atomic_write(out) as fh:
            fh.write(buf.getvalue())
    else:
        sys.stdout.write(buf.getvalue())


@contextmanager
def naming_stack_file(stack_arg):
    """Model-level errors (an unrestrained DOF, a bad sensor, ...) raised while using a stack read
    from a file name that file, as errors in reading it do."""
    try:
        yield
    except StackError as exc:
        from pathlib import Path

        if stack_arg is None or not Path(stack_arg).is_file() or str(stack_arg) in str(exc):
            raise
        raise StackError(f"{stack_arg}: {exc}") from None


def exit_status(run: Callable[[Sequence[str] | None], int], argv=None) -> int:
    """``run(argv)``, its errors turned into exit statuses.

    Bad input (``SsstackError``, ``OSError``, ``ValueError``, too deep a nesting) is one line
    ``ssstack: error: ...`` and 2; a reader that left the pipe is 1; anything else is a bug: one
    line ``ssstack: internal error (...)`` and 3, or the traceback when ``SSSTACK_TRACEBACK`` is set.

    Parameters
    ----------
    run : callable
        ``run(argv) -> int``.
    argv : sequence of str, optional
        The command line (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    try:
        return run(argv)
    except SsstackError as exc:
        print(f"ssstack: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:             # e.g. `ssstack frf X | head`: the reader left
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (OSError, ValueError) as exc:
        print(f"ssstack: error: {exc}", file=sys.stderr)
        return 2
    except RecursionError:
        print("ssstack: error: the input is nested too deeply to process", file=sys.stderr)
        return 2
    except Exception as exc:            # a bug, not bad input: say so, in one line
        import os

        if os.environ.get("SSSTACK_TRACEBACK"):
            raise
        print(f"ssstack: internal error ({type(exc).__name__}: {_one_line(exc)}); please report it with the "
              "command and its input files (SSSTACK_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return 3


def _one_line(exc) -> str:
    return str(exc).replace("\n", " ")[:300]
