"""The one-PD pointing model of Zhou 2018 (eqs. 6, 63, 65)."""

import numpy as np
from numpy.testing import assert_allclose

from channel.finite_differences import relative_jacobian_error
from channel.pose.pointing import check_pointing_model, pointing_gains, pointing_jacobian


def _states(rng, n):
    x = np.column_stack([rng.uniform(1, 8, n), rng.uniform(1, 8, n), rng.uniform(0.3, 2.5, n)])
    u = rng.normal(size=(n, 3))
    u[:, 2] = np.abs(u[:, 2]) + 1.0
    return x, u * rng.uniform(0.5, 2.0, (n, 1))  # non-unit u: only the direction may matter


def test_pointing_jacobian_matches_central_differences(zhou_setup, rng):
    model = zhou_setup.problem.model
    x, u = _states(rng, 5)
    _, jac = pointing_jacobian(model, x, u)
    assert relative_jacobian_error(jac, lambda d: pointing_gains(model, x + d[:3], u + d[3:])) < 1e-6


def test_pointing_gain_depends_only_on_the_direction_of_u(zhou_setup, rng):
    model = zhou_setup.problem.model
    x, u = _states(rng, 4)
    assert_allclose(pointing_gains(model, x, u), pointing_gains(model, x, 3.7 * u), rtol=1e-13)
    _, jac = pointing_jacobian(model, x, u)
    assert_allclose(np.einsum("tli,ti->tl", jac[..., 3:], u), 0.0, atol=1e-12 * np.abs(jac).max())


def test_pointing_model_rejects_a_multi_pd_receiver(shen_setup):
    import pytest

    with pytest.raises(ValueError, match="one PD"):
        check_pointing_model(shen_setup.problem.model)
