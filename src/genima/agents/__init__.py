"""Closed-loop agents behind one interface (``reset(goal)``, ``act(observation) -> (N, 8) chunk``).

One :class:`AgentSpec` per agent in :data:`AGENTS` says everything about it: what it loads, which controller
and diffusion checkpoints fit it, and how it is built. ``genima eval agent=NAME`` takes its names from here.

=====================  ==========================================================  ======================
agent                  what it is                                                  checkpoints
=====================  ==========================================================  ======================
``genima``             tile views -> diffusion draws target spheres -> untile ->   diffusion + controller
                       controller (paper §2)
``oracle``             controller fed ground-truth spheres of the expert's plan    controller
                       (measures the controller alone)
``expert``             the scripted expert (measures the tasks)                    none
``act``                ACT on raw RGB (baseline, ``inputs=rgb`` controller)         controller
``diffusion-policy``   Diffusion Policy on raw RGB (baseline)                      controller
``susie``              diffusion draws a goal image -> controller (baseline)       diffusion + controller
``geometric``          diffusion draws target spheres -> the arm configuration     diffusion
                       fitted to them, commanded directly (beyond the paper)
``genima-refit``       as ``genima``, but the controller sees exact spheres of the  diffusion + controller
                       configuration fitted to the drawing (beyond the paper)
=====================  ==========================================================  ======================
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from genima.agents.base import Agent, AgentError, CheckpointMismatch, Observation


@dataclass(frozen=True)
class AgentSpec:
    """What an agent needs and how it is built from its loaded models and the evaluation config."""

    summary: str
    #: controller ``inputs`` it can drive; empty: it loads no controller
    controller_inputs: tuple[str, ...] = ()
    #: the controller backend it needs, when it names one
    controller_backend: str | None = None
    #: the diffusion target (``spheres`` or ``susie``) it needs; None: it loads no diffusion checkpoint
    diffusion_target: str | None = None
    #: ``build(controller, diffusion, cfg) -> Agent``; ``cfg`` is the :class:`~genima.evaluate.config.EvalConfig`
    build: Callable[[Any, Any, Any], Agent] | None = None
    #: it reads the simulator's internals (the expert's plan), so it runs only beside the simulator, never served
    privileged: bool = False

    @property
    def needs(self) -> frozenset[str]:
        return frozenset({"controller"} if self.controller_inputs else set()) | frozenset(
            {"diffusion"} if self.diffusion_target else set())


def _ensemble(cfg: Any) -> dict[str, Any]:
    return {"temporal_ensemble": cfg.temporal_ensemble, "ensemble_m": cfg.ensemble_m}


def _expert(controller: Any, diffusion: Any, cfg: Any) -> Agent:
    from genima.agents.expert import ExpertAgent

    return ExpertAgent()


def _rgb(name: str) -> Callable[[Any, Any, Any], Agent]:
    def build(controller: Any, diffusion: Any, cfg: Any) -> Agent:
        from genima.agents.controlled import RGBAgent

        return RGBAgent(controller, name, **_ensemble(cfg))
    return build


def _oracle(controller: Any, diffusion: Any, cfg: Any) -> Agent:
    from genima.agents.controlled import OracleAgent

    return OracleAgent(controller, **_ensemble(cfg))


def _drawn(name: str) -> Callable[[Any, Any, Any], Agent]:
    def build(controller: Any, diffusion: Any, cfg: Any) -> Agent:
        from genima.agents.controlled import DrawnTargetsAgent

        return DrawnTargetsAgent(diffusion, controller, name, steps=cfg.diffusion_steps or None, **_ensemble(cfg))
    return build


def _refit(controller: Any, diffusion: Any, cfg: Any) -> Agent:
    from genima.agents.controlled import RefitTargetsAgent

    return RefitTargetsAgent(diffusion, controller, steps=cfg.diffusion_steps or None, **_ensemble(cfg))


def _geometric(controller: Any, diffusion: Any, cfg: Any) -> Agent:
    from genima.agents.geometric import GeometricAgent

    return GeometricAgent(diffusion, steps=cfg.diffusion_steps or None)


#: Every agent ``genima eval`` can run. Our SuSIE controller is the RGB controller fed the drawn goal image;
#: the paper trains it on goal + current observation (docs/decisions.md).
AGENTS: dict[str, AgentSpec] = {
    "genima": AgentSpec("diffusion draws target spheres, the controller follows them (paper §2)",
                        controller_inputs=("genima", "full_context"), diffusion_target="spheres",
                        build=_drawn("genima")),
    "oracle": AgentSpec("the controller fed ground-truth target spheres of the expert's plan",
                        controller_inputs=("genima", "full_context"), build=_oracle, privileged=True),
    "expert": AgentSpec("the scripted expert", build=_expert, privileged=True),
    "act": AgentSpec("ACT on raw RGB (baseline)", controller_inputs=("rgb",), controller_backend="act",
                     build=_rgb("act")),
    "diffusion-policy": AgentSpec("Diffusion Policy on raw RGB (baseline)", controller_inputs=("rgb",),
                                  controller_backend="diffusion-policy", build=_rgb("diffusion-policy")),
    "susie": AgentSpec("diffusion draws a goal image, the RGB controller follows it (baseline)",
                       controller_inputs=("rgb",), diffusion_target="susie", build=_drawn("susie")),
    "geometric": AgentSpec("the arm configuration fitted to the drawn spheres, no controller (beyond the paper)",
                           diffusion_target="spheres", build=_geometric),
    "genima-refit": AgentSpec("the arm configuration fitted to the drawn spheres, drawn again as exact spheres for "
                              "the controller (beyond the paper)", controller_inputs=("genima", "full_context"),
                              diffusion_target="spheres", build=_refit),
}


def agent_spec(name: str) -> AgentSpec:
    if name not in AGENTS:
        raise AgentError(f"unknown agent '{name}'; known: {sorted(AGENTS)}")
    return AGENTS[name]


def agent_needs(name: str) -> frozenset[str]:
    """The models agent ``name`` loads (``diffusion``, ``controller``)."""
    return agent_spec(name).needs


def build_agent(cfg: Any, checkpoints: Any, trust_checkpoint: bool = False) -> Agent:
    """The agent ``cfg.agent`` (a config with :class:`~genima.agents.options.AgentOptions`: ``genima eval``'s or
    ``genima serve``'s) loaded from ``checkpoints``
    (a :class:`~genima.evaluate.checkpoints.CheckpointSet`); refuses checkpoints that do not fit, and pickled
    ones unless ``trust_checkpoint``."""
    return agent_factory(cfg, checkpoints, trust_checkpoint)()


def agent_factory(cfg: Any, checkpoints: Any, trust_checkpoint: bool = False) -> Callable[[], Agent]:
    """Load the models of :func:`build_agent` once; each call of the result builds a new agent over them, with
    its own episode state (goal, temporal ensemble), e.g. one per client of a policy server."""
    from genima.agents.controlled import load_controller, load_diffusion

    name = cfg.agent
    spec = agent_spec(name)
    device = _device(cfg.device)
    controller = diffusion = None
    if spec.controller_inputs:
        controller = load_controller(checkpoints.controller, name, spec.controller_inputs, spec.controller_backend,
                                     device, trust_checkpoint)
    if spec.diffusion_target:
        diffusion = load_diffusion(checkpoints.diffusion, name, spec.diffusion_target, device, trust_checkpoint,
                                   compile=cfg.diffusion_compile)
    if _precision(cfg.precision, device) == "bf16":
        _to_bf16(controller, diffusion)
    assert spec.build is not None
    return functools.partial(spec.build, controller, diffusion, cfg)


def _device(name: str) -> str:
    if name != "auto":
        return name
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def _precision(name: str, device: str) -> str:
    """``auto``: bf16 on a CUDA device that supports it, else fp32 (``genima bench controller``: CPU bf16 without
    AMX is 6-50x slower)."""
    if name != "auto":
        return name
    import torch

    return "bf16" if device.startswith("cuda") and torch.cuda.is_bf16_supported() else "fp32"


def _to_bf16(controller: Any, diffusion: Any) -> None:
    """bf16 inference: the controller under bf16 autocast (``Controller.optimize``), the diffusion agent's
    weights cast to bf16 (the diffusers pipelines run in their models' dtype and return float images)."""
    import torch

    if controller is not None:
        controller.optimize(precision="bf16")
    if diffusion is not None:
        diffusion.backend.to(dtype=torch.bfloat16)


__all__ = ["AGENTS", "Agent", "AgentError", "AgentSpec", "CheckpointMismatch", "Observation", "agent_factory",
           "agent_needs", "agent_spec", "build_agent"]
