"""Active isolation: design specs, controller structures, the fixed-structure design (CasADi/IPOPT), baselines.

``spec`` (the design spec file), ``structures`` (filters and state spaces as parameter vectors),
``controller`` (a designed controller), ``loops`` (the closed loop and its maps on a grid),
``metrics`` (what a design achieves; the weighted H-infinity norm), ``nlp`` (the CasADi
constraints and their derivatives), ``problem`` and ``cuts`` (the design problem on a grid, its
cutting planes), ``rounds`` (the cutting-plane / trust-region rounds of IPOPT), ``starts``
(where a design starts), ``design`` (:func:`~ssstack.control.design.design`: plants, search,
verification), ``result`` (``DesignResult``, ``write_design``), ``baselines`` (hinfsyn, LQG).
"""
