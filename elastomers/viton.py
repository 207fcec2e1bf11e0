"""The VITON spring of the seed: Table 1 of isolation-stack-modeling.txt.

``K(f) = K0 (k1 + i k2)`` with ``K0 = 1709.1 lbf/in`` axial and ``284.9 lbf/in``
shear (DC stiffnesses from the seed's fine-mesh NASTRAN model rescaled to the
MIT DC axial stiffness). The table prints ``k2`` and ``1 - k1``.
"""

from __future__ import annotations

import csv
from functools import lru_cache
from importlib import resources

from .models import FrequencyTable

LBF_PER_IN = 4.4482216152605 / 0.0254
#: DC axial stiffness of one VITON spring, 1709.1 lbf/in, in N/m.
VITON_AXIAL_K0 = 1709.1 * LBF_PER_IN
#: DC shear stiffness of one VITON spring, 284.9 lbf/in, in N/m.
VITON_SHEAR_K0 = 284.9 * LBF_PER_IN


@lru_cache(maxsize=1)
def viton_table1() -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """Table 1 as printed: ``(freq_hz, k1, k2)`` with ``k1 = 1 - (1 - k1)``."""
    text = resources.files("elastomers").joinpath("data/viton-table1.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    f = tuple(float(r["freq_hz"]) for r in rows)
    k1 = tuple(1.0 - float(r["one_minus_k1"]) for r in rows)
    k2 = tuple(float(r["k2"]) for r in rows)
    return f, k1, k2


def viton_table(K0: float) -> FrequencyTable:
    """The VITON complex stiffness ``K0 (k1 + i k2)`` of Table 1 (N/m).

    Parameters
    ----------
    K0 : float
        DC stiffness (N/m), e.g. :data:`VITON_AXIAL_K0` or :data:`VITON_SHEAR_K0`.
    """
    f, k1, k2 = viton_table1()
    return FrequencyTable(f, tuple(K0 * a for a in k1), tuple(K0 * b for b in k2))
