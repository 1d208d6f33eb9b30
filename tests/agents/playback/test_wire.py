"""Playback wire messages: round trips, and every malformed payload is a WireError."""

import msgpack
import numpy as np
import pytest

from agents.playback.wire import HEARD_FIELDS, decode_play, decode_track, encode_play, encode_track
from agents.net.wire import WireError


def _play(**over):
    args = dict(unit="v3", epoch=7, dt_s=0.1, speed_mps=25.0, heading_rad=0.01, rss=np.array([1e-6, 2e-7]),
                sigma=np.array([1e-8, 1e-8]),
                tx=np.array([-1, 4]), pd=np.full((2, 7), 0.5), em=np.full((2, 8), 0.25))
    args.update(over)
    return encode_play(**args)


def test_play_round_trip_is_exact():
    m = decode_play(_play(), unit="v3", n_vehicles=5)
    assert m["epoch"] == 7 and m["tx"].tolist() == [-1, 4] and m["pd"].shape == (2, 7) and m["em"].shape == (2, 8)
    np.testing.assert_array_equal(m["rss"], [1e-6, 2e-7])
    np.testing.assert_array_equal(m["sigma"], [1e-8, 1e-8])


@pytest.mark.parametrize("payload, n_vehicles", [
    (_play(), 4),  # tx 4 is not a vehicle of a 4-vehicle run
    (_play(rss=np.array([np.nan, 1.0])), 5),
    (_play(pd=np.full((1, 7), 0.5)), 5),  # one PD row for two links
    (_play(em=np.zeros((2, 8))), 5),  # zero power
    (_play(dt_s=-0.1), 5),
    (_play(sigma=np.array([1e-8, 0.0])), 5),  # a zero noise std
    (_play(sigma=np.array([1e-8])), 5),  # one sigma for two links
    (_play(unit="v2"), 5),  # another vehicle's input
    (b"\x81\xa1v\x01", 5),
    (b"not msgpack at all", 5),
])
def test_play_malformed_is_rejected(payload, n_vehicles):
    with pytest.raises(WireError):
        decode_play(payload, unit="v3", n_vehicles=n_vehicles)


def test_track_round_trip_with_history_and_nil():
    hist = [None, np.array([1.0, 2.0]), np.array([1.5, 2.5])]
    m = decode_track(encode_track("v1", 3, 2, hist[-1], True, hist), sender="v1")
    assert m["final"] and m["iter"] == 2 and m["history"][0] is None
    np.testing.assert_array_equal(m["history"][2], m["x"])
    assert decode_track(encode_track("v1", 3, 0, None, True), sender="v1")["x"] is None


def _heard(**over):
    link = np.concatenate([[4.0], np.full(7, 0.5), np.full(8, 0.25), [1e-6, 1e-8]])
    for i, v in over.items():
        link[int(i[1:])] = v
    return link[None, :]


def test_track_carries_the_heard_links_exactly():
    heard = np.vstack([_heard(), _heard(f0=2.0)])
    m = decode_track(encode_track("v1", 3, 0, np.array([1.0, 2.0]), False, heard=heard), sender="v1")
    np.testing.assert_array_equal(m["heard"], heard)
    assert decode_track(encode_track("v1", 3, 0, None, False, heard=np.zeros((0, HEARD_FIELDS))),
                        sender="v1")["heard"].shape == (0, HEARD_FIELDS)
    assert decode_track(encode_track("v1", 3, 1, None, False), sender="v1")["heard"] is None  # iterates after x^(0)


@pytest.mark.parametrize("payload", [
    encode_track("v1", 3, 1, np.array([1.0, 2.0]), False, [np.array([1.0, 2.0])]),  # history too short
    encode_track("v1", 3, 0, np.array([1.0, 2.0]), False, [np.array([9.0, 2.0])]),  # last is not x
    encode_track("v1", 3, 0, np.array([np.inf, 2.0]), False),
    encode_track("v2", 3, 0, None, False),  # names another sender
    msgpack.packb({"v": 1, "unit": "v1", "epoch": 3, "iter": 0, "x": [1.0], "final": False}),
    msgpack.packb({"v": 1, "unit": "v1", "epoch": 3, "iter": 0, "x": None, "final": "yes", "heard": []}),
    msgpack.packb({"v": 1, "unit": "v1", "epoch": 3, "iter": 0, "x": None, "final": False, "heard": [1.0] * 17}),
    encode_track("v1", 3, 0, None, False, heard=_heard(f0=1.5)),  # not a vehicle index
    encode_track("v1", 3, 0, None, False, heard=_heard(f0=-1.0)),
    encode_track("v1", 3, 0, None, False, heard=_heard(f17=0.0)),  # zero sigma
    encode_track("v1", 3, 0, None, False, heard=_heard(f14=0.0)),  # zero power
    encode_track("v1", 3, 0, None, False, heard=_heard(f16=np.nan)),
])
def test_track_malformed_is_rejected(payload):
    with pytest.raises(WireError):
        decode_track(payload, sender="v1")
