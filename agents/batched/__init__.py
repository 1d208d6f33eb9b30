"""The in-process engine, batched over Monte Carlo trials: the numpy engine, its numba kernel,
and the csgp-ml refinement driver."""
