"""Items spread evenly over a sequence."""

from __future__ import annotations

from genima.data.spread import spread


def test_spread_keeps_both_ends_and_everything_when_asked_for_more() -> None:
    items = list("abcdefghij")
    assert spread(items, 3) == ["a", "e", "j"]  # indices 0, 4.5 -> 4 (round half to even), 9
    assert spread(items, 2) == ["a", "j"]
    assert spread(items, 10) == items and spread(items, 50) == items
    assert spread((), 4) == []
