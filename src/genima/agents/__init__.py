"""Closed-loop agents behind one interface (``reset(goal)``, ``act(observation) -> (N, 8) chunk``).

=================  ============================================================  =======================
agent              what it is                                                     checkpoints
=================  ============================================================  =======================
``genima``         tile views -> diffusion draws target spheres -> untile ->      diffusion + controller
                   controller (paper §2)
``oracle``         controller fed ground-truth spheres of the expert's plan       controller
                   (measures the controller alone)
``expert``         the scripted expert (measures the tasks)                       none
``act``            ACT on raw RGB (baseline, ``inputs=rgb`` controller)            controller
``diffusion-policy``  Diffusion Policy on raw RGB (baseline)                      controller
``susie``          diffusion draws a goal image -> controller (baseline)          diffusion + controller
=================  ============================================================  =======================
"""

from __future__ import annotations

from typing import Any

from genima.agents.base import Agent, AgentError, CheckpointMismatch, Observation

#: The models each agent loads.
NEEDS: dict[str, frozenset[str]] = {
    "genima": frozenset({"diffusion", "controller"}),
    "susie": frozenset({"diffusion", "controller"}),
    "oracle": frozenset({"controller"}),
    "act": frozenset({"controller"}),
    "diffusion-policy": frozenset({"controller"}),
    "expert": frozenset(),
}


def agent_needs(name: str) -> frozenset[str]:
    if name not in NEEDS:
        raise AgentError(f"unknown agent '{name}'; known: {sorted(NEEDS)}")
    return NEEDS[name]


def build_agent(cfg: Any, checkpoints: Any) -> Agent:
    """The agent ``cfg.agent`` (an :class:`~genima.evaluate.config.EvalConfig`) loaded from ``checkpoints``
    (a :class:`~genima.evaluate.checkpoints.CheckpointSet`); refuses checkpoints that do not fit."""
    name = cfg.agent
    agent_needs(name)
    if name == "expert":
        from genima.agents.expert import ExpertAgent

        return ExpertAgent()
    from genima.agents import controlled

    if cfg.redraw_targets and name != "genima":
        raise AgentError(f"redraw_targets=true reads drawn target spheres: it applies to agent=genima, not '{name}'")
    device = _device(cfg.device)
    controller = controlled.load_controller(checkpoints.controller, name, device)
    if cfg.temporal_ensemble is not None:  # an inference-time choice: the weights do not depend on it
        controller.config.temporal_ensemble = cfg.temporal_ensemble
    if name == "oracle":
        return controlled.OracleAgent(controller)
    if name in ("act", "diffusion-policy"):
        return controlled.RGBAgent(controller, name)
    diffusion = controlled.load_diffusion(checkpoints.diffusion, name, device)
    return controlled.DrawnTargetsAgent(diffusion, controller, name, steps=cfg.diffusion_steps or None,
                                        redraw=cfg.redraw_targets)


def _device(name: str) -> str:
    if name != "auto":
        return name
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


__all__ = ["NEEDS", "Agent", "AgentError", "CheckpointMismatch", "Observation", "agent_needs", "build_agent"]
