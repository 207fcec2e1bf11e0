"""``ssstack diagnose``: what the model gets wrong about measured data, and why."""

from __future__ import annotations

import sys

from ...model.errors import SsstackError
from ..common import add_command, emit_json, json_option


def add_parser(sub) -> None:
    """Add ``diagnose`` and its arguments to the subcommands ``sub``."""
    dg = add_command(sub, "diagnose", run, help="what the model gets wrong about measured data, and why")
    dg.add_argument("stack")
    dg.add_argument("data", help="measured TFs: CSV tf,freq_hz,re,im[,coherence][,unit], UFF 58, or a bundled data set")
    json_option(dg, "the diagnosis")
    dg.add_argument("--out", metavar="DIR", default="ssstack-diagnosis",
                    help="directory for the extended stack file and the comparison plots (default ssstack-diagnosis)")
    dg.add_argument("--max-findings", type=int, default=6)
    dg.add_argument("--flexible", action="store_true",
                    help="refit the flexible model (E, modal damping) of each internal resonance's body instead "
                         "of the resonance and report the held-out gain (docs/flexible-bodies.md)")


def run(args) -> int:
    """Diagnose ``args.data`` against ``args.stack``, writing the extended stack and plots to
    ``--out``; print the findings (on standard error when the JSON goes to standard output); return 0."""
    from ..diagnosis_output import write_diagnosis
    from ...io.examples import load
    from ...io.measured import read_measured

    stack = load(args.stack)
    data = read_measured(args.data, stack)
    if not 0 <= args.max_findings <= 20:
        raise SsstackError(f"--max-findings must be between 0 and 20, got {args.max_findings}")
    res, info = write_diagnosis(stack, data, args.out, max_findings=args.max_findings,
                                flexible=args.flexible)
    if args.json:
        emit_json(args, info)
    text = sys.stderr if args.json == "-" else sys.stdout
    print(f"{stack.name} against {data.source}: held-out error {res.error_before_db:.3f} dB -> "
          f"{res.error_after_db:.3f} dB; {len(res.findings)} finding(s)", file=text)
    for f in res.findings:
        par = ", ".join(f"{k}={_fmt(v)}" for k, v in f.parameters.items() if k != "tfs")
        print(f"  {f.cause}: {par}; gain {f.gain_db:.3f} dB on {', '.join(f.tfs[:4])}", file=text)
    print(f"  extended stack: {info['extended_stack']}", file=text)
    for r in info.get("flexible_refits", ()):
        line = f"  flexible {r['body']} for finding {r['finding'] + 1} ({_fmt(r['finding_hz'])} Hz): {r['note']}"
        if r.get("extended_stack"):
            line += f"; E = {_fmt(r['E_pa'])} Pa (x{r['E_scale']:.4g}), {r['extended_stack']}"
        print(line, file=text)
    return 0


def _fmt(v):
    from ...model.units import format_value
    return format_value(v, 5)
