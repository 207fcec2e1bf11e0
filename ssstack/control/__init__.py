"""Active isolation: design specs, controller structures, the fixed-structure design (CasADi/IPOPT), baselines."""
