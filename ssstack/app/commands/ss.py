"""``ssstack ss``: the descriptor state-space realization, its check against the direct solve,
and the passive fits it used."""

from __future__ import annotations

from ..common import add_command, emit_json, json_option


def add_parser(sub) -> None:
    """Add ``ss`` and its arguments to the subcommands ``sub``."""
    ss = add_command(sub, "ss", run, help="descriptor state-space realization E x' = A x + B u, y = C x + D u")
    ss.add_argument("stack")
    ss.add_argument("--out", metavar="FILE.npz", help="write E, A, B, C, D, states, inputs, outputs")
    json_option(ss, "order, internal and algebraic states, stability")
    ss.add_argument("--fit-order", type=int, help="order of the passive rational fits of table/loss-factor springs")
    ss.add_argument("--fit-tol", type=float, help="max relative error of those fits (default 0.05, best passive fit)")
    ss.add_argument("--fit-method", choices=("vf", "maxwell"), default="vf",
                    help="vector fitting (complex poles) or generalized Maxwell (real springs and dashpots)")
    ss.add_argument("--band", nargs=2, type=float, metavar=("FMIN", "FMAX"),
                    help="fit and check band, Hz (default: a decade below the lowest mode to a decade above the highest)")
    ss.add_argument("--strict", action="store_true", help="refuse a realization that differs from the direct solve "
                    "by more than the check tolerance")
    ss.add_argument("--check-tol", type=float, help="tolerance of that check, of each TF's peak (default: 1e-6 for an "
                    "exact realization, the fits' level otherwise)")


def run(args) -> int:
    """Realize ``args.stack`` (writing it to ``--out``); print or emit its summary; return 0."""
    from ...io.examples import load
    from ...statespace.realization import realize_with_fits

    stack = load(args.stack)
    band = tuple(args.band) if args.band else None
    sys_, fits = realize_with_fits(stack, fit_order=args.fit_order, fit_tol=args.fit_tol,
                                   fit_method=args.fit_method, band=band, strict=args.strict,
                                   tolerance=args.check_tol)
    if args.out:
        from ...io.atomic import save_npz
        save_npz(sys_, args.out)
    info = summary(stack.name, sys_, fits)
    if args.json:
        emit_json(args, info)
    if args.json != "-":
        print_summary(info, sys_, fits, args.out)
    return 0


def summary(name: str, sys_, fits) -> dict:
    """The JSON summary of the realization ``sys_`` of the stack ``name`` and its ``fits``."""
    from ...statespace.realization import internal_states

    ver = sys_.verification
    return {"stack": name, "order": sys_.order, "internal_states": len(internal_states(sys_)),
            "algebraic_states": len(sys_.algebraic_states), "stable": sys_.is_stable(),
            "inputs": list(sys_.inputs), "outputs": list(sys_.outputs),
            "max_error_vs_direct": ver.max_error, "max_error_at_hz": ver.at_hz, "max_error_tf": ver.at,
            "check_band_hz": [ver.fmin_hz, ver.fmax_hz], "check_points": ver.n_points,
            "check_tolerance": ver.tolerance, "check_ok": ver.ok,
            "fits": [ft.to_json() for ft in fits]}


def print_summary(info: dict, sys_, fits, out: str | None) -> None:
    """The text summary: order and stability, the check, each fit and its notes."""
    print(f"{info['stack']}: order {info['order']} ({info['internal_states']} elastomer internal states, "
          f"{info['algebraic_states']} algebraic), {'stable' if info['stable'] else 'NOT stable'}; "
          f"{len(sys_.inputs)} inputs, {len(sys_.outputs)} outputs"
          + (f"; wrote {out}" if out else ""))
    print(f"  check: {sys_.verification}")
    for ft in fits:
        print(f"  fitted {ft.source} ({len(ft.used_by)} spring axes) over {ft.band[0]:.3g}-{ft.band[1]:.3g} Hz: "
              f"order {ft.result.order}, at the modal frequencies storage {ft.modal_storage_error:.2%} and "
              f"loss {ft.modal_loss_error:.2%} (target {ft.target:.0%}), DC {ft.dc_stiffness:.4g} "
              f"(storage {ft.dc_reference:.4g} at {ft.band[0]:.3g} Hz), passive {ft.result.passive}")
        for note in ft.notes:
            print(f"    note: {note}")
