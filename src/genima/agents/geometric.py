"""A training-free agent (beyond the paper): command the arm configuration read off Genima's drawn spheres.

The diffusion agent draws the target spheres of step t+K on the current views (paper §2.1). Instead of a
learned controller, the drawn spheres are read back as one arm configuration
(:class:`~genima.targets.readout.TargetReader`: detection in the static views, then a robust kinematic fit),
and the chunk moves the joints linearly from where they are to that configuration over K steps, switching the
gripper to the drawn gripper state at the chunk's end. The fit's multi-view residual (RMS pixels between the
detected sphere centres and the fitted configuration's) is recorded per query: spheres drawn where no arm
configuration could put them (the paper's "hallucinated targets", §5) leave a large residual.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from genima.agents.base import Agent, AgentError, CheckpointMismatch, Observation
from genima.constants import VIEW_ORDER


class DrawingReader:
    """Draws the target spheres on an observation's views and reads one arm configuration off them, recording
    each query's fit residual (the hallucination score); shared by the agents that act on the fit."""

    def __init__(self, diffusion: Any, agent: str, steps: int | None = None, seed: int = 0):
        from genima.config import from_dict
        from genima.targets.config import SphereSpec
        from genima.targets.readout import TargetReader

        meta = diffusion.meta
        if not meta.get("spheres") or not meta.get("K"):
            raise CheckpointMismatch(f"agent '{agent}': the diffusion checkpoint does not record its sphere spec "
                                     "and K; retrain it with this version")
        self.diffusion, self.agent, self.steps, self.seed = diffusion, agent, steps, seed
        self.K = int(meta["K"])
        self.reader = TargetReader(from_dict(SphereSpec, meta["spheres"], "diffusion checkpoint (spheres)"))
        self.residuals: list[float] = []

    def reset(self) -> None:
        self.residuals = []

    def read(self, observation: Observation, goal: str, agent: Agent) -> Any:
        """Draw the targets on the observation (``agent.last_targets``, timed in ``agent.timings``) and read them
        back: a :class:`~genima.targets.readout.TargetReadout` (fitted joints, gripper, detected centres,
        residual)."""
        from genima.camera import step_cameras
        from genima.targets.tiling import resize_views, tile

        if observation.intrinsics is None or observation.extrinsics is None:
            raise AgentError(f"agent '{self.agent}' needs the observation's cameras (intrinsics and extrinsics) to "
                             "fit the drawn spheres")
        d = self.diffusion
        with agent.timings.measure("diffusion"):
            drawn = d.draw_views(observation.views, goal, observation.task or None, self.steps, self.seed)
        agent.last_targets = tile(drawn)
        with agent.timings.measure("readout"):
            cams = step_cameras(observation.intrinsics, observation.extrinsics, observation.views.shape[1],
                                d.view_size)
            readout = self.reader.read(drawn, resize_views(observation.views, d.view_size), cams,
                                       observation.joint_positions, bool(observation.gripper_open))
        self.residuals.append(readout.rms_px)
        return readout

    def episode_info(self) -> dict[str, Any]:
        found = [r for r in self.residuals if np.isfinite(r)]
        return {"fit_rms_px": [round(float(r), 3) if np.isfinite(r) else None for r in self.residuals],
                "fit_rms_px_mean": round(float(np.mean(found)), 3) if found else None}

    def describe(self) -> dict[str, Any]:
        d = self.diffusion
        return {"K": self.K, "diffusion_backend": d.cfg.backend, "diffusion_view_size": d.view_size,
                "diffusion_steps": self.steps or d.default_steps,
                "fit_views": [VIEW_ORDER[i] for i in self.reader.view_index]}


class GeometricAgent(Agent):
    name = "geometric"

    def __init__(self, diffusion: Any, steps: int | None = None, seed: int = 0):
        super().__init__()
        self.drawing = DrawingReader(diffusion, self.name, steps, seed)
        self.K = self.drawing.K
        self.goal = ""

    def reset(self, goal: str) -> None:
        self.goal = goal
        self.drawing.reset()

    def read(self, observation: Observation) -> Any:
        """The :class:`~genima.targets.readout.TargetReadout` of the spheres drawn on ``observation``."""
        return self.drawing.read(observation, self.goal, self)

    def _act(self, observation: Observation) -> np.ndarray:
        readout = self.read(observation)
        return interpolate_chunk(observation.joint_positions, readout.joint_positions, bool(observation.gripper_open),
                                 readout.gripper_open, self.K)

    def episode_info(self) -> dict[str, Any]:
        return self.drawing.episode_info()

    def describe(self) -> dict[str, Any]:
        return {"agent": self.name, **self.drawing.describe()}


def interpolate_chunk(start: np.ndarray, target: np.ndarray, gripper_now: bool, gripper_target: bool,
                      steps: int) -> np.ndarray:
    """(steps, 8) actions: joints linearly from ``start`` to ``target`` (the last action reaches it), the
    gripper held at ``gripper_now`` and switched to ``gripper_target`` at the last action."""
    frac = np.arange(1, steps + 1, dtype=np.float64)[:, None] / steps
    start = np.asarray(start, np.float64).reshape(1, -1)
    joints = start + frac * (np.asarray(target, np.float64).reshape(1, -1) - start)
    gripper = np.full((steps, 1), float(gripper_now))
    gripper[-1] = float(gripper_target)
    return np.concatenate([joints, gripper], axis=1)
