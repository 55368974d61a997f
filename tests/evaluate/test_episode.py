"""The episode runner on the real MuJoCo env: re-query after execution_horizon steps, timeouts, timings."""

from __future__ import annotations

import numpy as np
import pytest

from genima.agents.base import Agent, AgentError, Observation
from genima.evaluate.episode import run_episode
from genima.sim.config import SimConfig


class HoldAgent(Agent):
    """Holds the current joint positions; returns chunks of ``n`` actions and counts its queries."""

    name = "hold"

    def __init__(self, n: int):
        super().__init__()
        self.n, self.query_steps, self.goals = n, [], []

    def reset(self, goal: str) -> None:
        self.goals.append(goal)

    def _act(self, observation: Observation) -> np.ndarray:
        self.query_steps.append(observation.step)
        with self.timings.measure("controller"):
            return np.tile(observation.state(), (self.n, 1))


class BadAgent(HoldAgent):
    def _act(self, observation: Observation) -> np.ndarray:
        return np.zeros((self.n, 7))


@pytest.fixture(scope="module")
def env():
    from genima.evaluate.env import make_eval_env

    e = make_eval_env("open_drawer", SimConfig(image_size=32, max_steps=12))
    yield e
    e.close()


@pytest.mark.parametrize(("chunk", "horizon", "queries"), [(20, 5, [0, 5, 10]), (3, 5, [0, 3, 6, 9]), (20, 8, [0, 8])])
def test_requery_after_execution_horizon(env, chunk, horizon, queries):
    agent = HoldAgent(chunk)
    out = run_episode(env, agent, seed=1_000_000, max_steps=env.max_steps, execution_horizon=horizon)
    assert env.max_steps == 12
    assert agent.query_steps == queries  # the runner asks again after min(chunk, horizon) executed actions
    assert out.steps == 12 and out.queries == len(queries)
    assert out.reason == "timeout" and not out.success
    assert agent.goals == [out.goal] and out.goal
    assert {"controller", "sim", "obs_render", "total"} <= set(out.time_s)
    assert out.time_s["total"] >= out.time_s["sim"] + out.time_s["obs_render"]


def test_agent_chunk_of_wrong_shape_is_refused(env):
    with pytest.raises(AgentError, match=r"shape \(3, 7\)"):
        run_episode(env, BadAgent(3), seed=1_000_000, max_steps=5, execution_horizon=5)
