"""``ssstack report``: the modes table, Bode plots and an HTML summary (and a diagnosis of
measured data, when given)."""

from __future__ import annotations

from ..common import add_command

# with no stack: this example, diagnosed against its bundled measurements
DEFAULT_STACK, DEFAULT_DATA = "40m-cubes", "40m-cubes-air"


def add_parser(sub) -> None:
    """Add ``report`` and its arguments to the subcommands ``sub``."""
    r = add_command(sub, "report", run, help="modes table, Bode plots and an HTML summary")
    r.add_argument("stack", nargs="?", default=None,
                   help="stack file or bundled example (default: 40m-cubes with its bundled air data)")
    r.add_argument("--data", metavar="FILE", help="measured TFs to diagnose (CSV, UFF 58 or a bundled data set)")
    r.add_argument("--out", default="ssstack-report", metavar="DIR")


def run(args) -> int:
    """Write the report of ``args.stack`` (default: 40m-cubes and its air data) to ``--out``; return 0."""
    from ...io.examples import load
    from ...io.measured import read_measured
    from ..report import write_report

    name, data_arg = args.stack, args.data
    if name is None:
        name = DEFAULT_STACK
        if data_arg is None:
            data_arg = DEFAULT_DATA
    stack = load(name)
    data = read_measured(data_arg, stack) if data_arg else None
    rep = write_report(stack, args.out, data=data)
    print(f"wrote {rep.html} ({len(rep.figures)} figures" + (f"; diagnosis of {data.source}" if data else "") + ")")
    return 0
