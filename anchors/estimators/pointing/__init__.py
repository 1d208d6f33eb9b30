"""Zhou et al. 2018 (PASS): a one-PD receiver's position and pointing direction alpha = [x; u]:
PASS and its baselines (particle swarm, simulated annealing, grid search, trilateration)."""
