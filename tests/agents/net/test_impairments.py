"""Receive-side impairments: seeded, the loss rate as configured, FIFO per sender unless reorder."""

import numpy as np

from agents.net.agent_spec import CommsParams
from agents.net.impairments import Impairments, impairment_rng


def test_impairments_loss_and_duplicate_rates_match_the_config():
    imp = Impairments(CommsParams(loss=0.3, duplicate=0.1), impairment_rng(1, 0))
    fates = [imp.decide("V1", 0.0) for _ in range(20_000)]
    lost = np.mean([f.lost for f in fates])
    dup = np.mean([len(f.delays_s) == 2 for f in fates if not f.lost])
    assert abs(lost - 0.3) < 0.015 and abs(dup - 0.1) < 0.01


def test_impairments_are_reproducible_for_a_seed_and_differ_between_units():
    c = CommsParams(loss=0.5, jitter_ms=5.0)
    a = [Impairments(c, impairment_rng(7, 0)).decide("V1", 0.0) for _ in range(1)]
    runs = [[f.delays_s for f in (Impairments(c, impairment_rng(7, u)).decide("V1", 0.0) for _ in range(50))]
            for u in (0, 0, 1)]
    assert runs[0] == runs[1] and runs[0] != runs[2] and a


def test_impairments_keep_fifo_per_sender_without_reorder():
    imp = Impairments(CommsParams(delay_ms=1.0, jitter_ms=10.0, reorder=False), impairment_rng(3, 0))
    due = [t + imp.decide("V1", t).delays_s[0] for t in np.arange(200) * 1e-3]
    assert np.all(np.diff(due) >= 0)
    imp = Impairments(CommsParams(delay_ms=1.0, jitter_ms=10.0, reorder=True), impairment_rng(3, 0))
    due = [t + imp.decide("V1", t).delays_s[0] for t in np.arange(200) * 1e-3]
    assert np.any(np.diff(due) < 0)
    assert min(due - np.arange(200) * 1e-3) >= 1e-3 - 1e-12
