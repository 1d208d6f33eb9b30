"""The csgp-ml table of docs/csgp-ml.md: CSGP, csgp-ml, the 100-start MLE and the 2-D CRLB per point.

For every ceiling power of the thesis sweep, both noise types and cooperative or not, csgp-ml runs
on the same measurements as CSGP (one ``run_local``, whose extras hold the CSGP stage). The MLE
numbers come from the cache that ``benchmarks/mle_reference.py`` fills (blank where a point is not
cached). Writes a CSV and prints a markdown table. Usage:

    .venv/bin/python -m benchmarks.csgp_ml_table --seeds 1,2 --out docs/csgp-ml-table.csv
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path

import numpy as np

from benchmarks.mle_reference import POWERS_W, point_key, point_scenario

COLUMNS = ("noise", "seed", "power_w", "cooperative", "trials", "csgp_rmse_m", "csgp_ml_rmse_m", "mle_rmse_m",
           "crlb_rmse_m", "ratio_to_best", "ratio_to_crlb", "accepted_fraction", "rounds_mean", "wall_s")


def _rmse(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(errors**2)))


def point(noise: str, power_w: float, cooperative: bool, seed: int, trials: int, cache: Path) -> dict:
    """One row of the table."""
    from coordinator.run.runner import RunSpec, bounds, run_local

    sc = point_scenario(noise, power_w)
    out = run_local(sc, RunSpec(algorithm="csgp-ml", cooperative=cooperative, trials=trials, seed=seed,
                                record_history=False))
    csgp = _rmse(np.linalg.norm(out.result.extras["csgp_x"] - sc.truth[:, :2], axis=-1))
    ml = _rmse(out.errors)
    mle = cached_mle(noise, power_w, cooperative, seed, trials, cache)
    crlb = float(np.sqrt(np.mean(bounds(sc)[0 if cooperative else 1] ** 2)))
    return {
        "noise": noise, "seed": seed, "power_w": power_w, "cooperative": cooperative, "trials": trials,
        "csgp_rmse_m": csgp, "csgp_ml_rmse_m": ml, "mle_rmse_m": mle, "crlb_rmse_m": crlb,
        "ratio_to_best": ml / np.nanmin([csgp, mle]), "ratio_to_crlb": ml / crlb,
        "accepted_fraction": float(out.result.extras["accepted"].mean()),
        "rounds_mean": float(out.result.extras["refine_rounds"].mean()), "wall_s": out.wall_s,
    }


def cached_mle(noise: str, power_w: float, cooperative: bool, seed: int, trials: int, cache: Path) -> float:
    """The cached MLE RMSE of a point (m), NaN if not cached."""
    path = cache / f"{point_key(noise, power_w, cooperative, seed, trials)}.npz"
    return _rmse(np.load(path)["errors"]) if path.exists() else float("nan")


def with_mle(row: dict, cache: Path) -> dict:
    """The row with the MLE column (and the ratio) refreshed from the cache."""
    mle = cached_mle(row["noise"], row["power_w"], row["cooperative"], row["seed"], row["trials"], cache)
    return {**row, "mle_rmse_m": mle, "ratio_to_best": row["csgp_ml_rmse_m"] / np.nanmin([row["csgp_rmse_m"], mle])}


def read_rows(path: Path) -> list[dict]:
    """Rows of a CSV this script wrote, with their types back."""
    kinds = {"noise": str, "seed": int, "trials": int, "cooperative": lambda v: v == "True"}
    with open(path, newline="") as f:
        return [{k: kinds.get(k, float)(v) for k, v in r.items()} for r in csv.DictReader(f)]


def pivot(rows: list[dict], noise: str, seed: int) -> str:
    """One markdown table per noise and seed: powers down, non-cooperative then cooperative across."""
    def cell(v: float) -> str:
        return "-" if np.isnan(v) else f"{v:.4g}"

    head = ("| P_c | CSGP nc | MLE nc | **csgp-ml nc** | CRLB nc | ratio nc | CSGP c | MLE c | **csgp-ml c** | CRLB c "
            "| ratio c |")
    lines = [head, "|---" * 11 + "|"]
    for p in POWERS_W:
        parts = [f"{p:g} W"]
        for coop in (False, True):
            r = next(r for r in rows if (r["noise"], r["seed"], r["power_w"], r["cooperative"]) == (noise, seed, p, coop))
            parts += [cell(r["csgp_rmse_m"]), cell(r["mle_rmse_m"]), f"**{r['csgp_ml_rmse_m']:.4g}**",
                      cell(r["crlb_rmse_m"]), f"{r['ratio_to_best']:.3f} / {r['ratio_to_crlb']:.3f}"]
        lines.append("| " + " | ".join(parts) + " |")
    return "\n".join(lines)


def markdown(rows: list[dict]) -> str:
    """The rows as a markdown table."""
    head = "| noise | seed | P_c | coop | CSGP | MLE | csgp-ml | CRLB | /min(CSGP,MLE) | /CRLB | accepted |"
    lines = [head, "|---" * 11 + "|"]
    for r in rows:
        mle = "n/a" if np.isnan(r["mle_rmse_m"]) else f"{r['mle_rmse_m']:.4g}"
        lines.append(
            f"| {r['noise']} | {r['seed']} | {r['power_w']:g} W | {'c' if r['cooperative'] else 'nc'} | "
            f"{r['csgp_rmse_m']:.4g} | {mle} | {r['csgp_ml_rmse_m']:.4g} | {r['crlb_rmse_m']:.4g} | "
            f"{r['ratio_to_best']:.3f} | {r['ratio_to_crlb']:.3f} | {100 * r['accepted_fraction']:.0f}% |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default="/tmp/vlpnet-mle", help="directory of the cached MLE points")
    ap.add_argument("--trials", type=int, default=200, help="Monte Carlo trials per point")
    ap.add_argument("--seeds", default="1", help="measurement seeds, comma-separated")
    ap.add_argument("--noises", default="gaussian,exponential", help="noise models, comma-separated")
    ap.add_argument("--out", default="csgp-ml-table.csv", help="CSV to write")
    ap.add_argument("--refresh", action="store_true",
                    help="reread --out, refresh its MLE column from the cache and print the tables (no runs)")
    args = ap.parse_args()
    if args.refresh:
        rows = [with_mle(r, Path(args.cache)) for r in read_rows(Path(args.out))]
        _write(rows, Path(args.out))
        for noise, seed in dict.fromkeys((r["noise"], r["seed"]) for r in rows):
            print(f"\n{noise} noise, seed {seed} (RMSE in m; ratio = csgp-ml / min(CSGP, MLE) and / CRLB)\n")
            print(pivot(rows, noise, seed))
        return
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        for noise in args.noises.split(","):
            for coop in (False, True):
                for p in POWERS_W:
                    rows.append(point(noise, p, coop, seed, args.trials, Path(args.cache)))
                    print(markdown(rows[-1:]).splitlines()[-1], flush=True)
    _write(rows, Path(args.out))
    print(markdown(rows))


def _write(rows: list[dict], path: Path) -> None:
    """The CSV, through a temporary file and an atomic rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
