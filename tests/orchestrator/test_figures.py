"""Long lines are thinned for drawing without losing what a figure shows."""

import numpy as np

from orchestrator.report.figure_drawing import BUCKETS, envelope


def test_the_envelope_keeps_every_bucket_extreme_the_ends_and_non_finite_samples():
    rng = np.random.default_rng(1)
    y = rng.normal(size=20_003)
    y[[17, 12_345]] = [50.0, -60.0]  # spikes
    y[777] = np.nan
    idx = envelope(y)
    assert len(idx) <= 4 * BUCKETS + 4 and np.all(np.diff(idx) > 0)
    assert {0, len(y) - 1, 17, 12_345, 777} <= set(idx.tolist())
    size = len(y) // BUCKETS
    for b in range(BUCKETS):
        part = np.nan_to_num(y[b * size : (b + 1) * size])
        assert b * size + np.argmax(part) in idx and b * size + np.argmin(part) in idx
