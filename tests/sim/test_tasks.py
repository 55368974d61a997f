"""Every registered task: deterministic per-seed reset, randomised poses, and an expert that succeeds."""

from __future__ import annotations

import numpy as np
import pytest

from genima.sim.collect import run_expert_episode
from genima.sim.config import SimConfig
from genima.sim.env import PandaEnv
from genima.sim.tasks import TASKS

REQUIRED = ("open_drawer", "push_button", "press_switch", "turn_on_lamp")


@pytest.fixture(scope="module")
def envs():
    made = {}

    def get(name: str) -> PandaEnv:
        if name not in made:
            made[name] = PandaEnv(name, SimConfig(image_size=16), render=False)
        return made[name]

    return get


def _state(env):
    return env.physics.data.qpos.copy(), env.physics.model.body_pos.copy()


def test_registry_has_the_core_tasks():
    for name in REQUIRED:
        assert name in TASKS


@pytest.mark.parametrize("name", sorted(TASKS))
def test_reset_is_deterministic_per_seed(envs, name):
    env = envs(name)
    env.reset(seed=11)
    q1, pos1 = _state(env)
    goal1 = env.goal
    env.reset(seed=12)
    q2, pos2 = _state(env)
    env.reset(seed=11)
    q3, pos3 = _state(env)
    np.testing.assert_array_equal(q1, q3)
    np.testing.assert_array_equal(pos1, pos3)
    assert env.goal == goal1
    assert not (np.array_equal(q1, q2) and np.array_equal(pos1, pos2)), "seeds do not change the scene"
    assert not env.success(), "task is already solved at reset"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TASKS))
def test_expert_succeeds(envs, name):
    env = envs(name)
    ep, reason = run_expert_episode(env, 0)
    if ep is None:  # experts are >= 95 %, not 100 %: one retry on the next seed
        ep, reason2 = run_expert_episode(env, 1)
        assert ep is not None, [reason, reason2]
    assert ep.success and ep.actions.shape == (ep.num_steps, 8)
    # position control tracks the plan: small lag while moving, the last target reached at the end
    lag = np.abs(ep.joint_positions[1:] - ep.actions[:-1, :7]).max(axis=1)
    assert np.median(lag) < 0.08
    np.testing.assert_allclose(ep.joint_positions[-1], ep.actions[-1, :7], atol=0.03)


@pytest.mark.parametrize("name", ["push_button", "press_switch", "turn_on_lamp"])
def test_press_experts_choose_the_same_half_turn_in_every_episode(envs, name):
    """The gripper is symmetric under a half turn; choosing the half turn per episode flipped the wrist roll by
    pi between episodes (a bimodal demonstration set). The pose range spans +-0.6 rad of yaw, so one half turn
    keeps every episode's final wrist roll within ~1.2 rad of the others; a flip would be ~pi away."""
    env = envs(name)
    rolls = []
    for seed in range(12):
        env.reset(seed=seed)
        rolls.append(env.expert_plan().joints[-1, 6])
    assert np.ptp(rolls) < 1.6, np.round(np.sort(rolls), 2)
