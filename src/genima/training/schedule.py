"""Learning-rate schedules of both training stages: diffusers' schedules, stepped every optimizer step."""

from __future__ import annotations

from typing import Any

import torch

#: Schedules whose rate at a step does not depend on ``max_steps`` (None: a stage's default, constant). Under any
#: other (cosine, linear ...) the rate at every step follows the run's length.
LENGTH_FREE_SCHEDULES = (None, "constant", "constant_with_warmup")


def follows_length(schedule: str | None) -> bool:
    """Whether ``schedule``'s rate at a step depends on ``max_steps``: a run of it trained longer is another
    run, not the shorter one continued."""
    return schedule not in LENGTH_FREE_SCHEDULES


def lr_schedule(optimizer: torch.optim.Optimizer, schedule: str, warmup_steps: int,
                max_steps: int) -> dict[str, Any]:
    """What ``configure_optimizers`` returns: ``optimizer`` with ``schedule`` ("constant" = constant after a
    linear warm-up, "cosine", or any other name diffusers' ``get_scheduler`` knows) over ``max_steps``."""
    from diffusers.optimization import get_scheduler

    name = "constant_with_warmup" if schedule == "constant" else schedule
    scheduler = get_scheduler(name, optimizer, num_warmup_steps=warmup_steps,
                              num_training_steps=max(int(max_steps), 1))
    return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
