"""``ssstack fit-stiffness``: a passive rational fit of a complex stiffness table."""

from __future__ import annotations

import numpy as np

from ...model.errors import SsstackError
from ..common import add_command, emit_json, json_option


def add_parser(sub) -> None:
    """Add ``fit-stiffness`` and its arguments to the subcommands ``sub``."""
    fs = add_command(sub, "fit-stiffness", run, help="passive rational fit of a complex stiffness table")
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
    json_option(fs, "the fit")


def run(args) -> int:
    """Fit the table (or ``--viton``); print or emit the fit's errors and passivity; return 0."""
    from elastomers.fitting import fit_stiffness

    f, K = stiffness_table(args)
    if np.any(np.abs(K) == 0):
        raise SsstackError("the table has a zero stiffness; a relative fit needs |K| > 0")
    res = fit_stiffness(f, K, order=args.order, tol=args.tol, method=args.method, trust=args.trust,
                        fmin=args.fmin, fmax=args.fmax)
    if args.json:
        emit_json(args, res.to_json())
    if args.json != "-":
        print(f"{res.method}, order {res.order}, trust {res.trust}: max rel error {res.max_rel_error:.4g} "
              f"(storage {res.max_rel_error_storage:.3g}, loss {res.max_rel_error_loss:.3g}), "
              f"rms {res.rms_rel_error:.4g}; stable {res.stable}, passive {res.passive}"
              + (f" (enforcing passivity cost {res.passivity_cost:.3g} rms)" if res.passivity_cost else ""))
    return 0


def stiffness_table(args) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and complex stiffnesses of ``--viton`` or the TABLE, scaled by ``--K0``."""
    from ...model.units import QuantityError, quantity

    try:
        K0 = quantity(args.K0, "stiffness") if any(c.isalpha() for c in args.K0) else float(args.K0)
    except (QuantityError, ValueError) as exc:
        raise SsstackError(f"--K0: {exc}") from None
    if args.viton:
        from elastomers.viton import viton_table1

        fv, k1, k2 = viton_table1()
        return np.array(fv), (np.array(k1) + 1j * np.array(k2)) * K0
    if args.table:
        return read_table(args.table, K0)
    raise SsstackError("give a TABLE.csv or --viton")


def read_table(path: str, K0: float) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV ``freq_hz,re,im`` (as it is) or ``freq_hz,k1,k2`` (scaled by ``K0``)."""
    import math

    from ...io.atomic import read_csv_rows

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
