import numpy as np
import pytest

from channel.vehicular.blocking import segments_hit_boxes


def test_segments_hit_boxes_through_centre_and_beside():
    start = np.array([[-5.0, 0.0, 0.5], [-5.0, 3.0, 0.5], [-5.0, 0.0, 3.0]])
    end = np.array([[5.0, 0.0, 0.5], [5.0, 3.0, 0.5], [5.0, 0.0, 3.0]])
    hit = segments_hit_boxes(start, end, [[0.0, 0.0, 0.75]], [[2.25, 0.9, 0.75]], np.array([0.0]))
    assert hit[:, 0].tolist() == [True, False, False]  # through, beside, above


def test_segments_hit_boxes_respects_segment_ends():
    # the segment stops before the box: no hit; a segment starting on the face: open box, no hit
    hit = segments_hit_boxes([[-5.0, 0.0, 0.5], [2.25, 0.0, 0.5]], [[-3.0, 0.0, 0.5], [6.0, 0.0, 0.5]],
                             [[0.0, 0.0, 0.75]], [[2.25, 0.9, 0.75]], np.array([0.0]))
    assert not hit.any()


def test_segments_hit_boxes_follows_yaw():
    # a long thin box along y (yaw 90 deg) blocks a segment at x = 0 parallel to y only when turned
    start, end = [[1.5, -5.0, 0.5]], [[1.5, 5.0, 0.5]]
    half = [[2.0, 0.2, 1.0]]
    assert not segments_hit_boxes(start, end, [[0.0, 0.0, 1.0]], half, np.array([np.pi / 2]))[0, 0]
    assert segments_hit_boxes(start, end, [[0.0, 0.0, 1.0]], half, np.array([0.0]))[0, 0]


def test_segments_hit_boxes_matches_dense_sampling(rng):
    start, end = rng.uniform(-4, 4, (300, 3)), rng.uniform(-4, 4, (300, 3))
    centre, half = rng.uniform(-2, 2, (7, 3)), rng.uniform(0.3, 1.5, (7, 3))
    yaw = rng.uniform(-np.pi, np.pi, 7)
    hit = segments_hit_boxes(start, end, centre, half, yaw)
    t = np.linspace(0, 1, 4001)[:, None, None]
    pts = start[None] + t * (end - start)[None]  # (t, seg, 3)
    rel = pts[:, :, None, :] - centre[None, None]
    c, s = np.cos(yaw), np.sin(yaw)
    loc = np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1], rel[..., 2]], -1)
    sampled = np.all(np.abs(loc) < half, axis=-1).any(axis=0)
    # sampling can miss a grazing cut but never invents one
    assert np.all(hit[sampled])
    assert np.mean(hit != sampled) < 0.01


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_segments_hit_boxes_axis_parallel_segments(axis):
    start, end = np.zeros((1, 3)), np.zeros((1, 3))
    start[0, axis], end[0, axis] = -3.0, 3.0
    assert segments_hit_boxes(start, end, [[0.0, 0.0, 0.0]], [[1.0, 1.0, 1.0]], np.array([0.3]))[0, 0]
    start[0, (axis + 1) % 3] = end[0, (axis + 1) % 3] = 2.0
    assert not segments_hit_boxes(start, end, [[0.0, 0.0, 0.0]], [[1.0, 1.0, 1.0]], np.array([0.0]))[0, 0]
