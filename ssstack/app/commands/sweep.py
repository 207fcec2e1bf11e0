"""``ssstack sweep`` (a parameter sweep or Monte Carlo tolerance study) and ``ssstack optimize``
(parameters within bounds that minimise a metric): the two commands of a study spec."""

from __future__ import annotations

import sys

from ...model.errors import SsstackError
from ..common import add_command, emit_json, json_option


def add_parser(sub) -> None:
    """Add ``sweep`` and ``optimize`` and their arguments to the subcommands ``sub``."""
    sw = add_command(sub, "sweep", run, help="parameter sweep or Monte Carlo tolerance study")
    sw.add_argument("stack")
    sw.add_argument("--spec", required=True, help="spec file, or a bundled spec (pad-tolerance, pad-layout)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://127.0.0.1:8786")
    sw.add_argument("--workers", type=int, default=0, help="local process pool size (default: in process)")
    sw.add_argument("--samples", type=int, help="override the spec's Monte Carlo samples")
    sw.add_argument("--threads", type=int, default=1,
                    help="kernel threads over a batch's variants in each process that evaluates chunks (default 1)")
    sw.add_argument("--out", metavar="FILE", help="table as CSV, or Parquet for .parquet (default: standard output)")
    sw.add_argument("--progress", action="store_true", help="show a progress bar")
    op = add_command(sub, "optimize", run_optimize, help="choose parameters within bounds to minimise a metric")
    op.add_argument("stack")
    op.add_argument("--spec", required=True, help="spec file, or a bundled spec (pad-layout)")
    json_option(op, "the optimum")


def run(args) -> int:
    """Sweep: write the table of variants as CSV (or Parquet) to ``--out`` or standard output; return 0."""
    import dataclasses

    from ...studies.sweep import read_spec, sweep, write_table

    spec = read_spec(args.spec)
    if args.samples is not None:
        if args.samples < 1:
            raise SsstackError("--samples must be >= 1")
        spec = dataclasses.replace(spec, samples=args.samples)
    if args.workers < 0:
        raise SsstackError("--workers must be >= 0")
    if args.threads < 1:
        raise SsstackError("--threads must be >= 1")
    import warnings

    from ...studies.sweep import SweepFallback

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SweepFallback)
        table = sweep(args.stack, spec, workers=args.workers, scheduler=args.scheduler, progress=args.progress,
                      threads=args.threads)
    for w in caught:
        if issubclass(w.category, SweepFallback):
            print(f"ssstack sweep: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if table.attrs.get("path") != "rebuilt":
        print(f"ssstack sweep: {table.attrs['path']} from the assembled matrices; first variant of each chunk "
              f"checked against its rebuild: largest relative difference {table.attrs['compiled_check']:.1e}",
              file=sys.stderr)
    if args.out:
        write_table(table, args.out)
        print(f"wrote {len(table)} variants x {table.shape[1]} columns to {args.out}", file=sys.stderr)
    else:
        table.to_csv(sys.stdout, index=False)
    return 0


def run_optimize(args) -> int:
    """Optimize: print or emit the objective before and after, the parameters and the other metrics; return 0."""
    from ...studies.sweep import optimize, read_spec

    spec = read_spec(args.spec)
    res = optimize(args.stack, spec)
    if args.json:
        emit_json(args, res.to_json())
    if args.json != "-":
        print(f"{args.stack}: {res.objective} {res.before[res.objective]:.4g} -> {res.after[res.objective]:.4g} "
              f"({res.evaluations} evaluations)")
        for k, v in res.parameters.items():
            print(f"  {k} = {v:.6g}")
        for k in res.after:
            if k != res.objective:
                print(f"  {k}: {res.before[k]:.6g} -> {res.after[k]:.6g}")
    return 0
