"""Agents whose actions come from a trained controller; they differ only in the images the controller sees.

* :class:`RGBAgent` (``act``, ``diffusion-policy``): the current observation (the paper's RGB baselines);
* :class:`OracleAgent` (``oracle``): ground-truth target spheres of the scripted expert's plan, shown as the
  controller's training data showed them (:class:`~genima.targets.compose.ControllerSpheres`), to measure the
  controller alone;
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


def load_controller(path: str | Path, agent: str, inputs: tuple[str, ...], backend: str | None = None,
                    device: str = "cpu", trust_checkpoint: bool = False) -> Any:
    """Load a controller checkpoint and refuse one that does not fit ``agent``: trained on other ``inputs``, or
    of another ``backend`` when the agent names one. ``trust_checkpoint``: also read a pickled ``.ckpt`` of an
    older genima (:meth:`~genima.control.policy.Controller.load`)."""
    from genima.control.policy import Controller, ControllerInputError

    if not Path(path).exists():
        raise AgentError(f"controller checkpoint {path} does not exist")
    try:
        controller = Controller.load(path, device=device, trust_checkpoint=trust_checkpoint)
    except ControllerInputError as exc:
        raise CheckpointMismatch(f"agent '{agent}': {exc}") from None
    if controller.inputs not in inputs:
        raise CheckpointMismatch(
            f"agent '{agent}' needs a controller trained on inputs {list(inputs)}, but {controller.path} was "
            f"trained on '{controller.inputs}' (train it with controller.inputs={inputs[0]})")
    if backend is not None and controller.backend != backend:
        raise CheckpointMismatch(f"agent '{agent}' needs a '{backend}' controller, but {controller.path} is a "
                                 f"'{controller.backend}' controller")
    return controller


def load_diffusion(path: str | Path, agent: str, target: str, device: str = "cpu",
                   trust_checkpoint: bool = False, compile: bool = False) -> Any:
    """Load a diffusion agent and refuse one that draws another kind of ``target`` than ``agent`` needs.
    ``trust_checkpoint``: also admit pickle-based weight files (:meth:`~genima.diffusion.agent.DiffusionAgent.load`);
    ``compile``: compile its denoiser (else the checkpoint's ``diffusion.compile`` decides)."""
    from genima.diffusion.agent import DiffusionAgent

    try:
        diffusion = DiffusionAgent.load(path, device=device, trust_checkpoint=trust_checkpoint,
                                        compile=True if compile else None)
    except FileNotFoundError as exc:
        raise AgentError(str(exc)) from None
    except ValueError as exc:  # view order, stored config
        raise CheckpointMismatch(f"agent '{agent}': {exc}") from None
    if diffusion.cfg.target != target:
        raise CheckpointMismatch(f"agent '{agent}' needs a diffusion checkpoint trained with diffusion.target="
                                 f"{target}, but {path} draws '{diffusion.cfg.target}'")
    return diffusion


def training_spheres(controller: Any) -> Any:
    """:class:`~genima.targets.compose.ControllerSpheres` for the render config stored in the controller's
    checkpoint (the data it was trained on)."""
    from genima.config import from_dict
    from genima.targets.compose import ControllerSpheres
    from genima.targets.config import RenderConfig

    if not controller.render_config:
        raise CheckpointMismatch(f"{controller.path}: the checkpoint does not record the render config of its "
                                 "training data; retrain the controller with this version")
    render = from_dict(RenderConfig, controller.render_config, f"{controller.path} (stored render config)")
    return ControllerSpheres(render, controller.view_size, over_observation=controller.inputs == "full_context")


class ControllerAgent(Agent):
    """Feeds :meth:`controller_views` + joint state + goal to the controller; returns its chunk.

    With ``temporal_ensemble`` the controller is queried every step and the agent returns one action, the
    ensemble of every earlier chunk's prediction for that step (ACT's temporal ensembling, weights
    ``exp(-ensemble_m * i)``; paper appendix: off). It is an inference-time choice: the weights do not
    depend on it.
    """

    def __init__(self, controller: Any, temporal_ensemble: bool = False, ensemble_m: float = 0.01):
        super().__init__()
        self.controller = controller
        self.goal = ""
        self.ensembler = None
        if temporal_ensemble:
            from genima.control.policy import TemporalEnsembler

            self.ensembler = TemporalEnsembler(controller.chunk_size, ensemble_m)

    def reset(self, goal: str) -> None:
        self.goal = goal
        if self.ensembler is not None:
            self.ensembler.reset()

    def controller_views(self, observation: Observation) -> np.ndarray:
        raise NotImplementedError

    def _act(self, observation: Observation) -> np.ndarray:
        views = self.controller_views(observation)
        raw = None
        if self.controller.raw_view_order:  # the cameras it also sees raw (controller.raw_views)
            from genima.targets.tiling import resize_views

            raw = resize_views(observation.views, self.controller.view_size)
        with self.timings.measure("controller"):
            chunk = self.controller.predict(views, observation.joint_positions, float(observation.gripper_open),
                                            self.goal, observation=raw)
        return chunk if self.ensembler is None else self.ensembler.update(chunk)[None]

    def describe(self) -> dict[str, Any]:
        c = self.controller
        return {"agent": self.name, "controller": str(c.path), "controller_backend": c.backend,
                "controller_inputs": c.inputs, "views": list(c.view_order), "raw_views": list(c.raw_view_order),
                "view_size": c.view_size,
                "chunk_size": c.chunk_size, "temporal_ensemble": self.ensembler is not None}


class RGBAgent(ControllerAgent):
    """ACT / Diffusion Policy on the raw observation (paper Table 1 baselines)."""

    def __init__(self, controller: Any, name: str, **options: Any):
        super().__init__(controller, **options)
        self.name = name

    def controller_views(self, observation: Observation) -> np.ndarray:
        from genima.targets.tiling import resize_views

        return resize_views(observation.views, self.controller.view_size)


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
    Sphere spec, backgrounds and K are those of the training data (stored in the controller's checkpoint);
    backgrounds are seeded by the episode seed and step, so an episode replays identically.
    """

    name = "oracle"
    needs_env = True

    def __init__(self, controller: Any, **options: Any):
        super().__init__(controller, **options)
        self.spheres = training_spheres(controller)
        self.K = int(self.spheres.render_cfg.K)
        self._env: Any = None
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
            plan = self._env.expert_plan()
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
        with self.timings.measure("render"):
            poses, grip = self.target(observation.step)
            return sphere_views(self, observation, poses, grip, self._seed)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "K": self.K}


def sphere_views(agent: Any, observation: Observation, poses: np.ndarray, gripper_open: bool,
                 seed: int) -> np.ndarray:
    """Target spheres at world link ``poses`` shown as ``agent``'s controller saw them in training
    (``agent.spheres``: over random backgrounds, or over the observation), at the controller's view size; the
    tiled views become ``agent.last_targets``."""
    from genima.camera import step_cameras
    from genima.targets.compose import background_rng
    from genima.targets.tiling import resize_views, tile

    if observation.intrinsics is None or observation.extrinsics is None:
        raise AgentError(f"agent '{agent.name}' needs the observation's cameras (intrinsics and extrinsics) to "
                         "draw target spheres")
    s = agent.controller.view_size
    cams = step_cameras(observation.intrinsics, observation.extrinsics, observation.views.shape[1], s)
    rng = background_rng(seed, f"{agent.name}/{observation.task}", observation.step)
    views = agent.spheres.views(cams, poses, gripper_open, rng, resize_views(observation.views, s))
    agent.last_targets = tile(views)
    return views


class RefitTargetsAgent(ControllerAgent):
    """Genima with its drawings cleaned up (beyond the paper): one arm configuration is fitted to the spheres the
    diffusion agent draws (:class:`~genima.agents.geometric.DrawingReader`, the geometric agent's readout) and
    drawn again as exact spheres, as the controller's training data showed them; the controller follows those.
    It tells a drawing's geometry (kept) from its rendering (blur, smears, stray pixels; dropped)."""

    name = "genima-refit"

    def __init__(self, diffusion: Any, controller: Any, steps: int | None = None, seed: int = 0, **options: Any):
        from genima.agents.geometric import DrawingReader

        super().__init__(controller, **options)
        self.drawing = DrawingReader(diffusion, self.name, steps, seed)
        self.spheres = training_spheres(controller)
        self.seed = seed

    def reset(self, goal: str) -> None:
        super().reset(goal)
        self.drawing.reset()

    def controller_views(self, observation: Observation) -> np.ndarray:
        readout = self.drawing.read(observation, self.goal, self)
        with self.timings.measure("render"):
            poses = self.drawing.reader.kinematics.link_poses(readout.joint_positions)
            return sphere_views(self, observation, poses, readout.gripper_open, self.seed)

    def episode_info(self) -> dict[str, Any]:
        return self.drawing.episode_info()

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), **self.drawing.describe()}


class DrawnTargetsAgent(ControllerAgent):
    """Genima (paper §2): tile the views, the diffusion agent draws target spheres, untile, the controller
    follows them. With a SuSIE checkpoint (``target=susie``) the drawn image is a goal image instead."""

    def __init__(self, diffusion: Any, controller: Any, name: str, steps: int | None = None, seed: int = 0,
                 **options: Any):
        super().__init__(controller, **options)
        self.diffusion, self.name, self.steps, self.seed = diffusion, name, steps, seed

    def controller_views(self, observation: Observation) -> np.ndarray:
        from genima.targets.tiling import resize_views, tile

        with self.timings.measure("diffusion"):
            drawn = self.diffusion.draw_views(observation.views, self.goal, observation.task or None, self.steps,
                                              self.seed)
        self.last_targets = tile(drawn)
        return resize_views(drawn, self.controller.view_size)

    def describe(self) -> dict[str, Any]:
        d = self.diffusion
        return {**super().describe(), "diffusion_backend": d.cfg.backend, "diffusion_target": d.cfg.target,
                "diffusion_view_size": d.view_size, "diffusion_steps": self.steps or d.default_steps}
