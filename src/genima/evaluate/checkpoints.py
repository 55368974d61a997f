"""Which checkpoints an evaluation uses: the latest one, or the paper's protocol of the last three.

Paper §3: "We report average success rates on 50 evaluation episodes across the last three epoch
checkpoints" (50 x 3 = 150 episodes per task). ``eval.checkpoints=3`` evaluates the newest three periodic
checkpoints of each training ``out_dir`` on the same evaluation seeds and averages them; the Genima agent
pairs the i-th newest diffusion checkpoint with the i-th newest controller checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from genima.agents.base import AgentError
from genima.training.checkpoint_files import last_checkpoint, list_checkpoints


class MissingCheckpoint(AgentError, FileNotFoundError):
    """A checkpoint path that does not exist or holds no checkpoint; the message names the path."""


@dataclass(frozen=True)
class CheckpointSet:
    """The checkpoints one evaluated agent instance loads; ``name`` labels its episodes."""

    name: str
    diffusion: str = ""
    controller: str = ""

    def describe(self) -> dict[str, str]:
        return {k: v for k, v in (("diffusion", self.diffusion), ("controller", self.controller)) if v}

    def identity(self) -> dict[str, str]:
        """The SHA-256 of each model's weights folder: new weights at the same path are another run."""
        from genima.control.policy import locate
        from genima.diffusion.agent import find_checkpoint
        from genima.fileio import content_digest

        found = {"diffusion": find_checkpoint(self.diffusion) if self.diffusion else None,
                 "controller": locate(self.controller) if self.controller else None}
        return {k: content_digest(v) for k, v in found.items() if v is not None}


def newest(path: str | Path, n: int, what: str) -> list[Path]:
    """The newest ``n`` checkpoint files of a training ``out_dir`` (oldest first), or ``[path]`` for a file.

    A folder with fewer periodic checkpoints than ``n`` is refused (the average would silently cover
    fewer checkpoints than asked for).
    """
    p = Path(path)
    if p.is_file():
        if n != 1:
            raise MissingCheckpoint(f"{what}: {p} is one checkpoint file but checkpoints={n} were asked for; "
                                    "give the training out_dir instead")
        return [p]
    if not p.exists():
        raise MissingCheckpoint(f"{what}: {p} does not exist (train it first, or set the checkpoint path)")
    if not (p / "checkpoints").is_dir() and any(p.glob("*.json")):
        # An inference folder (a diffusion agent's artifacts beside its .ckpt), not a training out_dir.
        if n != 1:
            raise MissingCheckpoint(f"{what}: {p} is one checkpoint folder but checkpoints={n} were asked for; "
                                    "give the training out_dir instead")
        return [p]
    found = list_checkpoints(p)
    if n == 1 and not found:
        last = last_checkpoint(p)
        found = [last] if last is not None else []
    if not found:
        raise MissingCheckpoint(f"{what}: no checkpoint (checkpoints/step-*.ckpt or last.ckpt) in {p}")
    if len(found) < n:
        raise MissingCheckpoint(f"{what}: {p} holds {len(found)} checkpoint(s) but checkpoints={n} were asked "
                                f"for: {[f.name for f in found]}")
    return found[-n:]


def checkpoint_sets(diffusion: str | Path | None, controller: str | Path | None, n: int) -> list[CheckpointSet]:
    """Pair the newest ``n`` checkpoints of each model the agent needs (``None``: the agent needs none)."""
    diff = newest(diffusion, n, "diffusion checkpoint") if diffusion is not None else []
    ctrl = newest(controller, n, "controller checkpoint") if controller is not None else []
    if not diff and not ctrl:
        return [CheckpointSet(name="")]
    sets = []
    for i in range(n):
        d = str(diff[i]) if diff else ""
        c = str(ctrl[i]) if ctrl else ""
        # Name a group by the controller step when there is one (it is what the oracle measures), else diffusion.
        name = Path(c or d).stem if n > 1 else ""
        if diff and ctrl and n > 1:
            name = f"{Path(d).stem}+{Path(c).stem}"
        sets.append(CheckpointSet(name=name, diffusion=d, controller=c))
    return sets
