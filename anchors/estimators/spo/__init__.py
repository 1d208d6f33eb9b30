"""Shen, Li, Steendam 2020 (IEEE JSAC): a receiver's position and orientation on SO(3) x R^3 from
the RSS of the anchors: the closed-form DLT start, Gauss-Newton, the interior-point method, and
the position-only baselines."""
