"""Design studies: parameter sweeps, Monte Carlo, optimization, their backends."""
