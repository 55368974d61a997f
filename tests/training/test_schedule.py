"""Learning-rate schedules: which follow the run's length, checked against the rates diffusers' schedules give."""

from __future__ import annotations

import pytest
import torch

from genima.training.schedule import follows_length, lr_schedule


def _rates(schedule: str, max_steps: int, steps: int = 8) -> list[float]:
    optimizer = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=1.0)
    scheduler = lr_schedule(optimizer, schedule, warmup_steps=2, max_steps=max_steps)["lr_scheduler"]["scheduler"]
    rates = []
    for _ in range(steps):
        rates.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        scheduler.step()
    return rates


@pytest.mark.parametrize("schedule", ["constant", "cosine", "linear"])
def test_a_schedule_follows_the_length_exactly_when_its_rates_do(schedule: str) -> None:
    """The first steps of a 10-step and a 20-step run: equal rates under a constant schedule, not under decay."""
    differ = _rates(schedule, 10) != _rates(schedule, 20)
    assert follows_length(schedule) is differ


def test_a_stages_default_schedule_is_constant() -> None:
    assert not follows_length(None)
