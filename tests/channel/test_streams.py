"""The table of random streams: one key per stream, apart from the medium's link streams."""

import numpy as np
from numpy.testing import assert_array_equal

from channel.streams import LOCATE_ESTIMATOR, RECEIVE_IMPAIRMENTS, SLOTS, stream


def test_stream_is_the_seed_sequence_of_its_key():
    want = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(2**31, 3))).random(5)
    assert_array_equal(stream(7, 2**31, 3).random(5), want)


def test_stream_differs_between_keys_and_seeds():
    a, b, c = stream(1, 2**30, 0).random(4), stream(1, 2**30, 1).random(4), stream(2, 2**30, 0).random(4)
    assert not np.allclose(a, b) and not np.allclose(a, c)


def test_slots_lie_above_every_link_index():
    # link streams are (epoch, pd, emitter) with indices far below 2**30
    assert min(SLOTS.values()) >= 2**30


def test_slots_are_distinct_but_for_the_documented_pair():
    by_value: dict[int, set[str]] = {}
    for name, value in SLOTS.items():
        by_value.setdefault(value, set()).add(name)
    shared = [names for names in by_value.values() if len(names) > 1]
    assert shared == [{"RECEIVE_IMPAIRMENTS", "LOCATE_ESTIMATOR"}]
    assert RECEIVE_IMPAIRMENTS == LOCATE_ESTIMATOR
