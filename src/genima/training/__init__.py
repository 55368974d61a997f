"""Shared training machinery for the diffusion and controller stages (Lightning)."""

from genima.training.callbacks import NonFiniteLossError, guard_loss
from genima.training.checkpointing import last_checkpoint, list_checkpoints, resolve_checkpoint
from genima.training.config import TrackingConfig, TrainerConfig
from genima.training.fit import FitResult, fit
from genima.training.sampling import StepSampler

__all__ = ["FitResult", "NonFiniteLossError", "StepSampler", "TrackingConfig", "TrainerConfig", "fit",
           "guard_loss", "last_checkpoint", "list_checkpoints", "resolve_checkpoint"]
