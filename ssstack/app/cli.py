"""The ``ssstack`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import contextmanager

import numpy as np

from ..model.errors import SsstackError, StackError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, non-zero exit, no traceback
        self.exit(2, f"ssstack: error: {message}\n")


def _positive(text: str) -> float:
    """An argparse type: a positive finite number."""
    try:
        x = float(text)
    except ValueError:
        x = float("nan")
    if not (np.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return x


def _json_option(parser, what: str) -> None:
    """``--json [FILE]``: no value or ``-`` prints to standard output, FILE is written whole."""
    parser.add_argument("--json", nargs="?", const="-", metavar="FILE",
                        help=f"{what} as JSON: to standard output (no value or '-') or to FILE")


_INPUTS = ("stack", "data", "table", "spec", "ground")


def _emit_json(args, obj, indent=1) -> None:
    """The one place that emits a command's JSON: to standard output when ``--json`` has no value
    or ``-``, else written whole to the file (never onto one of the command's input files)."""
    text = json.dumps(obj, indent=indent)
    if args.json == "-":
        print(text)
        return
    import os

    for name in _INPUTS:
        src = getattr(args, name, None)
        if isinstance(src, str) and os.path.isfile(src) and os.path.exists(args.json) \
                and os.path.samefile(src, args.json):
            raise SsstackError(f"--json {args.json}: that is the {name} file read by this command; "
                               "give another file name (or '-' for standard output)")
    from ..io.atomic import atomic_write

    with atomic_write(args.json, encoding="utf-8") as fh:
        fh.write(text + "\n")
    print(f"wrote JSON to {args.json}", file=sys.stderr)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ssstack", description="Seismic isolation stacks: modes, FRFs, reports.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("examples", help="list the bundled example stacks")
    m = sub.add_parser("modes", help="natural modes (DC spring properties)")
    m.add_argument("stack", help="stack file or bundled example name")
    _json_option(m, "the modes table")
    m.add_argument("--at", choices=("dc", "resonance"), default="dc",
                   help="spring stiffness at DC (default, as the seed) or at each mode's frequency")
    m.add_argument("--animate", nargs="+", metavar="N",
                   help="write an animated GIF (and a PNG) of mode N (numbers as in the table, or 'all')")
    m.add_argument("--out", metavar="DIR", default="ssstack-modes", help="directory for --animate (default ssstack-modes)")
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
    _json_option(ss, "order, internal and algebraic states, stability")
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
    fs = sub.add_parser("fit-stiffness", help="passive rational fit of a complex stiffness table")
    fs.add_argument("table", nargs="?", help="CSV with columns freq_hz,re,im or freq_hz,k1,k2")
    fs.add_argument("--viton", action="store_true", help="fit the bundled VITON Table 1 (K0 = 1)")
    fs.add_argument("--K0", default="1", help="scale of freq_hz,k1,k2 tables (a stiffness, e.g. '1709.1 lbf/in')")
    g = fs.add_mutually_exclusive_group()
    g.add_argument("--order", type=int, help="number of poles")
    g.add_argument("--tol", type=float, help="lowest order reaching this max relative error")
    fs.add_argument("--fmin", type=float, help="Hz")
    fs.add_argument("--fmax", type=float, help="Hz")
    fs.add_argument("--trust", choices=("k1", "k2", "both"), default="both")
    fs.add_argument("--method", choices=("vf", "maxwell"), default="vf")
    _json_option(fs, "the fit")
    rd = sub.add_parser("reduce", help="balanced truncation of the stack's realization")
    rd.add_argument("stack")
    g2 = rd.add_mutually_exclusive_group(required=True)
    g2.add_argument("--order", type=int)
    g2.add_argument("--tol", type=float, help="bound relative to the H-infinity norm")
    rd.add_argument("--band", nargs=2, type=float, metavar=("FMIN", "FMAX"))
    rd.add_argument("--method", choices=("truncate", "matchdc"), default="truncate")
    rd.add_argument("--out", metavar="FILE.npz")
    _json_option(rd, "order, bound and achieved error")
    rd.add_argument("--strict", action="store_true", help="refuse when the full realization differs from the "
                    "direct solve by more than its check tolerance")
    sg = sub.add_parser("sigma", help="SVD worst and best case over frequency of a block of TFs")
    sg.add_argument("stack")
    sg.add_argument("--inputs", nargs="+", required=True)
    sg.add_argument("--outputs", nargs="+", required=True)
    sg.add_argument("--fmin", type=float, default=0.1)
    sg.add_argument("--fmax", type=float, default=1000.0)
    sg.add_argument("--n", type=int, default=500)
    sg.add_argument("--out", metavar="FILE.csv")
    nz = sub.add_parser("noise", help="ground-noise budget of every sensor (ASD)")
    nz.add_argument("stack")
    nz.add_argument("--ground", default="nlnm", help="nlnm, nhnm, ligo-ham4 or a CSV freq_hz,asd (m/sqrt(Hz))")
    nz.add_argument("--fmin", type=float, default=0.1)
    nz.add_argument("--fmax", type=float, default=10.0)
    nz.add_argument("--n", type=int, default=300)
    nz.add_argument("--pendulum", metavar="SENSOR", help="add a test mass hung from this sensor's point")
    nz.add_argument("--pendulum-length", type=_positive, default=1.0, help="m (default 1)")
    nz.add_argument("--out", metavar="FILE.csv")
    pd = sub.add_parser("pad", help="axial and shear stiffness of a bonded pad by finite elements")
    pd.add_argument("--shape", required=True, choices=("cylinder", "cone", "block", "pyramid"))
    for flag, what in (("--diameter", "cylinder diameter"), ("--d-bottom", "cone/pyramid size at the fixed base"),
                       ("--d-top", "cone/pyramid size at the moving plate"), ("--width", "block width"),
                       ("--depth", "block depth"), ("--height", "pad height"), ("--hole", "central hole diameter")):
        pd.add_argument(flag, metavar="LENGTH", help=f"{what} (m, or a unit string such as '2 in')")
    pd.add_argument("--E", required=True, metavar="MODULUS", help="Young's modulus (Pa, or e.g. '13.59 MPa')")
    pd.add_argument("--nu", required=True, type=float, help="Poisson ratio (up to 0.5)")
    pd.add_argument("--mesh", type=int, default=None, help="elements through the height (default 16; 4 for 3D shapes)")
    pd.add_argument("--k-axial", metavar="STIFFNESS",
                    help="calibrate: find E so that the axial stiffness is this (e.g. '1709.1 lbf/in')")
    _json_option(pd, "the stiffnesses")
    dg = sub.add_parser("diagnose", help="what the model gets wrong about measured data, and why")
    dg.add_argument("stack")
    dg.add_argument("data", help="measured TFs: CSV tf,freq_hz,re,im[,coherence][,unit], UFF 58, or a bundled data set")
    _json_option(dg, "the diagnosis")
    dg.add_argument("--out", metavar="DIR", default="ssstack-diagnosis",
                    help="directory for the extended stack file and the comparison plots (default ssstack-diagnosis)")
    dg.add_argument("--max-findings", type=int, default=6)
    sw = sub.add_parser("sweep", help="parameter sweep or Monte Carlo tolerance study")
    sw.add_argument("stack")
    sw.add_argument("--spec", required=True, help="spec file, or a bundled spec (pad-tolerance, pad-layout)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://127.0.0.1:8786")
    sw.add_argument("--workers", type=int, default=0, help="local process pool size (default: in process)")
    sw.add_argument("--samples", type=int, help="override the spec's Monte Carlo samples")
    sw.add_argument("--out", metavar="FILE", help="table as CSV, or Parquet for .parquet (default: standard output)")
    sw.add_argument("--progress", action="store_true", help="show a progress bar")
    op = sub.add_parser("optimize", help="choose parameters within bounds to minimise a metric")
    op.add_argument("stack")
    op.add_argument("--spec", required=True, help="spec file, or a bundled spec (pad-layout)")
    _json_option(op, "the optimum")
    ct = sub.add_parser("control", help="design a fixed-structure active-isolation controller (CasADi/IPOPT)")
    ct.add_argument("stack", help="stack file with [[actuator]] and [[control_sensor]], or a bundled example")
    ct.add_argument("--spec", help="design spec TOML, or a bundled spec name (default: the bundled spec of "
                                   "the same name as the stack)")
    ct.add_argument("--out", metavar="DIR", help="write controller.npz, closed_loop.npz and design.json")
    _json_option(ct, "the design's metrics")
    ct.add_argument("--order", type=int, help="reduced order to design on (0: the full model)")
    ct.add_argument("--verbose", action="store_true")
    r = sub.add_parser("report", help="modes table, Bode plots and an HTML summary")
    r.add_argument("stack", nargs="?", default=None,
                   help="stack file or bundled example (default: 40m-cubes with its bundled air data)")
    r.add_argument("--data", metavar="FILE", help="measured TFs to diagnose (CSV, UFF 58 or a bundled data set)")
    r.add_argument("--out", default="ssstack-report", metavar="DIR")
    return p


def _sweep(args) -> int:
    import dataclasses

    from ..studies.sweep import optimize, read_spec, sweep, write_table

    spec = read_spec(args.spec)
    if args.command == "optimize":
        res = optimize(args.stack, spec)
        if args.json:
            _emit_json(args, res.to_json())
        if args.json != "-":
            print(f"{args.stack}: {res.objective} {res.before[res.objective]:.4g} -> {res.after[res.objective]:.4g} "
                  f"({res.evaluations} evaluations)")
            for k, v in res.parameters.items():
                print(f"  {k} = {v:.6g}")
            for k in res.after:
                if k != res.objective:
                    print(f"  {k}: {res.before[k]:.6g} -> {res.after[k]:.6g}")
        return 0
    if args.samples is not None:
        if args.samples < 1:
            raise SsstackError("--samples must be >= 1")
        spec = dataclasses.replace(spec, samples=args.samples)
    if args.workers < 0:
        raise SsstackError("--workers must be >= 0")
    table = sweep(args.stack, spec, workers=args.workers, scheduler=args.scheduler, progress=args.progress)
    if args.out:
        write_table(table, args.out)
        print(f"wrote {len(table)} variants x {table.shape[1]} columns to {args.out}", file=sys.stderr)
    else:
        table.to_csv(sys.stdout, index=False)
    return 0


def _diagnose(args) -> int:
    from .diagnosis_output import write_diagnosis
    from ..io.examples import load
    from ..io.measured import read_measured

    stack = load(args.stack)
    data = read_measured(args.data, stack)
    if not 0 <= args.max_findings <= 20:
        raise SsstackError(f"--max-findings must be between 0 and 20, got {args.max_findings}")
    res, info = write_diagnosis(stack, data, args.out, max_findings=args.max_findings)
    if args.json:
        _emit_json(args, info)
    print(f"{stack.name} against {data.source}: held-out error {res.error_before_db:.3f} dB -> "
          f"{res.error_after_db:.3f} dB; {len(res.findings)} finding(s)",
          file=sys.stderr if args.json == "-" else sys.stdout)
    for f in res.findings:
        par = ", ".join(f"{k}={_fmt(v)}" for k, v in f.parameters.items() if k != "tfs")
        print(f"  {f.cause}: {par}; gain {f.gain_db:.3f} dB on {', '.join(f.tfs[:4])}",
              file=sys.stderr if args.json == "-" else sys.stdout)
    print(f"  extended stack: {info['extended_stack']}", file=sys.stderr if args.json == "-" else sys.stdout)
    return 0


def _fmt(v):
    from ..model.units import format_value
    return format_value(v, 5)


def _flag(name: str) -> str:
    """The command-line flag of a pad dimension: ``d_bottom`` -> ``--d-bottom``."""
    return "--" + name.replace("_", "-")


def _pad(args) -> int:
    from elastomers.pad_fe import (PadDimensionError, PadError, PadGeometry, calibrate_modulus, default_mesh,
                                   pad_stiffness)

    from ..model import units

    def q(flag, value, kind):
        return units.quantity(value, kind, f"--{flag}", lambda where, msg: SsstackError(f"{where}: {msg}"))

    L = {}
    for name in ("diameter", "d_bottom", "d_top", "width", "depth", "height", "hole"):
        v = getattr(args, name)
        if v is not None:
            L[name] = q(name.replace("_", "-"), v, "length")
    try:
        geom = PadGeometry.from_dimensions(args.shape, **L)
    except PadDimensionError as exc:
        raise SsstackError(exc.describe(_flag)) from None
    except PadError as exc:
        raise SsstackError(str(exc)) from None
    E = q("E", args.E, "pressure")
    try:
        mesh = args.mesh or default_mesh(geom)
        if not 2 <= mesh <= 200:
            raise SsstackError(f"--mesh must be between 2 and 200, got {mesh}")
        if args.k_axial is not None:
            res = calibrate_modulus(geom, q("k-axial", args.k_axial, "stiffness"), args.nu, mesh=mesh)
        else:
            res = pad_stiffness(geom, E, args.nu, mesh=mesh)
    except PadError as exc:
        raise SsstackError(str(exc)) from None
    if args.json:
        _emit_json(args, res.to_json(), indent=None)
    if args.json != "-":
        print(f"{args.shape} pad, shape factor {geom.shape_factor():.3g}: k_axial {res.k_axial:.6g} N/m, "
              f"k_shear {res.k_shear:.6g} N/m (ratio {res.k_shear / res.k_axial:.4f}) at E {res.E:.6g} Pa, "
              f"nu {res.nu:g}; {res.method}, {res.mesh} elements through the height")
    return 0


def _frequencies(args) -> np.ndarray:
    if not (args.fmin > 0 and args.fmax > args.fmin and np.isfinite(args.fmax)):
        raise SsstackError(f"need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}")
    if not 1 <= args.n <= 10_000_000:
        raise SsstackError(f"--n must be between 1 and 1e7, got {args.n}")
    return np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.n)


