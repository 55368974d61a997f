"""Agents behind one interface: checkpoints that do not fit are refused; controller agents act in the real env."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from genima.agents import build_agent
from genima.agents.base import AgentError, CheckpointMismatch
from genima.evaluate.checkpoints import CheckpointSet, MissingCheckpoint, checkpoint_sets
from genima.evaluate.config import EvalConfig
from genima.sim.config import SimConfig


def _train_controller(root, inputs: str, folder: str):
    from control.helpers import train_tiny_controller

    return train_tiny_controller(root, inputs, folder)


@pytest.fixture(scope="module")
def rgb_controller(tmp_path_factory):
    return _train_controller(tmp_path_factory.mktemp("ctrl"), "rgb", "controller_rgb")


@pytest.fixture(scope="module")
def sphere_controller(tmp_path_factory):
    return _train_controller(tmp_path_factory.mktemp("ctrl"), "genima", "controller")


@pytest.fixture(scope="module")
def pixel_diffusion(tmp_path_factory):
    """A real `genima train diffusion` run (2 steps) of a tiny pixel model on tiny diffusion pairs."""
    from diffusion.diffusion_fakes import make_store
    from genima.cli import main

    root = tmp_path_factory.mktemp("diff")
    make_store(root / "targets" / "diffusion", "diffusion_pairs")
    assert main(["train", "diffusion", f"data={root / 'targets'}", f"out_dir={root / 'ckpt'}",
                 "diffusion.pixel.channels=[16,32,32,32]", "trainer.batch_size=4", "trainer.max_steps=2",
                 "trainer.val_every_n_steps=1000", "trainer.checkpoint_every_n_steps=2", "validation.max_frames=2",
                 "validation.episodes_per_task=1", "trainer.tracking.wandb=disabled"]) == 0
    return root / "ckpt"


@pytest.fixture(scope="module")
def env():
    from genima.evaluate.env import make_eval_env

    e = make_eval_env("open_drawer", SimConfig(image_size=48, max_steps=6))
    yield e
    e.close()


def _sets(ckpt):
    return checkpoint_sets(None, ckpt, 1)[0]


@pytest.mark.slow
def test_controller_of_the_wrong_kind_is_refused(rgb_controller):
    with pytest.raises(CheckpointMismatch, match=r"inputs \['genima', 'full_context'\].*'rgb'"):
        build_agent(EvalConfig(agent="oracle"), _sets(rgb_controller))
    with pytest.raises(CheckpointMismatch, match=r"'diffusion-policy' controller.*'act'"):
        build_agent(EvalConfig(agent="diffusion-policy"), _sets(rgb_controller))


@pytest.mark.slow
def test_paper_protocol_picks_the_newest_checkpoints(rgb_controller):
    sets = checkpoint_sets(None, rgb_controller, 2)
    assert [s.name for s in sets] == ["step-000001", "step-000002"]
    with pytest.raises(MissingCheckpoint, match="holds 2 checkpoint"):
        checkpoint_sets(None, rgb_controller, 3)


@pytest.mark.slow
def test_drawn_target_agents_refuse_the_wrong_diffusion_or_controller(pixel_diffusion, rgb_controller,
                                                                     sphere_controller):
    with pytest.raises(CheckpointMismatch, match=r"diffusion\.target=susie.*'spheres'"):
        build_agent(EvalConfig(agent="susie"), checkpoint_sets(pixel_diffusion, rgb_controller, 1)[0])
    with pytest.raises(CheckpointMismatch, match="'rgb'"):
        build_agent(EvalConfig(agent="genima"), checkpoint_sets(pixel_diffusion, rgb_controller, 1)[0])


def _episode(env, agent):
    from genima.evaluate.episode import run_episode

    chunks = []
    out = run_episode(env, agent, seed=1_000_000, max_steps=6, execution_horizon=20,
                      on_query=lambda i, c: chunks.append(c))
    return out, chunks


@pytest.mark.slow
def test_act_baseline_acts_in_the_real_env(rgb_controller, env):
    agent = build_agent(EvalConfig(agent="act"), _sets(rgb_controller))
    out, chunks = _episode(env, agent)
    assert out.steps == 6 and out.queries == 2  # chunks of 4 (the controller's chunk size)
    assert chunks[0].shape == (4, 8) and set(np.unique(chunks[0][:, 7])) <= {0.0, 1.0}
    assert out.time_s["controller"] > 0 and "diffusion" not in out.time_s
    assert agent.describe()["controller_inputs"] == "rgb"


@pytest.mark.slow
def test_temporal_ensembling_is_an_evaluation_choice(rgb_controller, env):
    agent = build_agent(EvalConfig(agent="act", temporal_ensemble=True), _sets(rgb_controller))
    out, chunks = _episode(env, agent)
    assert agent.describe()["temporal_ensemble"] is True
    assert out.queries == 6 and all(c.shape == (1, 8) for c in chunks)  # queried every step, one action each
    assert build_agent(EvalConfig(agent="act"), _sets(rgb_controller)).describe()["temporal_ensemble"] is False


@pytest.mark.slow
def test_oracle_draws_ground_truth_targets_deterministically(sphere_controller, env):
    agent = build_agent(EvalConfig(agent="oracle"), _sets(sphere_controller))
    out, _ = _episode(env, agent)
    first = agent.last_targets.copy()
    assert first.shape == (64, 64, 3)  # the controller's 32 px views, tiled
    assert out.time_s["render"] > 0 and out.time_s["controller"] > 0 and out.time_s["expert"] > 0
    _episode(env, agent)
    assert np.array_equal(agent.last_targets, first)  # same seed, same backgrounds and spheres


@pytest.mark.slow
def test_genima_agent_draws_then_controls(pixel_diffusion, sphere_controller, env):
    agent = build_agent(EvalConfig(agent="genima"), checkpoint_sets(pixel_diffusion, sphere_controller, 1)[0])
    out, chunks = _episode(env, agent)
    assert out.queries == 2 and chunks[0].shape == (4, 8)
    assert agent.last_targets.shape == (64, 64, 3) and agent.last_targets.dtype == np.uint8
    assert out.time_s["diffusion"] > 0 and out.time_s["controller"] > 0
    info = agent.describe()
    assert info["diffusion_backend"] == "pixel" and info["diffusion_target"] == "spheres"


@pytest.mark.slow
def test_genima_agent_passes_the_observation_to_a_controller_with_raw_views(pixel_diffusion, tmp_path, env):
    from control.helpers import train_tiny_controller
    from genima.targets.tiling import resize_views

    controller = train_tiny_controller(tmp_path, views=["front", "right_shoulder", "left_shoulder"],
                                       raw_views=["wrist"])
    agent = build_agent(EvalConfig(agent="genima"), checkpoint_sets(pixel_diffusion, controller, 1)[0])
    seen, predict = [], agent.controller.predict

    def spy(views, joints, gripper, goal, observation=None):
        seen.append(observation)
        return predict(views, joints, gripper, goal, observation=observation)

    agent.controller.predict = spy
    observation = env.reset(1_000_000)
    agent.reset(observation.goal)
    chunk = agent.act(observation)
    assert chunk.shape == (4, 8) and agent.describe()["raw_views"] == ["wrist"]
    np.testing.assert_array_equal(seen[0], resize_views(observation.views, 32))


def test_refit_agent_feeds_the_controller_exact_spheres_of_the_configuration_fitted_to_the_drawing(
        pixel_diffusion, sphere_controller, env):
    from genima.agents.controlled import RefitTargetsAgent, sphere_views

    agent = build_agent(EvalConfig(agent="genima-refit"), checkpoint_sets(pixel_diffusion, sphere_controller, 1)[0])
    assert isinstance(agent, RefitTargetsAgent)
    out, chunks = _episode(env, agent)
    assert out.queries == 2 and chunks[0].shape == (4, 8)
    assert all(out.time_s[part] > 0 for part in ("diffusion", "readout", "render", "controller"))
    assert len(out.agent_info["fit_rms_px"]) == out.queries  # the hallucination score, one per query
    obs = env.reset(1_000_001)
    agent.reset(obs.goal)
    views = agent.controller_views(obs)
    fitted = agent.drawing.read(obs, obs.goal, agent)  # the same drawing (same seed), read again
    # the simulator's own kinematics place the spheres where the agent's do: exact spheres, no drawing in them
    exact = sphere_views(agent, obs, env.env.link_poses_of(fitted.joint_positions), fitted.gripper_open, agent.seed)
    assert views.shape == exact.shape and np.array_equal(views, exact)
    assert agent.describe()["K"] == agent.drawing.K and agent.describe()["controller_inputs"] == "genima"


def test_diffusion_compile_reaches_the_agents_denoiser(pixel_diffusion):
    import torch

    sets = checkpoint_sets(pixel_diffusion, None, 1)[0]
    eager = build_agent(EvalConfig(agent="geometric"), sets).drawing.diffusion.backend.unet
    compiled = build_agent(EvalConfig(agent="geometric", diffusion_compile=True),
                           sets).drawing.diffusion.backend.unet
    assert not isinstance(eager, torch._dynamo.eval_frame.OptimizedModule)
    assert isinstance(compiled, torch._dynamo.eval_frame.OptimizedModule)
    weight = compiled.conv_in.weight
    assert weight.is_contiguous(memory_format=torch.channels_last) and not eager.conv_in.weight.is_contiguous(
        memory_format=torch.channels_last)  # the fastest compiled variant of `genima bench pixel`


@pytest.mark.slow
def test_geometric_agent_commands_the_configuration_fitted_to_the_drawing(pixel_diffusion, env):
    from genima.agents.geometric import GeometricAgent

    sets = checkpoint_sets(pixel_diffusion, None, 1)[0]
    agent = build_agent(EvalConfig(agent="geometric"), sets)
    assert isinstance(agent, GeometricAgent) and agent.describe()["K"] == agent.K
    out, chunks = _episode(env, agent)
    assert out.time_s["diffusion"] > 0 and out.time_s["readout"] > 0 and "controller" not in out.time_s
    assert chunks[0].shape == (agent.K, 8)
    assert len(out.agent_info["fit_rms_px"]) == out.queries  # the hallucination score, one per query
    obs = env.reset(1_000_001)
    agent.reset(obs.goal)
    chunk = agent.act(obs)
    fitted = agent.read(obs)  # the same drawing (same seed), read again
    np.testing.assert_allclose(chunk[-1, :7], fitted.joint_positions)  # the chunk ends at the fit
    assert chunk[-1, 7] == float(fitted.gripper_open) and np.all(chunk[:-1, 7] == float(obs.gripper_open))
    with pytest.raises(AgentError, match="cameras"):
        agent.act(dataclasses.replace(obs, intrinsics=None))


@pytest.mark.slow
def test_geometric_agent_runs_from_the_command_line(pixel_diffusion, tmp_path):
    import json

    from genima.cli import main

    out = tmp_path / "eval"
    assert main(["eval", "agent=geometric", "tasks=[open_drawer]", "episodes=1", "workers=0", "videos=0",
                 f"diffusion_checkpoint={pixel_diffusion}", "train_demos=''", f"out_dir={out}",
                 "sim.image_size=48", "sim.max_steps=6"]) == 0
    record = json.loads((out / "episodes" / "open_drawer" / "0000.json").read_text())
    assert record["reason"] != "error" and len(record["agent_info"]["fit_rms_px"]) == record["queries"]
    assert json.loads((out / "eval_info.json").read_text())["tasks"]["open_drawer"]["episodes"] == 1


def test_interpolated_chunk_reaches_the_target_at_its_last_step():
    from genima.agents.geometric import interpolate_chunk

    chunk = interpolate_chunk(np.zeros(7), np.ones(7), True, False, 4)
    np.testing.assert_allclose(chunk[:, 0], [0.25, 0.5, 0.75, 1.0])
    np.testing.assert_array_equal(chunk[:, 7], [1.0, 1.0, 1.0, 0.0])


def test_every_agent_has_one_registry_entry_that_evaluation_accepts():
    from genima.agents import AGENTS, agent_needs
    from genima.evaluate.config import EvalConfig as Config

    for name, spec in AGENTS.items():
        assert spec.build is not None and spec.summary
        Config(agent=name)  # the eval config takes its choices from the registry
    assert agent_needs("expert") == frozenset() and agent_needs("geometric") == {"diffusion"}
    assert agent_needs("genima") == {"diffusion", "controller"} and agent_needs("act") == {"controller"}
    with pytest.raises(AgentError, match="unknown agent 'nope'"):
        agent_needs("nope")


def test_missing_controller_names_the_path(tmp_path):
    with pytest.raises(MissingCheckpoint, match="nowhere"):
        checkpoint_sets(None, tmp_path / "nowhere", 1)
    assert checkpoint_sets(None, None, 3) == [CheckpointSet(name="")]


@pytest.mark.slow
def test_paper_protocol_end_to_end(rgb_controller, tmp_path):
    import json

    from genima.evaluate.rollout import run as evaluate

    out = tmp_path / "eval"
    cfg = EvalConfig(agent="act", tasks=["open_drawer"], episodes=1, workers=0, checkpoints=2, out_dir=str(out),
                     controller_checkpoint=str(rgb_controller), train_demos="", videos=1,
                     sim=SimConfig(image_size=32, max_steps=6))
    assert evaluate(cfg) == 0
    info = json.loads((out / "eval_info.json").read_text())
    assert info["protocol"] == "mean over the newest 2 checkpoints"
    assert set(info["per_checkpoint"]) == {"step-000001", "step-000002"}
    assert info["tasks"]["open_drawer"]["episodes"] == 2  # the same seed once per checkpoint
    for name in ("step-000001", "step-000002"):
        rec = json.loads((out / "episodes" / name / "open_drawer" / "0000.json").read_text())
        assert rec["seed"] == 1_000_000 and rec["checkpoint"] == name and (out / rec["video"]).is_file()


@pytest.mark.slow
def test_a_diffusion_agent_folder_is_one_checkpoint(pixel_diffusion, rgb_controller):
    folder = pixel_diffusion / "checkpoints" / "step-000002"
    assert checkpoint_sets(folder, rgb_controller, 1)[0].diffusion == str(folder)
    with pytest.raises(MissingCheckpoint, match="one checkpoint folder"):
        checkpoint_sets(folder, rgb_controller, 2)


@pytest.mark.slow
def test_oracle_targets_are_the_demonstrations_future_steps(sphere_controller):
    """The oracle's target for step t is what `genima collect` records at min(t+K, T-1) for the same seed."""
    from genima.evaluate.env import make_eval_env
    from genima.sim.collect import run_expert_episode

    seed = 1_000_003
    demo_env = make_eval_env("push_button", SimConfig(image_size=32))
    demo, reason = run_expert_episode(demo_env.env, seed)
    assert demo is not None, reason
    agent = build_agent(EvalConfig(agent="oracle"), _sets(sphere_controller))
    env = make_eval_env("push_button", SimConfig(image_size=32))
    agent.attach(env)
    obs = env.reset(seed)
    agent.reset(obs.goal)
    T = len(demo.joint_positions)
    for t in (0, 10, T - agent.K - 1, T - 3, T + 20):
        poses, grip = agent.target(t)
        tk = min(t + agent.K, T - 1)
        np.testing.assert_allclose(poses, demo.link_poses[tk], atol=1e-6)
        assert grip == bool(demo.gripper_open[tk])
    # planning ahead did not move the episode's own state
    np.testing.assert_array_equal(env.env.physics.joint_positions, obs.joint_positions)


@pytest.mark.slow
def test_bf16_inference_casts_the_diffusion_agent_and_autocasts_the_controller(pixel_diffusion, sphere_controller,
                                                                               env):
    """``eval.precision=bf16`` (the paper profile's ``auto`` on a GPU): the drawn-targets agent still acts."""
    import torch

    sets = checkpoint_sets(pixel_diffusion, sphere_controller, 1)[0]
    agent = build_agent(EvalConfig(agent="genima", precision="bf16"), sets)
    assert agent.controller.autocast_dtype == torch.bfloat16
    assert {p.dtype for p in agent.diffusion.backend.parameters()} == {torch.bfloat16}
    out, chunks = _episode(env, agent)
    assert out.queries == 2 and chunks[0].shape == (4, 8) and np.isfinite(chunks[0]).all()
    assert agent.last_targets.dtype == np.uint8
    auto = build_agent(EvalConfig(agent="genima", precision="auto"), sets)  # on a CPU: fp32
    assert auto.controller.autocast_dtype is None
    assert {p.dtype for p in auto.diffusion.backend.parameters()} == {torch.float32}
