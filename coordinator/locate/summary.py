"""summary.json of ``vlpnet locate``: errors and bounds per SNR point, with the unit-suffixed fields of ``vlpnet run``'s summary."""

from __future__ import annotations

from typing import Any

import numpy as np

from coordinator.locate.study import LocateOutcome, bound_orientation_deg, status_counts

__all__ = ["locate_summary"]


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _ratio(a: float, b: float) -> float | None:
    return _num(a / b) if np.isfinite(b) and b > 0 else None


def _point(p) -> dict[str, Any]:
    rmse_p = float(np.sqrt(np.mean(p.position_m**2)))
    rmse_o = float(np.sqrt(np.mean(p.orientation_deg**2)))
    crb_o = bound_orientation_deg(p.setup, p.bound)
    evaluations = p.result.extras.get("evaluations")
    return {
        "snr_db": p.snr_db,
        "sigma_w": p.setup.problem.sigma_w,
        "trials": len(p.position_m),
        "rmse_position_m": rmse_p,
        "mean_position_m": float(np.mean(p.position_m)),
        "median_position_m": float(np.median(p.position_m)),
        "rmse_orientation_deg": rmse_o,
        "mean_orientation_deg": float(np.mean(p.orientation_deg)),
        "median_orientation_deg": float(np.median(p.orientation_deg)),
        "crb_position_m": _num(p.bound.position_m),
        "crb_orientation_deg": _num(crb_o),
        "ratio_position": _ratio(rmse_p, p.bound.position_m),
        "ratio_orientation": _ratio(rmse_o, crb_o),
        "iterations_mean": float(np.mean(p.result.iterations)),
        "evaluations": None if evaluations is None else int(evaluations[0]),
        "status": status_counts(p.result),
        "wall_s": p.wall_s,
    }


def locate_summary(outcome: LocateOutcome) -> dict[str, Any]:
    """The JSON-ready summary; ``units`` and ``rmse_m`` describe the first SNR point."""
    sc = outcome.scenario
    points = [_point(p) for p in outcome.points]
    summary: dict[str, Any] = {
        "scenario": sc.name,
        "scenario_file": str(sc.source),
        "complete": not outcome.interrupted,
        "command": "locate",
        "seed": outcome.seed,
        "estimator": outcome.estimator,
        "algorithm": outcome.estimator,
        "cooperative": False,
        "engine": "local",
        "trials": outcome.trials,
        "points": points,
        "wall_s": float(sum(p.wall_s for p in outcome.points)),
    }
    if outcome.points:
        first = outcome.points[0]
        summary["unit"] = first.setup.unit
        summary["units"] = [{
            "id": first.setup.unit,
            "true": first.setup.r_true.tolist(),
            "true_axis": first.setup.R_true[:, 2].tolist(),
            "estimate": first.result.x[0, 0].tolist(),
            "estimate_axis": first.result.extras["pointing"][0].tolist(),
            "error_m": float(first.position_m[0]),
            "orientation_error_deg": float(first.orientation_deg[0]),
            "rmse_m": points[0]["rmse_position_m"],
            "crlb_m": points[0]["crb_position_m"],
            "crb_orientation_deg": points[0]["crb_orientation_deg"],
        }]
        summary["rmse_m"] = points[0]["rmse_position_m"]
        summary["crlb_rmse_m"] = points[0]["crb_position_m"]
    else:
        summary["unit"] = None
    return summary
