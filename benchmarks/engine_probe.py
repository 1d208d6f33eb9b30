"""Engine measurements in a fresh process: ``python -m benchmarks.engine_probe JOBS`` -> JSON.

JOBS is a JSON list of ``{"key", "algorithm", "trials", "kernel", "one_at_a_time", "memory"}``;
the answer is one JSON object mapping each key to its figures. A fresh process runs with one
thread (the caller sets the thread variables before numpy loads) and no state from the caller.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
import tracemalloc

import numpy as np

from agents.batched.engine import EngineOptions, run_engine
from agents.sets import build_sets
from anchors.initialisation import closest_connected_led
from channel.measurements import draw_measurements
from coordinator.scenario.shipped import DEFAULT_SCENARIO
from coordinator.run.runner import ESTIMATORS, Problem
from coordinator.scenario.model import load_scenario

__all__ = ["measure"]


def _problem(power_w: float, trials: int):
    sc = load_scenario(DEFAULT_SCENARIO).with_overrides(
        {"anchors.*.power_w": power_w, "algorithm.delta": 1e-10, "algorithm.max_iterations": 1000})
    network = sc.network()
    measurements = draw_measurements(network, sc.truth, sc.noise_model(), seed=sc.seed, trials=trials)
    z0 = np.broadcast_to(closest_connected_led(network, sc.truth, dim=sc.dimension, room=sc.room),
                         (trials, network.n_units, sc.dimension)).copy()
    return sc, measurements, z0


def _run(sc, measurements, z0, algorithm: str, kernel: str, one_at_a_time: bool) -> np.ndarray:
    """Iterations per trial of one estimator run (cooperative)."""
    if algorithm == "mle":
        problem = Problem(scenario=sc, measurements=measurements, z0=z0, cooperative=True, seed=sc.seed,
                          record_history=False, progress=None)
        return ESTIMATORS["mle"](problem).iterations
    sets = build_sets(sc.network(), measurements, heights=sc.heights, cooperative=True, eps=sc.algorithm.epsilon)
    opts = EngineOptions(algorithm=algorithm, kernel=kernel, delta=sc.algorithm.delta,
                         max_iterations=sc.algorithm.max_iterations)
    if not one_at_a_time:
        return run_engine(sets, z0, opts).iterations
    return np.concatenate([run_engine(sets.take_trials(np.array([t])), z0[t : t + 1], opts).iterations
                           for t in range(z0.shape[0])])


def warm_up() -> float:
    """Seconds to load (or, on a fresh checkout, compile) the fused kernel: one 1-trial run."""
    start = time.perf_counter()
    sc, measurements, z0 = _problem(0.1, 1)
    _run(sc, measurements, z0, "csgp", "fused", False)
    return time.perf_counter() - start


def measure(algorithm: str, trials: int, *, kernel: str = "fused", one_at_a_time: bool = False,
            memory: bool = False, power_w: float = 0.1) -> dict:
    """CPU and wall seconds of one run; with memory, a second run under tracemalloc for the peak.

    The peak counts every allocation from drawing the measurements to the estimates.
    """
    sc, measurements, z0 = _problem(power_w, trials)
    cpu, wall = time.process_time(), time.perf_counter()
    iterations = _run(sc, measurements, z0, algorithm, kernel, one_at_a_time)
    out = {"cpu_s": time.process_time() - cpu, "wall_s": time.perf_counter() - wall, "trials": trials,
           "mean_iterations": float(np.mean(iterations))}
    if memory:
        tracemalloc.start()
        _run(*_problem(power_w, trials), algorithm, kernel, one_at_a_time)
        out["peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("jobs", help="JSON list of measurements (see the module docstring)")
    jobs = json.loads(p.parse_args().jobs)
    out = {"warmup_s": warm_up()}
    for job in jobs:
        out[job["key"]] = measure(job["algorithm"], job["trials"], kernel=job.get("kernel", "fused"),
                                  one_at_a_time=job.get("one_at_a_time", False), memory=job.get("memory", False))
        print(json.dumps({"done": job["key"]}), flush=True)  # progress for the caller
    out["maxrss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