@contextmanager
def _naming_stack_file(stack_arg):
    """Model-level errors (an unrestrained DOF, a bad sensor, ...) raised while using a stack read
    from a file name that file, as errors in reading it do."""
    try:
        yield
    except StackError as exc:
        from pathlib import Path

        if stack_arg is None or not Path(stack_arg).is_file() or str(stack_arg) in str(exc):
            raise
        raise StackError(f"{stack_arg}: {exc}") from None


def run(argv=None) -> int:
    """Run the command line ``argv``; returns the exit status (errors raise ``SsstackError``)."""
    args = _parser().parse_args(argv)
    with _naming_stack_file(getattr(args, "stack", None)):
        return _run(args)


def _run(args) -> int:
    from ..io.examples import example, example_names, load

    if args.command == "examples":
        for name in example_names():
            print(f"{name:22s} {example(name).description}")
        return 0
    if args.command == "fit-stiffness":
        return _fit_stiffness(args)
    if args.command in ("sweep", "optimize"):
        return _sweep(args)
    if args.command == "pad":
        return _pad(args)
    if args.command == "diagnose":
        return _diagnose(args)
    if args.command == "control":
        return _control(args)
    if args.command == "report" and args.stack is None:
        args.stack = "40m-cubes"
        if args.data is None:
            args.data = "40m-cubes-air"
    stack = load(args.stack)
    if args.command == "modes":
        from ..frequency.modes import modes

        m = modes(stack, stiffness_at=args.at)
        if args.animate:
            from ..io.atomic import check_directory, ensure_directory, save_figure
            from .plots import mode_animation, mode_shape_plot
            if args.animate == ["all"]:
                which = list(range(1, len(m) + 1))
            else:
                try:
                    which = [int(x) for x in args.animate]
                except ValueError:
                    raise SsstackError(f"--animate takes mode numbers 1..{len(m)} or 'all'") from None
            for n in which:
                if not 1 <= n <= len(m):
                    raise SsstackError(f"--animate: no mode {n} (modes 1..{len(m)})")
            import matplotlib.pyplot as plt
            out = ensure_directory(check_directory(args.out))
            for n in which:
                mode_animation(stack, m, n - 1, out / f"mode-{n:02d}.gif")
                fig = mode_shape_plot(stack, m, n - 1)
                try:
                    save_figure(fig, out / f"mode-{n:02d}.png", dpi=100)
                finally:
                    plt.close(fig)
            print(f"wrote {len(which)} mode animation(s) to {args.out}", file=sys.stderr)
        if args.json:
            _emit_json(args, {"stack": stack.name, "modes": m.table()})
        if args.json != "-":
            print(f"{stack.name}: {len(m)} modes (springs at {'DC' if args.at == 'dc' else 'each resonance'})")
            print(m)
        return 0
    if args.command == "frf":
        from ..frequency.solve import frequency_response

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
        from ..statespace.realization import internal_states, realize_with_fits

        band = tuple(args.band) if args.band else None
        sys_, fits = realize_with_fits(stack, fit_order=args.fit_order, fit_tol=args.fit_tol,
                                       fit_method=args.fit_method, band=band, strict=args.strict,
                                       tolerance=args.check_tol)
        if args.out:
            from ..io.atomic import save_npz
            save_npz(sys_, args.out)
        ver = sys_.verification
        info = {"stack": stack.name, "order": sys_.order, "internal_states": len(internal_states(sys_)),
                "algebraic_states": len(sys_.algebraic_states), "stable": sys_.is_stable(),
                "inputs": list(sys_.inputs), "outputs": list(sys_.outputs),
                "max_error_vs_direct": ver.max_error, "max_error_at_hz": ver.at_hz, "max_error_tf": ver.at,
                "check_band_hz": [ver.fmin_hz, ver.fmax_hz], "check_points": ver.n_points,
                "check_tolerance": ver.tolerance, "check_ok": ver.ok,
                "fits": [ft.to_json() for ft in fits]}
        if args.json:
            _emit_json(args, info)
        if args.json != "-":
            print(f"{stack.name}: order {info['order']} ({info['internal_states']} elastomer internal states, "
                  f"{info['algebraic_states']} algebraic), {'stable' if info['stable'] else 'NOT stable'}; "
                  f"{len(sys_.inputs)} inputs, {len(sys_.outputs)} outputs"
                  + (f"; wrote {args.out}" if args.out else ""))
            print(f"  check: {ver}")
            for ft in fits:
                print(f"  fitted {ft.source} ({len(ft.used_by)} spring axes) over {ft.band[0]:.3g}-{ft.band[1]:.3g} Hz: "
                      f"order {ft.result.order}, at the modal frequencies storage {ft.modal_storage_error:.2%} and "
                      f"loss {ft.modal_loss_error:.2%} (target {ft.target:.0%}), DC {ft.dc_stiffness:.4g} "
                      f"(storage {ft.dc_reference:.4g} at {ft.band[0]:.3g} Hz), passive {ft.result.passive}")
                for note in ft.notes:
                    print(f"    note: {note}")
        return 0
    if args.command in ("reduce", "sigma"):
        from ..statespace.realization import realize
        from ..frequency.solve import check_solvable

        check_solvable(stack, None, _frequencies(args) if args.command == "sigma" else np.zeros(0))
        sys_ = realize(stack, strict=getattr(args, "strict", False))
        if args.command == "reduce":
            from reduction.balanced import balanced_truncation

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
                from ..io.atomic import save_npz
                save_npz(res.reduced, args.out)
            if args.json:
                _emit_json(args, res.to_json(), indent=None)
            if args.json != "-":
                wrote = f"; wrote {args.out}" if args.out else ""
                if res.band:
                    print(f"{stack.name}: order {res.order} of {res.full_order} ({res.method}, frequency-limited to "
                          f"{res.band[0]:g}-{res.band[1]:g} Hz); 2 x discarded band HSVs {res.bound:.4g} (not a "
                          f"guaranteed bound); error {res.band_error:.4g} in the band, {res.achieved_error:.4g} "
                          f"over all frequencies{wrote}")
                else:
                    print(f"{stack.name}: order {res.order} of {res.full_order} ({res.method}); bound {res.bound:.4g}, "
                          f"achieved H-infinity error {res.achieved_error:.4g}{wrote}"
                          + ("" if res.bound_guaranteed else f"; bound not guaranteed: {res.reason}"))
            return 0
        from reduction.norms import sigma

        for name in args.inputs:
            if name not in sys_.inputs:
                raise SsstackError(f"no excitation '{name}' (excitations: {', '.join(sys_.inputs)})")
        for name in args.outputs:
            if name not in sys_.outputs:
                raise SsstackError(f"no sensor '{name}' (sensors: {', '.join(sys_.outputs)})")
        f = _frequencies(args)
        smax, smin = sigma(sys_, f, args.inputs, args.outputs)
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["freq_hz", "sigma_max", "sigma_min"])
        for row in zip(f, smax, smin):
            w.writerow([repr(float(x)) for x in row])
        if args.out:
            from ..io.atomic import atomic_write

            with atomic_write(args.out) as fh:
                fh.write(buf.getvalue())
        else:
            sys.stdout.write(buf.getvalue())
        return 0
    if args.command == "noise":
        import csv
        import io

        from ..frequency.noise import noise_budget

        nb = noise_budget(stack, _frequencies(args), args.ground, pendulum_on=args.pendulum,
                          pendulum_length=args.pendulum_length)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["freq_hz", "ground_asd", *nb.sensors, "isotropic_worst_case"])
        for k in range(len(nb.freq_hz)):
            w.writerow([repr(float(nb.freq_hz[k])), repr(float(nb.ground[k])),
                        *(repr(float(x)) for x in nb.asd[k]), repr(float(nb.worst_case[k]))])
        if args.out:
            from ..io.atomic import atomic_write

            with atomic_write(args.out) as fh:
                fh.write(buf.getvalue())
            for name in nb.sensors:
                print(f"{name}: rms {nb.rms(name):.3g} over {args.fmin:g}-{args.fmax:g} Hz")
        else:
            sys.stdout.write(buf.getvalue())
        return 0
    if args.command == "report":
        from ..io.measured import read_measured
        from .report import write_report

        data = read_measured(args.data, stack) if args.data else None
        rep = write_report(stack, args.out, data=data)
        print(f"wrote {rep.html} ({len(rep.figures)} figures" + (f"; diagnosis of {data.source}" if data else "") + ")")
        return 0
    return 2


