"""Monte Carlo sweeps over scenario keys: the grid of points, the resumable runner, the figures."""
