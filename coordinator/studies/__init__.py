"""Studies built from many runs: Monte Carlo sweeps, convergence testing under noise models,
and the reproduction of the papers' figures and claims."""