def _read_table(path: str, K0: float):
    import math

    from ..io.atomic import read_csv_rows

    cols, rows = read_csv_rows(path)
    if {"freq_hz", "re", "im"} <= set(cols):
        kind = "re"
    elif {"freq_hz", "k1", "k2"} <= set(cols):
        kind = "k"
    else:
        raise SsstackError(f"{path}: expected the columns freq_hz,re,im or freq_hz,k1,k2; got {','.join(cols)}")
    f, K = [], []
    for line, row in rows:
        try:
            a = float(row["freq_hz"])
            b, c = (float(row["re"]), float(row["im"])) if kind == "re" else (float(row["k1"]), float(row["k2"]))
        except (TypeError, ValueError):
            raise SsstackError(f"{path}: line {line}: expected numbers") from None
        if not all(math.isfinite(x) for x in (a, b, c)):
            raise SsstackError(f"{path}: line {line}: NaN or infinite value")
        f.append(a)
        K.append(complex(b, c) * (K0 if kind == "k" else 1.0))
    f = np.array(f)
    if len(f) < 2 or np.any(np.diff(f) <= 0) or f[0] < 0:
        raise SsstackError(f"{path}: freq_hz must be >= 0 and strictly increasing, with at least two rows")
    return f, np.array(K)


def _fit_stiffness(args) -> int:
    from elastomers.fitting import fit_stiffness

    from ..model.units import QuantityError, quantity

    try:
        K0 = quantity(args.K0, "stiffness") if any(c.isalpha() for c in args.K0) else float(args.K0)
    except (QuantityError, ValueError) as exc:
        raise SsstackError(f"--K0: {exc}") from None
    if args.viton:
        from elastomers.viton import viton_table1

        fv, k1, k2 = viton_table1()
        f, K = np.array(fv), (np.array(k1) + 1j * np.array(k2)) * K0
    elif args.table:
        f, K = _read_table(args.table, K0)
    else:
        raise SsstackError("give a TABLE.csv or --viton")
    if np.any(np.abs(K) == 0):
        raise SsstackError("the table has a zero stiffness; a relative fit needs |K| > 0")
    res = fit_stiffness(f, K, order=args.order, tol=args.tol, method=args.method, trust=args.trust,
                        fmin=args.fmin, fmax=args.fmax)
    if args.json:
        _emit_json(args, res.to_json())
    if args.json != "-":
        print(f"{res.method}, order {res.order}, trust {res.trust}: max rel error {res.max_rel_error:.4g} "
              f"(storage {res.max_rel_error_storage:.3g}, loss {res.max_rel_error_loss:.3g}), "
              f"rms {res.rms_rel_error:.4g}; stable {res.stable}, passive {res.passive}"
              + (f" (enforcing passivity cost {res.passivity_cost:.3g} rms)" if res.passivity_cost else ""))
    return 0


