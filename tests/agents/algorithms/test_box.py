import numpy as np
import pytest

from agents.algorithms.box import box_bounds, in_box
from agents.algorithms.grid_start import room_grid


def test_a_room_is_the_box_from_the_origin_and_a_pair_is_lo_hi():
    lo, hi = box_bounds(np.array([10.0, 5.0]))
    assert lo.tolist() == [0.0, 0.0] and hi.tolist() == [10.0, 5.0]
    lo, hi = box_bounds(np.array([[-1.0, -2.0], [3.0, 4.0]]))
    assert lo.tolist() == [-1.0, -2.0] and hi.tolist() == [3.0, 4.0]


def test_in_box_includes_the_bounds_and_infinite_bounds_admit_everything():
    z = np.array([[0.0, 5.0], [10.0, 5.01], [-0.01, 1.0]])
    assert in_box(z, np.array([10.0, 5.0])).tolist() == [True, False, False]
    assert in_box(z * 1e6, np.array([[-np.inf, -np.inf], [np.inf, np.inf]])).all()


def test_a_box_of_another_shape_is_an_error():
    with pytest.raises(ValueError, match="room must be"):
        box_bounds(np.zeros((3, 2)))


def test_a_grid_over_a_lo_hi_box_is_offset_and_needs_finite_bounds():
    grid = room_grid(np.array([[-2.0, 1.0], [2.0, 2.0]]), 1.0)
    assert grid.min(axis=0).tolist() == [-1.5, 1.5] and len(grid) == 4
    with pytest.raises(ValueError, match="finite"):
        room_grid(np.array([[-np.inf, 0.0], [np.inf, 1.0]]), 1.0)
