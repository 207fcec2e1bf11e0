"""``ssstack frf``: frequency responses by the direct solve, as CSV."""

from __future__ import annotations

import sys

from ..common import add_command, frequencies, frequency_options


def add_parser(sub) -> None:
    """Add ``frf`` and its arguments to the subcommands ``sub``."""
    f = add_command(sub, "frf", run, help="frequency responses by the direct solve, as CSV")
    f.add_argument("stack")
    frequency_options(f, 0.1, 1000.0, 500, helps=True)
    f.add_argument("--tf", nargs="+", metavar="NAME", help="TFs (declared names or sensor/excitation)")
    f.add_argument("--out", metavar="FILE.csv", help="write CSV here (default: standard output)")


def run(args) -> int:
    """Write the TFs of ``--tf`` (default: all) as CSV to ``--out`` or standard output; return 0."""
    from ...frequency.solve import frequency_response
    from ...io.examples import load

    stack = load(args.stack)
    frf = frequency_response(stack, frequencies(args))
    names = tuple(args.tf) if args.tf else frf.names
    for n in names:
        stack.resolve_tf(n)
    if args.out:
        frf.to_csv(args.out, names)
        print(f"wrote {len(names)} TFs x {len(frf.freq_hz)} frequencies to {args.out}", file=sys.stderr)
    else:
        frf.write_csv(sys.stdout, names)
    return 0
