"""Items spread evenly over a sequence: the reproducible subsets that validation and open-loop scoring use."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

import numpy as np

T = TypeVar("T")


def spread(items: Sequence[T], n: int) -> list[T]:
    """``n`` items spread evenly over ``items``, the first and the last included; all of them when ``n`` is at
    least their number."""
    if n >= len(items):
        return list(items)
    return [items[i] for i in np.linspace(0, len(items) - 1, n).round().astype(int)]
