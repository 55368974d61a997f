from __future__ import annotations

import numpy as np
import pytest

from genima.constants import VIEW_ORDER
from genima.targets.tiling import TilingError, resize_views, tile, untile


def views(s: int = 8) -> np.ndarray:
    g = np.random.default_rng(0)
    return g.integers(0, 256, size=(len(VIEW_ORDER), s, s, 3), dtype=np.uint8)


def test_round_trip_is_exact():
    v = views()
    np.testing.assert_array_equal(untile(tile(v)), v)
    img = np.random.default_rng(1).integers(0, 256, size=(16, 16, 3), dtype=np.uint8)
    np.testing.assert_array_equal(tile(untile(img)), img)


def test_grid_positions_follow_the_contract():
    v = np.stack([np.full((4, 4, 3), i, np.uint8) for i in range(4)])  # view i filled with value i
    t = tile(v)
    assert t.shape == (8, 8, 3)
    where = {"wrist": t[0, 0, 0], "front": t[0, 7, 0], "right_shoulder": t[7, 0, 0], "left_shoulder": t[7, 7, 0]}
    assert where == {name: VIEW_ORDER.index(name) for name in VIEW_ORDER}


def test_wrong_order_or_shape_is_refused():
    with pytest.raises(TilingError, match="view order"):
        tile(views(), view_order=("front", "wrist", "right_shoulder", "left_shoulder"))
    with pytest.raises(TilingError, match="view order"):
        untile(tile(views()), view_order=list(reversed(VIEW_ORDER)))
    with pytest.raises(TilingError):
        tile(views()[:3])
    with pytest.raises(TilingError):
        untile(np.zeros((7, 8, 3), np.uint8))


def test_resize_views():
    v = views(16)
    out = resize_views(v, 8)
    assert out.shape == (4, 8, 8, 3) and out.dtype == np.uint8
    # Area-like averaging: a constant image stays constant; a 2x2 block average is close.
    const = np.full((2, 4, 16, 16, 3), 77, np.uint8)
    assert (resize_views(const, 8) == 77).all()
    ramp = np.broadcast_to(np.arange(0, 256, 16, dtype=np.uint8)[None, :, None], (16, 16, 3))
    small = resize_views(np.ascontiguousarray(ramp[None]), 8)[0].astype(float)
    np.testing.assert_allclose(small, ramp.reshape(8, 2, 8, 2, 3).mean((1, 3)), atol=9)  # smooth stays smooth
    same = resize_views(v, 16)
    np.testing.assert_array_equal(same, v)
    assert same is not v
