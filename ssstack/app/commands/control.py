"""``ssstack control``: design a fixed-structure active-isolation controller (CasADi/IPOPT)."""

from __future__ import annotations

from ..common import add_command, emit_json, json_option


def add_parser(sub) -> None:
    """Add ``control`` and its arguments to the subcommands ``sub``."""
    ct = add_command(sub, "control", run,
                     help="design a fixed-structure active-isolation controller (CasADi/IPOPT)")
    ct.add_argument("stack", help="stack file with [[actuator]] and [[control_sensor]], or a bundled example")
    ct.add_argument("--spec", help="design spec TOML, or a bundled spec name (default: the bundled spec of "
                                   "the same name as the stack)")
    ct.add_argument("--out", metavar="DIR", help="write controller.npz, closed_loop.npz and design.json")
    json_option(ct, "the design's metrics")
    ct.add_argument("--order", type=int, help="reduced order to design on (0: the full model)")
    ct.add_argument("--verbose", action="store_true")


def run(args) -> int:
    """Design the controller (writing it to ``--out``); print or emit its metrics; return 0."""
    from ...control.design import design
    from ...control.result import write_design
    from ...control.spec import bundled_spec, read_spec
    from ...io.examples import load

    stack = load(args.stack)
    if args.spec is None or not args.spec.endswith(".toml"):
        spec = bundled_spec(args.spec or stack.name)
    else:
        spec = read_spec(args.spec)
    if args.out:
        from ...io.atomic import check_directory
        check_directory(args.out)
    res = design(stack, spec, order=args.order, verbose=args.verbose)
    if args.out:
        write_design(res, args.out)
    if args.json:
        emit_json(args, res.to_json())
    if args.json != "-":
        d = res.to_json()
        print(f"{stack.name}: gamma {d['gamma']:.4g}, peak reduction {d['peak_reduction_db']:.1f} dB, "
              f"worst amplification {d['worst_amplification_db']:.2f} dB at {d['worst_amplification_hz']:.3g} Hz, "
              f"modulus margin {d['modulus_margin']:.3f}, controller order {d['controller_order']}, "
              f"stable on the full model: {d['stable_on_full_model']}; design {d['design_time_s']:.1f} s "
              f"on order {d['reduced_order']} of {d['plant_order']}")
    return 0