def _control(args) -> int:
    from ..control.design import design
    from ..control.result import write_design
    from ..control.spec import bundled_spec, read_spec
    from ..io.examples import load

    stack = load(args.stack)
    if args.spec is None or not args.spec.endswith(".toml"):
        spec = bundled_spec(args.spec or stack.name)
    else:
        spec = read_spec(args.spec)
    if args.out:
        from ..io.atomic import check_directory
        check_directory(args.out)
    res = design(stack, spec, order=args.order, verbose=args.verbose)
    if args.out:
        write_design(res, args.out)
    if args.json:
        _emit_json(args, res.to_json())
    if args.json != "-":
        d = res.to_json()
        print(f"{stack.name}: gamma {d['gamma']:.4g}, peak reduction {d['peak_reduction_db']:.1f} dB, "
              f"worst amplification {d['worst_amplification_db']:.2f} dB at {d['worst_amplification_hz']:.3g} Hz, "
              f"modulus margin {d['modulus_margin']:.3f}, controller order {d['controller_order']}, "
              f"stable on the full model: {d['stable_on_full_model']}; design {d['design_time_s']:.1f} s "
              f"on order {d['reduced_order']} of {d['plant_order']}")
    return 0


def main(argv=None) -> int:
    """The ``ssstack`` entry point: bad input is one line ``ssstack: error: ...`` and exit 2."""
    try:
        return run(argv)
    except SsstackError as exc:
        print(f"ssstack: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:             # e.g. `ssstack frf X | head`: the reader left
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (OSError, ValueError) as exc:
        print(f"ssstack: error: {exc}", file=sys.stderr)
        return 2
    except RecursionError:
        print("ssstack: error: the input is nested too deeply to process", file=sys.stderr)
        return 2
    except Exception as exc:            # a bug, not bad input: say so, in one line
        import os

        if os.environ.get("SSSTACK_TRACEBACK"):
            raise
        print(f"ssstack: internal error ({type(exc).__name__}: {_one_line(exc)}); please report it with the "
              "command and its input files (SSSTACK_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return 3


def _one_line(exc) -> str:
    return str(exc).replace("\n", " ")[:300]


if __name__ == "__main__":
    sys.exit(main())
