"""Inference: ``DiffusionAgent.load(checkpoint)`` and ``draw_targets(tiled_observation, goal, ...)``.

A checkpoint folder (written beside every Lightning checkpoint by :meth:`DiffusionModule.save_artifacts`)
holds the backend's diffusers folders (safetensors weights) and ``genima_diffusion.json`` (backend config,
view size, view order, sphere spec, training prompts). ``load`` accepts that folder, a ``.ckpt`` file beside
it, or a training ``out_dir`` (its newest folder, ``checkpoints/last``); it never reads the ``.ckpt`` (training
state) and unpickles nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from genima.config import from_dict
from genima.constants import VIEW_ORDER
from genima.diffusion.backends import DiffusionBackend, load_backend
from genima.diffusion.config import DiffusionConfig, backend_default
from genima.errors import GenimaError
from genima.fileio import read_json
from genima.targets.prompt import make_prompt
from genima.targets.tiling import check_order, resize_views, tile, untile
from genima.training.checkpoint_files import newest_folder

#: the agent's metadata in a checkpoint folder (view size, tiling, prompts, config), beside the model's files
AGENT_FILE = "genima_diffusion.json"


def to_uint8(images: torch.Tensor) -> np.ndarray:
    """(B, 3, H, W) in [-1, 1] -> (B, H, W, 3) uint8."""
    return ((images.detach().float().clamp(-1, 1) + 1) * 127.5).round().byte().permute(0, 2, 3, 1).cpu().numpy()


class AgentInputError(GenimaError, ValueError):
    """An observation or goal the agent cannot use (wrong size, untiled, unknown goal)."""


def find_checkpoint(path: str | Path) -> Path:
    """The agent folder for a folder, a ``.ckpt`` file (the folder beside it, or beside the file a
    ``last.ckpt`` link names) or a training ``out_dir`` (its newest folder)."""
    p = Path(path)
    folder = p.resolve().with_suffix("") if p.suffix == ".ckpt" and p.exists() else p
    if (folder / AGENT_FILE).is_file():
        return folder
    newest = newest_folder(p, AGENT_FILE) if p.is_dir() else None
    if newest is not None:
        return newest
    if not p.exists():
        raise FileNotFoundError(f"diffusion checkpoint {p}: does not exist")
    raise FileNotFoundError(f"diffusion checkpoint {p}: no {AGENT_FILE} there, in checkpoints/last/ or beside the "
                            ".ckpt (train one with `genima train diffusion`)")


class DiffusionAgent:
    """Draws target spheres (or SuSIE goal images) on a tiled four-view observation."""

    def __init__(self, backend: DiffusionBackend, meta: dict[str, Any], cfg: DiffusionConfig,
                 device: str | torch.device = "cpu"):
        self.backend = backend.to(device).eval()
        self.meta, self.cfg, self.device = meta, cfg, torch.device(device)
        self.view_size = int(meta["view_size"])
        #: one generation for the four tiled views (paper §2.1), or one per view (the tiling ablation)
        self.tiled = bool(meta.get("tiled", True))
        self.prompts: list[str] = list(meta.get("prompts", []))
        self.default_steps = int(backend_default(cfg.backend, "steps", cfg.steps))

    @classmethod
    def load(cls, checkpoint: str | Path, device: str | torch.device = "cpu", tiny_vae: str | None = None,
             compile: bool | None = None, trust_checkpoint: bool = False) -> DiffusionAgent:
        """Load a trained agent; ``tiny_vae``/``compile`` override what was stored ('' turns the tiny VAE off).

        Trained weights must be safetensors (what training writes); ``trust_checkpoint`` also admits diffusers'
        pickle-based ``.bin`` files (which diffusers reads with ``weights_only=True``)."""
        folder = find_checkpoint(checkpoint)
        meta = read_json(folder / AGENT_FILE)
        check_order(meta.get("view_order", []), f"{folder / AGENT_FILE}")
        cfg = from_dict(DiffusionConfig, meta["config"], str(folder / AGENT_FILE))
        backend = load_backend(folder, cfg, safetensors_only=not trust_checkpoint)
        vae = cfg.tiny_vae if tiny_vae is None else tiny_vae
        if vae:
            backend.set_tiny_vae(vae, folder.parent)
        agent = cls(backend, meta, cfg, device)
        if cfg.compile if compile is None else compile:  # the fastest compiled variant of `genima bench pixel`
            backend.channels_last()
            backend.compile()
        return agent

    @property
    def image_size(self) -> int:
        """The side of the images the model generates: the tiled views, or one view."""
        return 2 * self.view_size if self.tiled else self.view_size

    def prompt_for(self, goal: str, task: str | None = None) -> str:
        """The training prompt for a goal: ``make_prompt(task, goal)``; without ``task``, the goal must be a
        training prompt itself or the goal of exactly one training prompt."""
        if task is not None:
            return make_prompt(task, goal)
        if goal in self.prompts:
            return goal
        goal_text = " ".join(str(goal).split())
        matches = [p for p in self.prompts if p.rsplit(": ", 1)[-1] == goal_text]
        if len(matches) == 1:
            return matches[0]
        raise AgentInputError(f"goal {goal!r}: {'ambiguous' if matches else 'not a training goal'}; pass task= "
                              f"so the prompt can be built (training prompts: {self.prompts[:5]}...)")

    def _check(self, tiled: np.ndarray) -> np.ndarray:
        tiled = np.asarray(tiled)
        want = (self.image_size, self.image_size, 3)
        if self.tiled and tiled.ndim == 4 and tiled.shape[0] == len(VIEW_ORDER):
            raise AgentInputError(f"observation has shape {tiled.shape}: untiled views; tile them first with "
                                  "genima.targets.tiling.tile (after resize_views to "
                                  f"{self.view_size} px)")
        if tiled.shape != want or tiled.dtype != np.uint8:
            kind = "tiled uint8 image" if self.tiled else "uint8 view (the model is untiled)"
            raise AgentInputError(f"observation must be a {kind} of shape {want} (view size {self.view_size} from "
                                  f"the checkpoint), got {tiled.shape} {tiled.dtype}")
        return tiled

    @torch.no_grad()
    def draw_tiled(self, tiled_observations: Sequence[np.ndarray] | np.ndarray, prompts: Sequence[str],
                   steps: int | None = None, seed: int = 0) -> np.ndarray:
        """A batch of the model's images (B, S, S, 3) uint8 + B prompts -> (B, S, S, 3) uint8 drawings; S is
        :attr:`image_size` (tiled views, or one view of an untiled model)."""
        obs = np.stack([self._check(o) for o in tiled_observations])
        steps = self.default_steps if steps is None else int(steps)
        if not 1 <= steps <= 1000:
            raise AgentInputError(f"steps must be in 1..1000, got {steps}")
        cond = torch.from_numpy(obs).to(self.device).permute(0, 3, 1, 2).float() / 127.5 - 1
        generator = torch.Generator(self.device).manual_seed(int(seed))
        return to_uint8(self.backend.sample(cond, list(prompts), steps, generator))

    def draw_targets(self, tiled_observation: np.ndarray, goal: str, steps: int | None = None, seed: int = 0,
                     task: str | None = None) -> np.ndarray:
        """One tiled observation (2s, 2s, 3) uint8 and the goal -> the four target views (V, s, s, 3) uint8.

        ``steps``: Euler Ancestral steps (default: the checkpoint's, 1 for pixel, 10 for the SD backends);
        the same ``seed`` gives the same image.
        """
        tiled = self.draw_tiled([tiled_observation], [self.prompt_for(goal, task)], steps, seed)[0]
        return untile(tiled)

    def draw_views(self, views: np.ndarray, goal: str, task: str | None = None, steps: int | None = None,
                   seed: int = 0) -> np.ndarray:
        """The camera views of one step (V, H, W, 3) uint8 in ``VIEW_ORDER``, at any size -> the drawn views
        (V, s, s, 3) at the checkpoint's view size: resized and tiled as ``genima render`` did for training, or,
        for an untiled model, drawn one view at a time (one batch of V generations)."""
        if not self.tiled:
            return self.draw_tiled(resize_views(views, self.view_size), [self.prompt_for(goal, task)] * len(views),
                                   steps, seed)
        return self.draw_targets(tile(resize_views(views, self.view_size)), goal, steps, seed, task)

