"""Action chunks over a sliding window: the ONE place where chunks t..t+K-1 are built.

Paper appendix ("Our modifications to ACT", sliding window sampling): every step of every episode starts a
chunk, so each epoch covers all data. The official code cut non-overlapping chunks through an environment
wrapper and crashed at episode ends (official-implementation-notes.md); here a chunk that runs past the end
is padded by repeating the last action and a mask says which entries are real.
"""

from __future__ import annotations

import numpy as np


def action_chunk(actions: np.ndarray, t: int, K: int) -> tuple[np.ndarray, np.ndarray]:
    """The actions of steps t..t+K-1 of one episode, and which of them exist.

    Args:
        actions: (T, D) actions of the episode (D = 8: 7 joint positions + gripper open).
        t: first step, 0 <= t < T.
        K: chunk length, >= 1.

    Returns:
        chunk (K, D) with the dtype of ``actions``: rows past the episode end repeat the last action;
        mask (K,) bool: True where the row is a real action of the episode.
    """
    actions = np.asarray(actions)
    if actions.ndim != 2:
        raise ValueError(f"actions must be (T, D), got shape {actions.shape}")
    T = actions.shape[0]
    if K < 1:
        raise ValueError(f"chunk length K must be >= 1, got {K}")
    if not 0 <= t < T:
        raise IndexError(f"step {t} outside the episode of {T} steps")
    idx = np.arange(t, t + K)
    mask = idx < T
    chunk = actions[np.minimum(idx, T - 1)]
    return chunk, mask
