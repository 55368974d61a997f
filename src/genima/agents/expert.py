"""The scripted expert as an agent: measures the tasks themselves (an upper bound for every learned agent).

It plans the task's joint trajectory once per episode from the state after reset (the same planner that
wrote the demonstrations, :meth:`genima.sim.env.PandaEnv.expert_plan`) and returns the next part of it
at each query; after the plan ends it holds the last action.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from genima.agents.base import Agent, AgentError, Observation


class ExpertAgent(Agent):
    name = "expert"
    needs_env = True

    def __init__(self, chunk_size: int = 20):
        super().__init__()
        self.chunk_size = chunk_size
        self._env: Any = None
        self._actions: np.ndarray | None = None

    def attach(self, env: Any) -> None:
        self._env = getattr(env, "env", env)  # the PandaEnv inside the evaluation wrapper

    def reset(self, goal: str) -> None:
        if self._env is None:
            raise AgentError("the expert agent needs the simulator: attach(env) before reset()")
        with self.timings.measure("expert"):
            self._actions = self._env.expert_plan().actions()

    def plan_actions(self) -> np.ndarray:
        if self._actions is None:
            raise AgentError("expert agent: act() before reset()")
        return self._actions

    def _act(self, observation: Observation) -> np.ndarray:
        actions = self.plan_actions()
        idx = np.minimum(np.arange(observation.step, observation.step + self.chunk_size), len(actions) - 1)
        return actions[idx]

    def describe(self) -> dict[str, Any]:
        return {"agent": self.name, "chunk_size": self.chunk_size}
