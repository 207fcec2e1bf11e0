"""Linear-systems algorithms that know nothing of stacks.

:class:`DescriptorSystem` (``E x' = A x + B u, y = C x + D u``) with exact,
fast frequency responses; :func:`solve_sum` solves ``(sum_j c_j(f) M_j) X = R``
over many frequencies, densely or in band form.
"""

from .descriptor import DescriptorSystem
from .linsolve import solve_sum

__all__ = ["DescriptorSystem", "solve_sum"]
