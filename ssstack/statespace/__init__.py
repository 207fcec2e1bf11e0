"""Descriptor state-space realizations of stacks: passive rational fits of non-realizable springs, the realization, the control plant."""
