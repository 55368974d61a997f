from __future__ import annotations

import pytest

from genima.errors import GenimaError
from genima.targets.prompt import make_prompt


def test_prompt_contains_the_goal_and_is_stable():
    p = make_prompt("open_drawer", "open the  top drawer")
    assert "open the top drawer" in p
    assert p == make_prompt("open_drawer", "open the top drawer")
    assert make_prompt("open_drawer", "open the bottom drawer") != p


def test_empty_goal_is_refused():
    with pytest.raises(GenimaError, match="goal"):
        make_prompt("open_drawer", "  ")
