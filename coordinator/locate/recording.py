"""The rerun recording of one ``vlpnet locate`` point: the anchors, the truth, the iterates of the
first trial and, for the particle searches, its particles, on the ``iteration`` timeline.

Written through its own ``rr.RecordingStream`` with a file sink only, like
``coordinator.run.recording``. Layout: static ``world/anchors`` (+ ``/normals``), ``world/room``,
``world/truth`` with ``world/truth/axis`` (the receiver normal R n0); per iteration k
``world/estimate`` (+ ``/axis``), ``world/particles`` (if any), ``metrics/error/position``
(m) and ``metrics/error/orientation`` (deg).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from coordinator.run.recording import log_points_with_normals

__all__ = ["write_locate_recording"]

_TIMELINE = "iteration"
_AXIS_M = 0.4


def write_locate_recording(path: str | Path, point, *, title: str = "") -> Path:
    """Write the recording of trial 0 of a ``LocatePoint`` to ``path``; returns the path."""
    from coordinator.locate.study import pose_errors

    setup, res = point.setup, point.result
    model = setup.problem.model
    path = Path(path)
    blueprint = rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name=title or "world"),
        rrb.Vertical(rrb.TimeSeriesView(origin="metrics/error/position", name="position error (m)"),
                     rrb.TimeSeriesView(origin="metrics/error/orientation", name="orientation error (deg)")),
        column_shares=[2, 1]), rrb.TimePanel(timeline=_TIMELINE), collapse_panels=True)
    stream = rr.RecordingStream("vlpnet")
    stream.save(path, default_blueprint=blueprint)
    try:
        if title:
            stream.send_recording_name(title)
        log_points_with_normals(stream, "world/anchors", model.led_position, model.led_normal,
                                 [f"L{i + 1}" for i in range(model.n_leds)], (255, 200, 0), 0.3)
        stream.log("world/room", rr.Boxes3D(mins=[0, 0, 0], sizes=setup.problem.room, colors=(128, 128, 128)),
                   static=True)
        stream.log("world/truth", rr.Points3D([setup.r_true], labels=[setup.unit], colors=(0, 200, 0), radii=0.06),
                   static=True)
        stream.log("world/truth/axis", rr.Arrows3D(origins=[setup.r_true], vectors=[_AXIS_M * setup.R_true[:, 2]],
                                                   colors=(0, 200, 0)), static=True)
        if res.history is None:
            return path
        r_hist = res.history[:, 0, 0]  # (iterations+1, 3), trial 0
        R_hist = res.extras.get("rotation_history")
        axes = R_hist[:, 0, :, 2] if R_hist is not None else np.tile(res.extras["pointing"][0], (len(r_hist), 1))
        ks = rr.TimeColumn(_TIMELINE, sequence=np.arange(len(r_hist)))
        stream.send_columns("world/estimate", indexes=[ks], columns=rr.Points3D.columns(positions=r_hist))
        stream.send_columns("world/estimate/axis", indexes=[ks],
                            columns=rr.Arrows3D.columns(origins=r_hist, vectors=_AXIS_M * axes))
        if "particles" in res.extras:
            cloud = res.extras["particles"][:, 0]  # (iterations+1, particles, 3)
            stream.send_columns("world/particles", indexes=[ks],
                                columns=rr.Points3D.columns(positions=cloud.reshape(-1, 3)).partition(
                                    [cloud.shape[1]] * len(cloud)))
        rotations = R_hist[:, 0] if R_hist is not None else np.tile(res.extras["rotation"][0], (len(r_hist), 1, 1))
        pos, ori = pose_errors(setup, r_hist, rotations, axes)
        stream.send_columns("metrics/error/position", indexes=[ks], columns=rr.Scalars.columns(scalars=pos))
        stream.send_columns("metrics/error/orientation", indexes=[ks], columns=rr.Scalars.columns(scalars=ori))
        stream.flush()
    finally:
        stream.disconnect()
    return path
