"""Multistart-MLE reference points for the csgp-ml table, cached on disk (the MLE is the slow part).

Each point (noise, ceiling power, cooperation, seed) runs ``coordinator.run.runner.run_local`` with the
MLE on the default scenario and writes ``<cache>/<key>.npz`` (estimates and errors) atomically, so
an interrupted run keeps its finished points and a rerun skips them. Usage:

    .venv/bin/python benchmarks/mle_reference.py --cache /tmp/vlpnet-mle --trials 200 --workers 2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
from coordinator.scenario.shipped import SCENARIOS_DIR

POWERS_W = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)  # thesis Fig. 5.5 sweep of P_c
MLE_STARTS = {"gaussian": 100, "exponential": 25}  # 100 starts (thesis Sec. 5.5), 25 (exponential, as the reference prototype)


def point_key(noise: str, power_w: float, cooperative: bool, seed: int, trials: int) -> str:
    """File stem of one cached point."""
    return f"mle_{noise}_{power_w:g}W_{'c' if cooperative else 'nc'}_s{seed}_t{trials}"


def point_scenario(noise: str, power_w: float, *, mle_starts: int | None = None):
    """The default (thesis Fig. 5.2) scenario at ceiling power ``power_w`` with ``noise``."""
    from coordinator.scenario.model import load_scenario

    base = load_scenario(SCENARIOS_DIR / "keskin2018.toml")
    overrides = {"anchors.*.power_w": power_w, "noise.model": noise}
    if mle_starts is not None:
        overrides["algorithm.mle_starts"] = mle_starts
    return base.with_overrides(overrides)


def _run(task: tuple[str, float, bool, int, int, str]) -> str:
    from coordinator.run.runner import RunSpec, run_local

    noise, power, coop, seed, trials, cache = task
    path = Path(cache) / f"{point_key(noise, power, coop, seed, trials)}.npz"
    if path.exists():
        return f"{path.name} (cached)"
    sc = point_scenario(noise, power, mle_starts=MLE_STARTS[noise])
    out = run_local(sc, RunSpec(algorithm="mle", cooperative=coop, trials=trials, seed=seed, record_history=False))
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, x=out.result.x, errors=out.errors, wall_s=out.wall_s)
    os.replace(tmp, path)
    rmse = float(np.sqrt(np.mean(out.errors**2)))
    return f"{path.name} rmse {rmse:.4g} m in {out.wall_s:.0f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default="/tmp/vlpnet-mle", help="directory of the cached points")
    ap.add_argument("--trials", type=int, default=200, help="Monte Carlo trials per point")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--seeds", default="1,2", help="measurement seeds, comma-separated")
    ap.add_argument("--noises", default="gaussian,exponential", help="noise models, comma-separated")
    ap.add_argument("--powers", default=",".join(f"{p:g}" for p in POWERS_W),
                    help="ceiling powers (W), comma-separated, in the order to run them")
    args = ap.parse_args()
    Path(args.cache).mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    tasks = [(noise, p, coop, seed, args.trials, args.cache)
             for seed in seeds for noise in args.noises.split(",")
             for p in (float(v) for v in args.powers.split(",")) for coop in (True, False)]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for line in pool.imap_unordered(_run, tasks):
            print(line, flush=True)


if __name__ == "__main__":
    main()
