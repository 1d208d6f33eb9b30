"""The rerun recording of a vehicular playback, through its own ``rr.RecordingStream``.

Layout, on the ``epoch`` sequence and ``time`` (s) timelines:
- static ``world/anchors``: street and traffic lights;
- ``world/vehicles``: the vehicle boxes (centre at half height, yawed), labelled by id;
- ``world/leds``: the vehicles' lamps; ``world/links``: the live links as line strips, emitter -> PD;
- ``world/trails/true`` and ``world/trails/<mode>``: the last ``trail_epochs`` true and estimated
  positions of every vehicle on the road; ``world/estimates/<mode>``: the current estimates;
- ``metrics/error/<mode>/<vehicle>``: the error time series, epochs with a fix only;
  ``metrics/median/<mode>``: the median over the vehicles.
The file sink only: nothing listens on a socket.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from coordinator.playback.loop import Playback

__all__ = ["write_playback_recording"]

_BOX_COLOR = (90, 90, 220)
_TRUE_COLOR = (0, 200, 0)
_MODE_COLOR = {True: (30, 120, 255), False: (255, 140, 0)}
_LINK_COLOR = (255, 230, 80, 120)
_LED_COLOR = (255, 60, 60)
_ANCHOR_COLOR = (255, 200, 0)


def _mode(cooperative: bool) -> str:
    return "coop" if cooperative else "noncoop"


def _strips(xy: np.ndarray, z: float) -> list[np.ndarray]:
    """Trails (vehicles, epochs, 2) -> one 3-D strip per vehicle with >= 2 finite points."""
    out = []
    for path in xy:
        path = path[np.all(np.isfinite(path), axis=-1)]
        if len(path) >= 2:
            out.append(np.column_stack([path, np.full(len(path), z)]))
    return out


def write_playback_recording(pb: Playback, path: str | Path, *, trail_epochs: int = 20) -> Path:
    """Write the recording of the epochs played so far and return its path."""
    path = Path(path)
    tr, fleet, n = pb.trajectories, pb.fleet, pb.epochs_done
    stream = rr.RecordingStream("vlpnet-play")
    stream.save(path, default_blueprint=rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name=pb.scenario.name),
        rrb.TimeSeriesView(origin="metrics", name="error (m)"), column_shares=[2, 1]), collapse_panels=True))
    try:
        a = fleet.anchors
        stream.log("world/anchors", rr.Points3D(a.position, colors=_ANCHOR_COLOR, radii=0.3, labels=list(a.ids)),
                   static=True)
        half = fleet.half_size
        for k in range(n):
            stream.set_time("epoch", sequence=k)
            stream.set_time("time", duration=float(tr.times_s[k]))
            on = np.flatnonzero(tr.present[k])
            yaw = tr.yaw_rad[k, on]
            quat = np.column_stack([np.zeros((len(on), 2)), np.sin(yaw / 2), np.cos(yaw / 2)])  # xyzw about z
            centre = np.column_stack([tr.centre_xy[k, on], half[on, 2]])
            stream.log("world/vehicles", rr.Boxes3D(centers=centre, half_sizes=half[on], quaternions=quat,
                                                    colors=_BOX_COLOR, labels=[tr.vehicle_ids[j] for j in on]))
            net = fleet.network(tr.yaw_rad[k], [], [])
            x = fleet.positions(np.nan_to_num(tr.centre_xy[k]))
            leds = net.emitter_positions(x)[fleet.n_anchors:]
            stream.log("world/leds", rr.Points3D(leds[tr.present[k][fleet.led_unit]], colors=_LED_COLOR, radii=0.12))
            stream.log("world/links", rr.LineStrips3D(pb.link_segments[k], colors=_LINK_COLOR, radii=0.03))
            lo = max(0, k - trail_epochs + 1)
            stream.log("world/trails/true", rr.LineStrips3D(
                _strips(np.swapaxes(tr.centre_xy[lo:k + 1, on], 0, 1), 0.05), colors=_TRUE_COLOR, radii=0.06))
            for track in pb.tracks:
                m = _mode(track.cooperative)
                stream.log(f"world/trails/{m}", rr.LineStrips3D(
                    _strips(np.swapaxes(track.estimate[lo:k + 1, on], 0, 1), 0.1), colors=_MODE_COLOR[track.cooperative],
                    radii=0.05))
                est = track.estimate[k, on]
                ok = np.all(np.isfinite(est), axis=-1)
                stream.log(f"world/estimates/{m}", rr.Points3D(np.column_stack([est[ok], np.full(ok.sum(), 0.1)]),
                                                               colors=_MODE_COLOR[track.cooperative], radii=0.25))
        times = np.arange(n)
        for track in pb.tracks:
            m = _mode(track.cooperative)
            err = pb.errors(track)[:n]
            some = np.any(np.isfinite(err), axis=1)
            if some.any():
                stream.send_columns(f"metrics/median/{m}", indexes=[rr.TimeColumn("epoch", sequence=times[some])],
                                    columns=rr.Scalars.columns(scalars=np.nanmedian(err[some], axis=1)))
            for j, vid in enumerate(tr.vehicle_ids):
                ok = np.isfinite(err[:, j])
                if ok.any():
                    stream.send_columns(f"metrics/error/{m}/{vid}", indexes=[rr.TimeColumn("epoch", sequence=times[ok])],
                                        columns=rr.Scalars.columns(scalars=err[ok, j]))
        stream.flush()
    finally:
        stream.disconnect()
    return path
