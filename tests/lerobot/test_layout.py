"""LeRobot's statistics: per element for vectors, per channel in [0, 1] for images, and the dataset's pooled
from its episodes' as if computed over all frames at once."""

from __future__ import annotations

import numpy as np

from genima.lerobot.layout import pool, stats


def test_image_stats_are_per_channel_in_unit_range() -> None:
    images = np.zeros((3, 4, 4, 3), np.uint8)
    images[..., 0], images[..., 2] = 255, 51
    s = stats(images, image=True)
    assert s["mean"].shape == (3, 1, 1)
    assert np.allclose(s["mean"].ravel(), [1.0, 0.0, 0.2]) and np.allclose(s["std"].ravel(), 0.0)
    assert s["count"].tolist() == [3]


def test_pooled_stats_equal_those_of_all_frames_at_once() -> None:
    rng = np.random.default_rng(0)
    episodes = [rng.normal(loc=i, size=(n, 4, 2)) for i, n in enumerate((5, 9, 2))]
    pooled, direct = pool([stats(e) for e in episodes]), stats(np.concatenate(episodes))
    for name in ("min", "max", "mean", "std", "count"):
        assert np.allclose(pooled[name], direct[name]), name
    assert pooled["mean"].shape == (8,)
    assert np.all(pooled["q01"] <= pooled["q50"]) and np.all(pooled["q50"] <= pooled["q99"])
