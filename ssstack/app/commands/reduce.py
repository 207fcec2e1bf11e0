"""``ssstack reduce``: balanced truncation of the stack's realization. Its realization step,
:func:`checked_realization`, is also that of ``ssstack sigma``."""

from __future__ import annotations

import numpy as np

from ...model.errors import SsstackError
from ..common import add_command, emit_json, json_option


def add_parser(sub) -> None:
    """Add ``reduce`` and its arguments to the subcommands ``sub``."""
    rd = add_command(sub, "reduce", run, help="balanced truncation of the stack's realization")
    rd.add_argument("stack")
    g2 = rd.add_mutually_exclusive_group(required=True)
    g2.add_argument("--order", type=int)
    g2.add_argument("--tol", type=float, help="bound relative to the H-infinity norm")
    rd.add_argument("--band", nargs=2, type=float, metavar=("FMIN", "FMAX"))
    rd.add_argument("--method", choices=("truncate", "matchdc"), default="truncate")
    rd.add_argument("--out", metavar="FILE.npz")
    json_option(rd, "order, bound and achieved error")
    rd.add_argument("--strict", action="store_true", help="refuse when the full realization differs from the "
                    "direct solve by more than its check tolerance")


def checked_realization(stack, freq_hz: np.ndarray, strict: bool = False):
    """The realization of ``stack``, after the direct solve's checks at ``freq_hz`` (restraint,
    solvability); ``strict`` refuses one that differs from the direct solve."""
    from ...frequency.solve import check_solvable
    from ...statespace.realization import realize

    check_solvable(stack, None, freq_hz)
    return realize(stack, strict=strict)


def run(args) -> int:
    """Reduce the realization of ``args.stack`` (writing it to ``--out``); print or emit the
    order, bound and achieved error; return 0."""
    from reduction.balanced import balanced_truncation

    from ...io.examples import load

    stack = load(args.stack)
    sys_ = checked_realization(stack, np.zeros(0), strict=args.strict)
    if args.band and not 0 < args.band[0] < args.band[1]:
        raise SsstackError(f"--band needs 0 < FMIN < FMAX, got {args.band[0]:g} {args.band[1]:g}")
    if args.order is not None and args.order < 1:
        raise SsstackError("--order must be >= 1")
    try:
        res = balanced_truncation(sys_, order=args.order, tol=args.tol, method=args.method,
                                  band=tuple(args.band) if args.band else None)
    except ValueError as exc:
        raise SsstackError(str(exc)) from None
    if args.out:
        from ...io.atomic import save_npz
        save_npz(res.reduced, args.out)
    if args.json:
        emit_json(args, res.to_json(), indent=None)
    if args.json != "-":
        print(describe(stack.name, res, args.out))
    return 0


def describe(name: str, res, out: str | None) -> str:
    """One line on the reduction ``res`` of the stack ``name`` (written to ``out``, if given)."""
    wrote = f"; wrote {out}" if out else ""
    if res.band:
        return (f"{name}: order {res.order} of {res.full_order} ({res.method}, frequency-limited to "
                f"{res.band[0]:g}-{res.band[1]:g} Hz); 2 x discarded band HSVs {res.bound:.4g} (not a "
                f"guaranteed bound); error {res.band_error:.4g} in the band, {res.achieved_error:.4g} "
                f"over all frequencies{wrote}")
    return (f"{name}: order {res.order} of {res.full_order} ({res.method}); bound {res.bound:.4g}, "
            f"achieved H-infinity error {res.achieved_error:.4g}{wrote}"
            + ("" if res.bound_guaranteed else f"; bound not guaranteed: {res.reason}"))
