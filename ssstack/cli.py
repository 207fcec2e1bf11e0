"""The ``ssstack`` command line."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .errors import SsstackError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, non-zero exit, no traceback
        self.exit(2, f"ssstack: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ssstack", description="Seismic isolation stacks: modes, FRFs, reports.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("examples", help="list the bundled example stacks")
    m = sub.add_parser("modes", help="natural modes (DC spring properties)")
    m.add_argument("stack", help="stack file or bundled example name")
    m.add_argument("--json", action="store_true", help="print JSON")
    m.add_argument("--at", choices=("dc", "resonance"), default="dc",
                   help="spring stiffness at DC (default, as the seed) or at each mode's frequency")
    f = sub.add_parser("frf", help="frequency responses by the direct solve, as CSV")
    f.add_argument("stack")
    f.add_argument("--fmin", type=float, default=0.1, help="Hz (default 0.1)")
    f.add_argument("--fmax", type=float, default=1000.0, help="Hz (default 1000)")
    f.add_argument("--n", type=int, default=500, help="log-spaced frequencies (default 500)")
    f.add_argument("--tf", nargs="+", metavar="NAME", help="TFs (declared names or sensor/excitation)")
    f.add_argument("--out", metavar="FILE.csv", help="write CSV here (default: standard output)")
    ss = sub.add_parser("ss", help="descriptor state-space realization E x' = A x + B u, y = C x + D u")
    ss.add_argument("stack")
    ss.add_argument("--out", metavar="FILE.npz", help="write E, A, B, C, D, states, inputs, outputs")
    ss.add_argument("--json", action="store_true", help="print order, internal and algebraic states, stability")
    r = sub.add_parser("report", help="modes table, Bode plots and an HTML summary")
    r.add_argument("stack", nargs="?", default="40m-cubes")
    r.add_argument("--out", default="ssstack-report", metavar="DIR")
    return p


def _frequencies(args) -> np.ndarray:
    if not (args.fmin > 0 and args.fmax > args.fmin and np.isfinite(args.fmax)):
        raise SsstackError(f"need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}")
    if not 1 <= args.n <= 10_000_000:
        raise SsstackError(f"--n must be between 1 and 1e7, got {args.n}")
    return np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.n)


def run(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .examples import example, example_names, load

    if args.command == "examples":
        for name in example_names():
            print(f"{name:22s} {example(name).description}")
        return 0
    stack = load(args.stack)
    if args.command == "modes":
        from .modes import modes

        m = modes(stack, stiffness_at=args.at)
        if args.json:
            print(json.dumps({"stack": stack.name, "modes": m.table()}, indent=1))
        else:
            print(f"{stack.name}: {len(m)} modes (springs at {'DC' if args.at == 'dc' else 'each resonance'})")
            print(m)
        return 0
    if args.command == "frf":
        from .solve import frequency_response

        frf = frequency_response(stack, _frequencies(args))
        names = tuple(args.tf) if args.tf else frf.names
        for n in names:
            stack.resolve_tf(n)
        if args.out:
            frf.to_csv(args.out, names)
            print(f"wrote {len(names)} TFs x {len(frf.freq_hz)} frequencies to {args.out}", file=sys.stderr)
        else:
            frf.write_csv(sys.stdout, names)
        return 0
    if args.command == "ss":
        from .realization import internal_states, realize

        sys_ = realize(stack)
        if args.out:
            sys_.to_npz(args.out)
        info = {"stack": stack.name, "order": sys_.order, "internal_states": len(internal_states(sys_)),
                "algebraic_states": len(sys_.algebraic_states), "stable": sys_.is_stable(),
                "inputs": list(sys_.inputs), "outputs": list(sys_.outputs)}
        if args.json:
            print(json.dumps(info, indent=1))
        else:
            print(f"{stack.name}: order {info['order']} ({info['internal_states']} elastomer internal states, "
                  f"{info['algebraic_states']} algebraic), {'stable' if info['stable'] else 'NOT stable'}; "
                  f"{len(sys_.inputs)} inputs, {len(sys_.outputs)} outputs"
                  + (f"; wrote {args.out}" if args.out else ""))
        return 0
    if args.command == "report":
        from .report import write_report

        rep = write_report(stack, args.out)
        print(f"wrote {rep.html} ({len(rep.figures)} Bode plots)")
        return 0
    return 2


def main(argv=None) -> int:
    try:
        return run(argv)
    except SsstackError as exc:
        print(f"ssstack: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"ssstack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
