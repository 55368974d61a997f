"""Atomic checkpoints: a crash while saving leaves the previous checkpoint usable.

Checkpoints live in ``out_dir/checkpoints/``: ``step-000100.ckpt`` ... and ``last.ckpt``. A LightningModule
may define ``save_artifacts(directory: Path)`` (e.g. diffusers ``save_pretrained`` folders for inference);
it is called for every checkpoint and written atomically to the folder of the same name without ``.ckpt``.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import torch
from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO
from lightning.pytorch.callbacks import ModelCheckpoint

from genima.fileio import atomic_path

CHECKPOINT_DIR = "checkpoints"
LAST = "last"


class AtomicCheckpointIO(TorchCheckpointIO):
    """``torch.save`` to a temporary file in the same folder, then rename over the target."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: Any, storage_options: Any | None = None) -> None:
        with atomic_path(path) as tmp:
            torch.save(checkpoint, tmp)

    def load_checkpoint(self, path: Any, map_location: Any = None, weights_only: bool | None = None) -> dict[str, Any]:
        # Our checkpoints hold RNG states and configs besides tensors, so they need full unpickling: load only
        # checkpoints you trust (ones this package wrote).
        return torch.load(path, map_location=map_location or "cpu", weights_only=False)


class ArtifactCheckpoint(ModelCheckpoint):
    """ModelCheckpoint that also writes the module's inference artifacts beside each checkpoint, keeps the
    newest ``keep_last`` periodic checkpoints, and always writes the final step."""

    def __init__(self, *args: Any, keep_last: int = 3, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.keep_last = keep_last

    def _save_checkpoint(self, trainer: Any, filepath: str) -> None:
        super()._save_checkpoint(trainer, filepath)
        module = trainer.lightning_module
        if trainer.is_global_zero and hasattr(module, "save_artifacts"):
            with atomic_path(Path(filepath).with_suffix("")) as tmp:
                tmp.mkdir()
                module.save_artifacts(tmp)
        if trainer.is_global_zero and Path(filepath).name.startswith("step-"):
            for old in sorted(Path(filepath).parent.glob("step-*.ckpt"))[: -self.keep_last]:
                self._remove_checkpoint(trainer, str(old))

    def on_train_end(self, trainer: Any, pl_module: Any) -> None:
        """Save the final step even when it is not a multiple of ``every_n_train_steps``."""
        path = Path(self.dirpath) / f"step-{trainer.global_step:06d}.ckpt"
        if trainer.global_step > 0 and not path.exists():
            self._save_checkpoint(trainer, str(path))
            self._save_last_checkpoint(trainer, self._monitor_candidates(trainer))
        super().on_train_end(trainer, pl_module)

    def _remove_checkpoint(self, trainer: Any, filepath: str) -> None:
        if Path(filepath).exists():
            super()._remove_checkpoint(trainer, filepath)
        artifacts = Path(filepath).with_suffix("")
        if trainer.is_global_zero and artifacts.is_dir():
            shutil.rmtree(artifacts, ignore_errors=True)


def checkpoint_dir(out_dir: str | Path) -> Path:
    return Path(out_dir) / CHECKPOINT_DIR


def list_checkpoints(out_dir: str | Path) -> list[Path]:
    """Periodic checkpoints, oldest first (``last.ckpt`` excluded)."""
    return sorted(checkpoint_dir(out_dir).glob("step-*.ckpt"))


def last_checkpoint(out_dir: str | Path) -> Path | None:
    path = checkpoint_dir(out_dir) / f"{LAST}.ckpt"
    return path if path.is_file() else None


def resolve_checkpoint(path: str | Path, what: str = "checkpoint") -> Path:
    """A checkpoint file from a file path or a training ``out_dir`` (its ``last.ckpt``), naming what is missing."""
    p = Path(path)
    if p.is_file():
        return p
    if p.is_dir():
        last = last_checkpoint(p)
        if last is not None:
            return last
        raise FileNotFoundError(f"{what}: no {CHECKPOINT_DIR}/{LAST}.ckpt in {p}")
    raise FileNotFoundError(f"{what}: {p} does not exist")
