"""``ssstack sigma``: the SVD worst and best case over frequency of a block of TFs, as CSV."""

from __future__ import annotations

from ...model.errors import SsstackError
from ..common import add_command, frequencies, frequency_options, write_csv
from .reduce import checked_realization


def add_parser(sub) -> None:
    """Add ``sigma`` and its arguments to the subcommands ``sub``."""
    sg = add_command(sub, "sigma", run, help="SVD worst and best case over frequency of a block of TFs")
    sg.add_argument("stack")
    sg.add_argument("--inputs", nargs="+", required=True)
    sg.add_argument("--outputs", nargs="+", required=True)
    frequency_options(sg, 0.1, 1000.0, 500)
    sg.add_argument("--out", metavar="FILE.csv")


def run(args) -> int:
    """Write the largest and smallest singular values of the block ``--outputs`` x ``--inputs``
    as CSV to ``--out`` or standard output; return 0."""
    from reduction.norms import sigma

    from ...io.examples import load

    stack = load(args.stack)
    f = frequencies(args)
    sys_ = checked_realization(stack, f)
    for name in args.inputs:
        if name not in sys_.inputs:
            raise SsstackError(f"no excitation '{name}' (excitations: {', '.join(sys_.inputs)})")
    for name in args.outputs:
        if name not in sys_.outputs:
            raise SsstackError(f"no sensor '{name}' (sensors: {', '.join(sys_.outputs)})")
    smax, smin = sigma(sys_, f, args.inputs, args.outputs)
    write_csv(args.out, ["freq_hz", "sigma_max", "sigma_min"], zip(f, smax, smin))
    return 0
