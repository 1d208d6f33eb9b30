"""Specification of the batched CCGP / CSGP engine (thesis Algs. 4-5, eqs. 5.40-5.59).

Reference numbers are the reference prototype's (docs/architecture.md), not the thesis's.

Statistical bounds were set after measuring several seeds; the measured values are in comments.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from agents.algorithms.steps import STEPS
from agents.batched.engine import EngineOptions, run_engine
from agents.sets import build_sets
from anchors.estimators.base import Status
from channel.links import link_gains
from channel.measurements import draw_measurements
from channel.network import Network
from channel.noise import ExponentialNoise, GaussianNoise

ALGORITHMS = ["csgp", "ccgp"]
SCHEDULES = ["sequential", "synchronous"]


def _run(net, meas, truth, z0, *, cooperative, **opts):
    sets = build_sets(net, meas, heights=truth[:, 2], cooperative=cooperative)
    z0 = np.broadcast_to(np.asarray(z0, float), (meas.shape[0], net.n_units, 2)).copy()
    return run_engine(sets, z0, EngineOptions(**opts))


def _errors(x, truth):
    """(trials, units) m 2-D position errors."""
    return np.linalg.norm(x - truth[:, :2], axis=-1)


def _rmse(x, truth):
    """sqrt of the mean over trials and units of the squared 2-D error."""
    return float(np.sqrt(np.mean(_errors(x, truth) ** 2)))


# --- noiseless runs --------------------------------------------------------------------------


@pytest.mark.parametrize("cooperative", [False, True])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_noiseless_converges_to_truth(thesis_network, truth, init_2d, algorithm, cooperative):
    # Noiseless sets are consistent, so both converge to the truth (thesis Props. 1-4). With
    # delta = 1e-14 the runs stop after 186 (CSGP nc) to 856 (CSGP c) iterations with errors
    # <= 8e-6 m; the default delta = 1e-10 leaves CSGP c at 7.7e-4 m.
    net = thesis_network()
    meas = link_gains(net, truth)[None]
    r = _run(net, meas, truth, init_2d, cooperative=cooperative, algorithm=algorithm, delta=1e-14, max_iterations=5000)
    assert r.status[0] == Status.DELTA_REACHED
    assert np.all(_errors(r.x, truth) < 1e-3)


@pytest.mark.parametrize("cooperative", [False, True])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_noiseless_error_shrinks_with_more_iterations(thesis_network, truth, init_2d, algorithm, cooperative):
    # Worst-unit error after n and 2n iterations for n = 25, 50, 100 (delta = 0, so nothing stops
    # early). Measured ratios err(2n) / err(n): 0.11-0.63.
    net = thesis_network()
    meas = link_gains(net, truth)[None]
    r = _run(net, meas, truth, init_2d, cooperative=cooperative, algorithm=algorithm, delta=0.0,
             max_iterations=200, record_history=True)
    assert r.history.shape == (201, 1, 2, 2)
    err = {n: _errors(r.history[n], truth).max() for n in (25, 50, 100, 200)}
    for n in (25, 50, 100):
        assert err[2 * n] < 0.9 * err[n]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_synchronous_schedule_noiseless_converges_to_truth(thesis_network, truth, init_2d, algorithm):
    # Jacobi updates (every unit from the iteration-n estimates, thesis Remark 2) converge as well:
    # measured 792 (CSGP) / 222 (CCGP) iterations, errors <= 8e-6 m.
    net = thesis_network()
    meas = link_gains(net, truth)[None]
    r = _run(net, meas, truth, init_2d, cooperative=True, algorithm=algorithm, schedule="synchronous",
             delta=1e-14, max_iterations=5000)
    assert r.status[0] == Status.DELTA_REACHED
    assert np.all(_errors(r.x, truth) < 1e-3)


def test_engine_schedules_agree_without_cooperation(thesis_network, truth, init_2d, sigma_w):
    # Without cooperative links no unit reads another's estimate, so the two schedules coincide.
    net = thesis_network(0.3)
    meas = draw_measurements(net, truth, GaussianNoise(sigma_w), seed=5, trials=10)
    for algorithm in ALGORITHMS:
        seq = _run(net, meas, truth, init_2d, cooperative=False, algorithm=algorithm, max_iterations=200)
        syn = _run(net, meas, truth, init_2d, cooperative=False, algorithm=algorithm, schedule="synchronous",
                   max_iterations=200)
        assert_allclose(seq.x, syn.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_sequential_schedule_uses_the_new_estimates_of_earlier_units(
    thesis_network, truth, init_2d, sigma_w, algorithm
):
    # Algs. 4-5 and Remark 2: in iteration n unit j sees x_i^(n+1) for i < j (Gauss-Seidel); in the
    # synchronous schedule every unit sees x^(n). One engine iteration is rebuilt from the step
    # function of the algorithm with exactly those positions.
    net = thesis_network(0.3)
    meas = draw_measurements(net, truth, GaussianNoise(sigma_w), seed=9, trials=8)
    sets = build_sets(net, meas, heights=truth[:, 2], cooperative=True)
    z0 = np.broadcast_to(init_2d, (8, 2, 2)).copy()
    step = STEPS[algorithm]
    lam0 = np.ones((8, 2) if algorithm == "csgp" else (8, 2, 2))
    first = step(sets, np.array([0]), z0[:, [0]], sets.full_positions(z0), lam0[:, [0]], beta=1e-3, xi=0.5)
    z_mid = z0.copy()
    z_mid[:, [0]] = first.x
    second = step(sets, np.array([1]), z_mid[:, [1]], sets.full_positions(z_mid), lam0[:, [1]], beta=1e-3, xi=0.5)
    jacobi = step(sets, np.arange(2), z0, sets.full_positions(z0), lam0, beta=1e-3, xi=0.5)
    seq = run_engine(sets, z0, EngineOptions(algorithm=algorithm, max_iterations=1)).x
    syn = run_engine(sets, z0, EngineOptions(algorithm=algorithm, schedule="synchronous", max_iterations=1)).x
    assert_allclose(seq, np.concatenate([first.x, second.x], axis=1), rtol=0, atol=1e-12)
    assert_allclose(syn, jacobi.x, rtol=0, atol=1e-12)
    assert_allclose(seq[:, 0], syn[:, 0], rtol=0, atol=1e-12)  # V1 goes first either way
    assert np.max(np.abs(seq[:, 1] - syn[:, 1])) > 1e-3  # V2 saw V1's new estimate


# --- batch equivalence -----------------------------------------------------------------------


@pytest.mark.parametrize("schedule", SCHEDULES)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_batched_run_equals_loop_over_trials(thesis_network, truth, init_2d, sigma_w, algorithm, schedule):
    # 20 noisy trials at 100 mW, cooperative; delta = 1e-6 and n_max = 80 so that some trials stop
    # early (3-9 of 20, and leave the batch) while others run to the cap. Measured: bitwise equal.
    trials = 20
    net = thesis_network(0.1)
    meas = draw_measurements(net, truth, GaussianNoise(sigma_w), seed=3, trials=trials)
    sets = build_sets(net, meas, heights=truth[:, 2], cooperative=True)
    z0 = np.broadcast_to(init_2d, (trials, 2, 2)).copy()
    opts = EngineOptions(algorithm=algorithm, schedule=schedule, delta=1e-6, max_iterations=80)
    batch = run_engine(sets, z0, opts)
    singles = [run_engine(sets.take_trials(np.array([t])), z0[t : t + 1], opts) for t in range(trials)]
    assert np.max(np.abs(batch.x - np.concatenate([s.x for s in singles]))) <= 1e-12
    assert_array_equal(batch.iterations, [s.iterations[0] for s in singles])
    assert_array_equal(batch.status, [s.status[0] for s in singles])
    assert_array_equal(batch.projections, [s.projections[0] for s in singles])
    stopped = batch.status == Status.DELTA_REACHED
    assert stopped.any() and (~stopped).any()  # both kinds of trial were compared
    # eq. 5.103 averages over the batch, finished trials contributing 0
    padded = np.zeros((trials, len(batch.residuals)))
    for t, s in enumerate(singles):
        padded[t, : len(s.residuals)] = s.residuals
    assert_allclose(batch.residuals, padded.mean(axis=0), rtol=1e-12, atol=0)


# --- residuals (eq. 5.103) -------------------------------------------------------------------


def _residuals(thesis_network, truth, init_2d, sigma_w, noise_cls, ceiling_w, cooperative):
    net = thesis_network(ceiling_w)
    meas = draw_measurements(net, truth, noise_cls(sigma_w), seed=0, trials=200)
    r = _run(net, meas, truth, init_2d, cooperative=cooperative, algorithm="ccgp", delta=0.0, max_iterations=300)
    assert r.residuals.shape == (300,)
    return r.residuals


def _window(res, start):
    """Mean residual over iterations start+1 .. start+50 (residuals[n - 1] is iteration n)."""
    return res[start : start + 50].mean()


def test_engine_ccgp_residual_decays_under_subtractive_exponential_noise(thesis_network, truth, init_2d, sigma_w):
    # Consistent case (P^ <= alpha): no limit cycle. Measured at 1 W, nc, seeds 0-5: mean over
    # iterations 201-300 4.3e-4 - 6.3e-4, last 2.2e-4 - 3.9e-4 (reference prototype: ~4e-4), and
    # the 50-iteration window means fall by 0.36-0.41x from iterations 151-200 to 251-300.
    res = _residuals(thesis_network, truth, init_2d, sigma_w, ExponentialNoise, 1.0, cooperative=False)
    assert res[200:].mean() < 1e-3
    assert res[-1] < 1e-3
    assert _window(res, 250) < 0.6 * _window(res, 150)  # still decaying: no plateau
    assert _window(res, 150) < 0.6 * _window(res, 50)


def test_engine_ccgp_cooperative_residual_decays_under_subtractive_exponential_noise(
    thesis_network, truth, init_2d, sigma_w
):
    # Measured at 1 W, c, seeds 0-5: tail mean 1.4e-5 - 4.0e-5 (reference prototype: 4e-6 to
    # 9e-5). Already small by iteration 100 and locally jagged, so only the level is asserted.
    res = _residuals(thesis_network, truth, init_2d, sigma_w, ExponentialNoise, 1.0, cooperative=True)
    assert res[200:].mean() < 1e-3
    assert res[200:].mean() < 1e-2 * res[:10].mean()


@pytest.mark.parametrize("cooperative, plateau", [(False, 4.4e-2), (True, 9.5e-2)])
def test_engine_ccgp_residual_plateaus_under_gaussian_noise(thesis_network, truth, init_2d, sigma_w, cooperative, plateau):
    # Inconsistent sets: CCGP limit-cycles (thesis footnote 8). Measured at 100 mW, seeds 0-5:
    # tail mean (iterations 201-300) nc 3.8e-2 - 6.0e-2, c 8.4e-2 - 1.06e-1 (reference prototype:
    # 4.4e-2 and 9.5e-2); window means from 151-200 to 251-300 change by less than 1%.
    res = _residuals(thesis_network, truth, init_2d, sigma_w, GaussianNoise, 0.1, cooperative=cooperative)
    tail = res[200:].mean()
    assert tail > 1e-2
    assert plateau / 2 < tail < plateau * 2
    assert _window(res, 250) > 0.9 * _window(res, 150)  # flat, not decaying


# --- Monte Carlo acceptance (Fig. 5.5 at 100 mW) ---------------------------------------------


def _rmse_table(thesis_network, truth, init_2d, sigma_w, trials, seed):
    net = thesis_network(0.1)
    meas = draw_measurements(net, truth, GaussianNoise(sigma_w), seed=seed, trials=trials)
    rmse = {
        (alg, coop): _rmse(_run(net, meas, truth, init_2d, cooperative=coop, algorithm=alg).x, truth)
        for alg in ALGORITHMS
        for coop in (False, True)
    }
    return rmse


@pytest.mark.slow
def test_engine_cooperation_lowers_rmse_at_100mw(thesis_network, truth, init_2d, sigma_w):
    # Thesis Fig. 5.5 at 100 mW: ~60 cm gain for CSGP, ~70 cm for CCGP (prototype 60 / 78 cm).
    # Measured with 200 trials, seeds 0-11: CSGP gain 0.54-0.75 m (mean 0.63), CCGP gain
    # 0.61-0.80 m (mean 0.71); seed 0: CSGP 1.675 -> 1.110, CCGP 1.813 -> 1.126.
    rmse = _rmse_table(thesis_network, truth, init_2d, sigma_w, trials=200, seed=0)
    assert rmse["csgp", False] - rmse["csgp", True] >= 0.4
    assert rmse["ccgp", False] - rmse["ccgp", True] >= 0.5
    # and the levels reproduce the reference prototype's (1.775 / 1.172 / 1.901 / 1.126) within
    # 15%: over seeds 0-11 they were 7-11% low at worst.
    reference = {("csgp", False): 1.775, ("csgp", True): 1.172, ("ccgp", False): 1.901, ("ccgp", True): 1.126}
    for key, ref in reference.items():
        assert rmse[key] == pytest.approx(ref, rel=0.15), key


def test_engine_cooperation_lowers_rmse_at_100mw_quick(thesis_network, truth, init_2d, sigma_w):
    # The quick variant of the slow test above with 60 trials. The bounds are looser because the
    # Monte Carlo spread of a gain grows as 1/sqrt(trials): over seeds 0-15 with 60 trials we
    # measured CSGP gains 0.45-0.85 m and CCGP gains 0.49-0.87 m (seed 0: 0.555 / 0.593).
    rmse = _rmse_table(thesis_network, truth, init_2d, sigma_w, trials=60, seed=0)
    assert rmse["csgp", False] - rmse["csgp", True] >= 0.3
    assert rmse["ccgp", False] - rmse["ccgp", True] >= 0.35


# --- corner cases: never NaN -----------------------------------------------------------------


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_empty_cooperative_set_equals_noncooperative_run(thesis_network, truth, init_2d, sigma_w, algorithm):
    # cooperative=True on a network without unit-to-unit links: every unit's cooperative set is
    # empty; CCGP then uses theta_nc = 1 and CSGP N_j = 3, i.e. exactly the noncooperative run.
    net = thesis_network(0.3)
    meas = draw_measurements(net, truth, GaussianNoise(sigma_w), seed=2, trials=10)
    ceiling = net.subset_links(~net.link_is_coop)
    with np.errstate(all="raise"):
        empty = _run(ceiling, meas[:, ~net.link_is_coop], truth, init_2d, cooperative=True, algorithm=algorithm,
                     max_iterations=200)
    nc = _run(net, meas, truth, init_2d, cooperative=False, algorithm=algorithm, max_iterations=200)
    assert np.all(np.isfinite(empty.x))
    assert_allclose(empty.x, nc.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_unit_without_links_stays_put(thesis_network, truth, init_2d, algorithm):
    # Only V1's ceiling links: V2 has no function at all and keeps its start; V1 still converges.
    net = thesis_network()
    sub = net.subset_links((net.link_rx_unit == 0) & ~net.link_is_coop)
    meas = link_gains(sub, truth)[None]
    with np.errstate(all="raise"):
        r = _run(sub, meas, truth, init_2d, cooperative=True, algorithm=algorithm, delta=1e-14, max_iterations=5000)
    assert_array_equal(r.x[0, 1], init_2d[1])
    assert _errors(r.x, truth)[0, 0] < 1e-3


@pytest.mark.parametrize("schedule", SCHEDULES)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_unit_that_hears_nothing_but_is_heard_stays_finite(thesis_network, truth, init_2d, sigma_w, algorithm, schedule):
    # V2 receives nothing (its estimate stays put), while V1's cooperative function moves with
    # V2's (wrong) estimate.
    net = thesis_network(0.3)
    keep = net.link_rx_unit == 0
    sub = net.subset_links(keep)
    meas = draw_measurements(net, truth, GaussianNoise(sigma_w), seed=4, trials=10)[:, keep]
    with np.errstate(all="raise"):
        r = _run(sub, meas, truth, init_2d, cooperative=True, algorithm=algorithm, schedule=schedule, max_iterations=300)
    assert np.all(np.isfinite(r.x))
    assert_array_equal(r.x[:, 1], np.broadcast_to(init_2d[1], (10, 2)))
    assert not np.any(r.status == Status.NON_FINITE)


def _s(*v):
    return np.array(v, dtype=float)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_zero_gradient_gives_no_nan(algorithm):
    # One unit whose PD faces straight up (zero offset) starts right below L1: there (x - y) and
    # n_R have no horizontal part, so the 2-D gradient of L1's function is exactly 0. L1's
    # measurement is 1.5x the largest power it can ever deliver, so its function is > 0 with its
    # minimum at that very point: no step can decrease it, the projector is the identity and the
    # unit stays (numerically) where it is. Nothing may turn into NaN.
    net = Network(
        unit_ids=("V1",), emitter_ids=("L1", "L2", "L3"), emitter_unit=[-1, -1, -1],
        emitter_offset=[_s(1, 1, 5), _s(1, 9, 5), _s(9, 1, 5)], emitter_normal=[_s(0, 0, -1)] * 3,
        emitter_power_w=[1.0] * 3, emitter_order=[1] * 3, pd_unit=[0], pd_offset=[_s(0, 0, 0)],
        pd_normal=[_s(0, 0, 1)], pd_area_m2=[1e-4], link_pd=[0, 0, 0], link_emitter=[0, 1, 2],
    )
    truth = np.array([[3.0, 4.0, 1.0]])
    meas = link_gains(net, truth)[None]
    meas[0, 0] = 1.5 * link_gains(net, np.array([[1.0, 1.0, 1.0]]))[0]
    sets = build_sets(net, meas, heights=truth[:, 2])
    with np.errstate(all="raise"):
        r = run_engine(sets, np.array([[[1.0, 1.0]]]), EngineOptions(algorithm=algorithm, max_iterations=50))
    assert np.all(np.isfinite(r.x))
    assert r.status[0] != Status.NON_FINITE
    assert_allclose(r.x[0, 0], [1.0, 1.0], rtol=0, atol=1e-6)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_iterate_on_an_led_gives_no_nan(thesis_network, algorithm):
    # Both units at height 1 m, V1 starts exactly on the effective location of its cooperative
    # function (V2's LED seen from V1's PD 2): r = 0 there, g = c0 and grad = n_R / eps. The run
    # stays finite and still converges to the truth (noiseless): with delta = 1e-14 we measured
    # <= 6e-6 m error after 603 (CSGP) / 1152 (CCGP) iterations; delta = 1e-12 is used here.
    net = thesis_network()
    truth = np.array([[2.0, 5.0, 1.0], [6.0, 6.0, 1.0]])
    sets = build_sets(net, link_gains(net, truth)[None], heights=truth[:, 2])
    f = int(np.flatnonzero(sets.coop[0])[0])
    z0 = np.array([[[0.0, 0.0], [9.0, 9.0]]])
    z0[0, 0] = z0[0, 1] + sets.src_point[0, f, :2]
    led = sets.led_locations(np.array([0]), sets.full_positions(z0))[0, 0, f]
    assert np.array_equal(sets.full_positions(z0)[0, 0], led)  # exactly on the LED
    with np.errstate(all="raise"):
        r = run_engine(sets, z0, EngineOptions(algorithm=algorithm, delta=1e-12, max_iterations=5000))
    assert np.all(np.isfinite(r.x))
    assert np.all(_errors(r.x, truth) < 1e-3)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_negative_measurements_give_no_nan(thesis_network, truth, init_2d, sigma_w, algorithm):
    # At 1 mW 38% of the Gaussian measurements are negative (gamma < 0: that set is all of Omega).
    net = thesis_network(0.001)
    meas = draw_measurements(net, truth, GaussianNoise(sigma_w), seed=1, trials=50)
    assert (meas < 0).mean() > 0.25
    with np.errstate(all="raise"):
        r = _run(net, meas, truth, init_2d, cooperative=True, algorithm=algorithm, max_iterations=200)
    assert np.all(np.isfinite(r.x))
    assert not np.any(r.status == Status.NON_FINITE)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_engine_all_negative_measurements_leave_estimates_at_start(thesis_network, truth, init_2d, sigma_w, algorithm):
    # Every gamma < 0, so every function is negative everywhere: nothing moves and the first
    # iteration meets the delta rule.
    net = thesis_network(0.001)
    meas = -np.abs(draw_measurements(net, truth, GaussianNoise(sigma_w), seed=1, trials=50))
    r = _run(net, meas, truth, init_2d, cooperative=True, algorithm=algorithm)
    assert_array_equal(r.x, np.broadcast_to(init_2d, r.x.shape))
    assert_array_equal(r.iterations, 1)
    assert np.all(r.status == Status.DELTA_REACHED)
