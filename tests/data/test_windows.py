import numpy as np
import pytest

from genima.data.windows import action_chunk


def _actions(T: int) -> np.ndarray:
    return np.arange(T * 8, dtype=np.float64).reshape(T, 8)


def test_chunk_inside_episode_is_the_next_K_actions():
    a = _actions(30)
    chunk, mask = action_chunk(a, 5, 20)
    np.testing.assert_array_equal(chunk, a[5:25])
    assert mask.dtype == bool and mask.all()


def test_chunk_at_episode_end_repeats_last_action_and_masks_padding():
    a = _actions(10)
    chunk, mask = action_chunk(a, 7, 5)
    assert chunk.shape == (5, 8)
    np.testing.assert_array_equal(chunk[:3], a[7:10])
    np.testing.assert_array_equal(chunk[3:], np.repeat(a[9:10], 2, axis=0))
    np.testing.assert_array_equal(mask, [True, True, True, False, False])


def test_last_step_chunk_has_one_real_action():
    a = _actions(4)
    chunk, mask = action_chunk(a, 3, 20)
    assert mask.sum() == 1 and mask[0]
    assert (chunk == a[3]).all()


def test_every_step_starts_a_window():
    a = _actions(6)
    firsts = [action_chunk(a, t, 3)[0][0] for t in range(6)]
    np.testing.assert_array_equal(np.stack(firsts), a)


@pytest.mark.parametrize("t", [-1, 4])
def test_step_outside_episode_raises(t):
    with pytest.raises(IndexError, match="outside the episode"):
        action_chunk(_actions(4), t, 2)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match=r"\(T, D\)"):
        action_chunk(np.zeros(5), 0, 2)
    with pytest.raises(ValueError, match="K must be"):
        action_chunk(_actions(3), 0, 0)
