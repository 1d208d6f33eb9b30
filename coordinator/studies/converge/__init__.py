"""Convergence testing under noise models: the study, its files and its figures."""
