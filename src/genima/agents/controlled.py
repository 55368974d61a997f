"""Agents whose actions come from a trained controller; they differ only in the images the controller sees.

* :class:`RGBAgent` (``act``, ``diffusion-policy``): the current observation (the paper's RGB baselines);
* :class:`OracleAgent` (``oracle``): ground-truth target spheres of the scripted expert's plan, rendered the
  way the controller's training data was (over random backgrounds, or over the observation for a
  ``full_context`` controller), to measure the controller alone;
* :class:`DrawnTargetsAgent` (``genima``, ``susie``): what a diffusion agent draws on the tiled current
  views (target spheres, or a SuSIE goal image), untiled (paper §2, Fig. 2).

Images are resized with :func:`genima.targets.tiling.resize_views` and tiled with
:func:`~genima.targets.tiling.tile` / :func:`~genima.targets.tiling.untile`, the same functions
``genima render`` used for the training data, so train and test preprocess identically.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np

from genima.agents.base import Agent, AgentError, CheckpointMismatch, Observation

#: Controller ``inputs`` each agent can drive (``genima.control.config.ControllerConfig.inputs``).
ACCEPTED_INPUTS: dict[str, tuple[str, ...]] = {
    "act": ("rgb",),
    "diffusion-policy": ("rgb",),
    "oracle": ("genima", "full_context"),
    "genima": ("genima", "full_context"),
    # Deviation (docs/decisions.md): our SuSIE controller is the RGB controller fed the drawn goal image; the
    # paper trains it on goal + current observation.
    "susie": ("rgb",),
}


def load_controller(path: str | Path, agent: str, device: str = "cpu") -> Any:
    """Load a controller checkpoint and refuse one that does not fit ``agent`` (backend, inputs)."""
    from genima.control.policy import Controller, ControllerInputError

    if not Path(path).exists():
        raise AgentError(f"controller checkpoint {path} does not exist")
    try:
        controller = Controller.load(path, device=device)
    except ControllerInputError as exc:
        raise CheckpointMismatch(f"agent '{agent}': {exc}") from None
    accepted = ACCEPTED_INPUTS[agent]
    if controller.inputs not in accepted:
        raise CheckpointMismatch(
            f"agent '{agent}' needs a controller trained on inputs {list(accepted)}, but {controller.path} was "
            f"trained on '{controller.inputs}' (train it with controller.inputs={accepted[0]})")
    if agent in ("act", "diffusion-policy") and controller.backend != agent:
        raise CheckpointMismatch(f"agent '{agent}' needs a '{agent}' controller, but {controller.path} is a "
                                 f"'{controller.backend}' controller")
    return controller


class ControllerAgent(Agent):
    """Feeds :meth:`controller_views` + joint state + goal to the controller; returns its chunk.

    A controller trained with ``temporal_ensemble=true`` is queried every step and returns one action, the
    ensemble of every earlier chunk's prediction for that step (ACT's temporal ensembling; paper appendix:
    off by default).
    """

    def __init__(self, controller: Any):
        super().__init__()
        self.controller = controller
        self.goal = ""
        self.ensembler = None
        if getattr(controller.config, "temporal_ensemble", False):
            from genima.control.policy import TemporalEnsembler

            self.ensembler = TemporalEnsembler(controller.chunk_size, controller.config.ensemble_m)

    def reset(self, goal: str) -> None:
        self.goal = goal
        if self.ensembler is not None:
            self.ensembler.reset()

    def controller_views(self, observation: Observation) -> np.ndarray:
        raise NotImplementedError

    def _act(self, observation: Observation) -> np.ndarray:
        views = self.controller_views(observation)
        with self.timings.measure("controller"):
            chunk = self.controller.predict(views, observation.joint_positions, float(observation.gripper_open),
                                            self.goal)
        return chunk if self.ensembler is None else self.ensembler.update(chunk)[None]

    def describe(self) -> dict[str, Any]:
        c = self.controller
        return {"agent": self.name, "controller": str(c.path), "controller_backend": c.backend,
                "controller_inputs": c.inputs, "views": list(c.view_order), "view_size": c.view_size,
                "chunk_size": c.chunk_size,
                "temporal_ensemble": self.ensembler is not None}


class RGBAgent(ControllerAgent):
    """ACT / Diffusion Policy on the raw observation (paper Table 1 baselines)."""

    def __init__(self, controller: Any, name: str):
        super().__init__(controller)
        self.name = name

    def controller_views(self, observation: Observation) -> np.ndarray:
        from genima.targets.tiling import resize_views

        return resize_views(observation.views, self.controller.view_size)


def training_render_config(controller: Any) -> tuple[Any, str]:
    """The render config of the data the controller was trained on (spheres, backgrounds, K), and where it
    came from; the defaults (and a note saying so) when that dataset is not at hand."""
    from genima.config import from_dict
    from genima.control.config import INPUT_FOLDERS
    from genima.fileio import read_json
    from genima.targets.config import RenderConfig

    source = str(getattr(controller.module, "source", "") or "")
    # The stored source is the controller dataset itself, or (older checkpoints) the render output root.
    candidates = [Path(source) / "dataset.json",
                  Path(source) / INPUT_FOLDERS.get(controller.inputs, "controller") / "dataset.json"] if source else []
    for info in candidates:
        if info.is_file():
            render = read_json(info).get("extra", {}).get("render")
            if render:
                return from_dict(RenderConfig, render, str(info)), str(info)
    return RenderConfig(), f"render defaults (no render config found at {source or 'an unknown source'})"


class TrainingStyleSpheres:
    """Target spheres for the controller, rendered the way its training data was: the training render
    config's sphere spec and renderer, over random backgrounds seeded by ``(seed, key/task, step)`` (or over
    the observation for a ``full_context`` controller). Used by the oracle and by redrawn Genima targets."""

    def __init__(self, controller: Any):
        from genima.targets.backgrounds import BackgroundSource
        from genima.targets.renderer import make_renderer

        self.controller = controller
        self.render_cfg, self.source = training_render_config(controller)
        self.renderer = make_renderer(self.render_cfg.renderer, self.render_cfg.spheres)
        self.backgrounds = BackgroundSource(self.render_cfg.backgrounds)

    def views(self, observation: Observation, link_poses: np.ndarray, gripper_open: bool, seed: int,
              key: str) -> np.ndarray:
        """(V, s, s, 3) uint8 controller views of the spheres at ``link_poses`` (L, 4, 4) world poses."""
        from genima.targets.compose import background_rng, composite, spheres_over_backgrounds
        from genima.targets.stage import step_cameras
        from genima.targets.tiling import resize_views

        s = self.controller.view_size
        cams = step_cameras(observation.intrinsics, observation.extrinsics, observation.views.shape[1], s)
        rgba = self.renderer.render(cams, link_poses, gripper_open).rgba
        if self.controller.inputs == "full_context":
            return composite(rgba, resize_views(observation.views, s))
        rng = background_rng(seed, f"{key}/{observation.task}", observation.step)
        return spheres_over_backgrounds(rgba, rng, self.backgrounds)


class OracleAgent(ControllerAgent):
    """The controller fed ground-truth target spheres: those of the scripted expert's demonstration ``K`` steps
    ahead, exactly as ``genima render`` drew the training data.

    After reset the expert plans from the initial state (the demonstrations' planner) and the plan is executed
    open loop on a copy of the physics state (no rendering, :meth:`Physics.rollout_joint_positions`) to the
    end of the waypoint during which the task succeeds (:class:`~genima.sim.expert.DemoEnd`): the joint
    positions and gripper commands a demonstration would record (``genima collect`` with its default
    ``stop_at_success``). The target for step t is that demonstration's step ``min(t+K, T-1)``, the one the
    training views of step t show; drawing the plan's joint *command* instead would show targets the arm never
    reaches under contact (a pressed button, a grasped handle), which the controller never saw in training.
    Sphere spec and backgrounds are those of the training data; backgrounds are seeded by the episode seed and
    step, so an episode replays identically.
    """

    name = "oracle"
    needs_env = True

    def __init__(self, controller: Any):
        super().__init__(controller)
        self.spheres = TrainingStyleSpheres(controller)
        self.K = int(self.spheres.render_cfg.K)
        self._env: Any = None
        self._plan: Any = None
        self._demo_joints = np.zeros((0, 7))
        self._demo_gripper = np.zeros(0, bool)
        self._seed = 0

    def attach(self, env: Any) -> None:
        self._env = getattr(env, "env", env)

    def reset(self, goal: str) -> None:
        super().reset(goal)
        if self._env is None:
            raise AgentError("the oracle agent needs the simulator: attach(env) before reset()")
        from genima.sim.expert import DemoEnd

        with self.timings.measure("expert"):
            self._plan = plan = self._env.expert_plan()
            # a copy of the task: a success check may latch state on it (turn_on_lamp)
            success = copy.copy(self._env.task).success
            end = DemoEnd(plan)
            self._demo_joints = self._env.physics.rollout_joint_positions(
                plan.actions(), until=lambda physics: end.after_action(success(physics)))
            # a demonstration records, at step t, the gripper command in effect (that of action t-1)
            self._demo_gripper = np.concatenate([[self._env.physics.gripper_command >= 0.5], plan.gripper >= 0.5])
        self._seed = int(self._env.seed_value or 0)

    def demo_action(self, step: int) -> np.ndarray:
        """The (8,) action that takes the episode along the demonstration from ``step`` (joints + gripper)."""
        idx = min(step + 1, len(self._demo_joints) - 1)
        return np.concatenate([self._demo_joints[idx], [float(self._demo_gripper[idx])]])

    def target(self, step: int) -> tuple[np.ndarray, bool]:
        """World link poses (L, 4, 4) and gripper state of the target for ``step``."""
        idx = min(step + self.K, len(self._demo_joints) - 1)
        return self._env.link_poses_of(self._demo_joints[idx]), bool(self._demo_gripper[idx])

    def controller_views(self, observation: Observation) -> np.ndarray:
        from genima.targets.tiling import tile

        with self.timings.measure("render"):
            poses, grip = self.target(observation.step)
            views = self.spheres.views(observation, poses, grip, self._seed, "oracle")
            self.last_targets = tile(views)
        return views

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "K": self.K, "render_config": self.spheres.source}


class DrawnTargetsAgent(ControllerAgent):
    """Genima (paper §2): tile the views, the diffusion agent draws target spheres, untile, the controller
    follows them. With a SuSIE checkpoint (``target=susie``) the drawn image is a goal image instead."""

    def __init__(self, diffusion: Any, controller: Any, name: str, steps: int | None = None, seed: int = 0,
                 redraw: bool = False):
        super().__init__(controller)
        self.diffusion, self.name, self.steps, self.seed = diffusion, name, steps, seed
        self.spheres: TrainingStyleSpheres | None = None
        self.reader: Any = None
        self.last_readout: Any = None
        if redraw:
            if diffusion.cfg.target != "spheres":
                raise AgentError(f"redraw_targets needs drawn target spheres; a '{diffusion.cfg.target}' "
                                 "diffusion checkpoint draws none")
            from genima.agents.readout import TargetReader

            self.spheres = TrainingStyleSpheres(controller)
            self.reader = TargetReader(self.spheres.render_cfg.spheres)

    def controller_views(self, observation: Observation) -> np.ndarray:
        from genima.targets.tiling import resize_views, tile, untile

        d = self.diffusion
        observed = resize_views(observation.views, d.view_size)
        with self.timings.measure("diffusion"):
            prompt = d.prompt_for(self.goal, task=observation.task or None)
            drawn = d.draw_tiled([tile(observed)], [prompt], self.steps, self.seed)[0]
        self.last_targets = drawn
        if self.reader is None:
            return resize_views(untile(drawn), self.controller.view_size)
        return self._redraw(observation, untile(drawn), observed)

    def _redraw(self, observation: Observation, drawn: np.ndarray, observed: np.ndarray) -> np.ndarray:
        """Read one arm configuration off the drawn spheres (:mod:`genima.agents.readout`) and render its
        spheres the way the controller's training data was rendered."""
        from genima.targets.stage import step_cameras

        assert self.spheres is not None
        if observation.intrinsics is None or observation.extrinsics is None:
            raise AgentError("redraw_targets needs the observation's cameras (intrinsics and extrinsics) to fit "
                             "the drawn spheres")
        with self.timings.measure("readout"):
            cams = step_cameras(observation.intrinsics, observation.extrinsics, observation.views.shape[1],
                                self.diffusion.view_size)
            self.last_readout = readout = self.reader.read(drawn, observed, cams, observation.joint_positions,
                                                           bool(observation.gripper_open))
        with self.timings.measure("render"):
            poses = self.reader.kinematics.link_poses(readout.joint_positions)
            return self.spheres.views(observation, poses, readout.gripper_open, self.seed, "redraw")

    def describe(self) -> dict[str, Any]:
        d = self.diffusion
        info = {**super().describe(), "diffusion_backend": d.cfg.backend, "diffusion_target": d.cfg.target,
                "diffusion_view_size": d.view_size, "diffusion_steps": self.steps or d.default_steps,
                "redraw_targets": self.reader is not None}
        if self.spheres is not None:
            info["render_config"] = self.spheres.source
        return info


def load_diffusion(path: str | Path, agent: str, device: str = "cpu") -> Any:
    """Load a diffusion agent and refuse one that draws the wrong kind of target for ``agent``."""
    from genima.diffusion.agent import DiffusionAgent

    want = "susie" if agent == "susie" else "spheres"
    try:
        diffusion = DiffusionAgent.load(path, device=device)
    except FileNotFoundError as exc:
        raise AgentError(str(exc)) from None
    except ValueError as exc:  # view order, stored config
        raise CheckpointMismatch(f"agent '{agent}': {exc}") from None
    if diffusion.cfg.target != want:
        raise CheckpointMismatch(f"agent '{agent}' needs a diffusion checkpoint trained with diffusion.target={want}, "
                                 f"but {path} draws '{diffusion.cfg.target}'")
    return diffusion
