"""``ssstack noise``: the ground-noise budget (ASD) of every sensor, as CSV."""

from __future__ import annotations

from ..common import add_command, frequencies, frequency_options, positive, write_csv


def add_parser(sub) -> None:
    """Add ``noise`` and its arguments to the subcommands ``sub``."""
    nz = add_command(sub, "noise", run, help="ground-noise budget of every sensor (ASD)")
    nz.add_argument("stack")
    nz.add_argument("--ground", default="nlnm", help="nlnm, nhnm, ligo-ham4 or a CSV freq_hz,asd (m/sqrt(Hz))")
    frequency_options(nz, 0.1, 10.0, 300)
    nz.add_argument("--pendulum", metavar="SENSOR", help="add a test mass hung from this sensor's point")
    nz.add_argument("--pendulum-length", type=positive, default=1.0, help="m (default 1)")
    nz.add_argument("--out", metavar="FILE.csv")


def run(args) -> int:
    """Write the budget as CSV to ``--out`` (then print each sensor's rms) or to standard output;
    return 0."""
    from ...frequency.noise import noise_budget
    from ...io.examples import load

    stack = load(args.stack)
    nb = noise_budget(stack, frequencies(args), args.ground, pendulum_on=args.pendulum,
                      pendulum_length=args.pendulum_length)
    rows = ((nb.freq_hz[k], nb.ground[k], *nb.asd[k], nb.worst_case[k]) for k in range(len(nb.freq_hz)))
    write_csv(args.out, ["freq_hz", "ground_asd", *nb.sensors, "isotropic_worst_case"], rows)
    if args.out:
        for name in nb.sensors:
            print(f"{name}: rms {nb.rms(name):.3g} over {args.fmin:g}-{args.fmax:g} Hz")
    return 0
