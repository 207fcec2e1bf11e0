"""Elastomer and pad stiffness models.

A stiffness model gives a complex stiffness K at each frequency; a model with
a rational ``k(s)`` also evaluates it at complex ``s``. Constants, frequency
tables (linear interpolation, as in the seed's MATLAB code), the four-pole
(standard linear solid) model and the VITON table of the seed are provided.
"""

from .models import Constant, FourPole, FrequencyTable, StiffnessModel
from .serialize import model_from_dict, model_to_dict
from .viton import VITON_AXIAL_K0, VITON_SHEAR_K0, viton_table, viton_table1

__all__ = [
    "StiffnessModel", "Constant", "FrequencyTable", "FourPole", "model_from_dict", "model_to_dict",
    "viton_table", "viton_table1", "VITON_AXIAL_K0", "VITON_SHEAR_K0",
]
