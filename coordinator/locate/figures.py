"""PNG figures of ``vlpnet locate``: error against SNR beside the CRB, and error against iteration."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["write_snr_figure", "write_convergence_figure"]


def write_snr_figure(outcome, path: str | Path) -> Path:
    """Position and orientation RMSE against SNR (dB) with the CRB (Shen 2020 Fig. 9, Zhou 2018 Fig. 8)."""
    from coordinator.locate.study import bound_orientation_deg

    pts = [p for p in outcome.points if p.snr_db is not None]
    snr = [p.snr_db for p in pts]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    series = (("position (m)", [np.sqrt(np.mean(p.position_m**2)) for p in pts], [p.bound.position_m for p in pts]),
              ("orientation (deg)", [np.sqrt(np.mean(p.orientation_deg**2)) for p in pts],
               [bound_orientation_deg(p.setup, p.bound) for p in pts]))
    for ax, (label, rmse, crb) in zip(axes, series):
        ax.semilogy(snr, rmse, "o-", label=f"{outcome.estimator} RMSE")
        ax.semilogy(snr, crb, "k--", label="CRB")
        ax.set_xlabel("SNR (dB)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle(f"{outcome.scenario.name}: {outcome.estimator}, {outcome.trials} trials per point")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def write_convergence_figure(curves: dict[str, tuple[np.ndarray, np.ndarray]], bound: tuple[float, float],
                             path: str | Path, title: str = "") -> Path:
    """RMSE against iteration per estimator (Shen 2020 Fig. 6, Zhou 2018 Figs. 4-5).

    curves : name -> (position RMSE (iterations+1,) m, orientation RMSE (iterations+1,) deg);
    bound : (position m, orientation deg), drawn as horizontal lines.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for k, (ax, label) in enumerate(zip(axes, ("position RMSE (m)", "orientation RMSE (deg)"))):
        for name, values in curves.items():
            ax.semilogy(np.arange(len(values[k])), values[k], label=name)
        ax.axhline(bound[k], color="k", ls="--", label="CRB")
        ax.set_xlabel("iteration")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
