"""`genima train diffusion` with the pixel backend end to end: checkpoints, resume, agent, bad input."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from genima.cli import main
from genima.data.store import EpisodeStore
from genima.diffusion.agent import AgentInputError, DiffusionAgent

SMALL = ["diffusion.pixel.channels=[16,32,32,32]", "trainer.batch_size=4", "trainer.val_every_n_steps=2",
         "trainer.checkpoint_every_n_steps=2", "validation.max_frames=4", "validation.episodes_per_task=1",
         "trainer.tracking.wandb=disabled"]


def train(data: Path, out: Path, *extra: str) -> int:
    return main(["train", "diffusion", f"data={data}", f"out_dir={out}", *SMALL, *extra])


@pytest.fixture(scope="module")
def trained(pairs_root: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pixel_run")
    assert train(pairs_root, out, "trainer.max_steps=4") == 0
    return out


@pytest.mark.slow
def test_training_writes_checkpoints_diffusers_folders_metrics_and_images(trained: Path) -> None:
    ck = trained / "checkpoints"
    for name in ("step-000002", "step-000004", "last"):
        assert (ck / f"{name}.ckpt").is_file()
        assert (ck / name / "unet" / "config.json").is_file()  # diffusers save_pretrained form
        meta = json.loads((ck / name / "genima_diffusion.json").read_text())
        assert meta["backend"] == "pixel" and meta["view_size"] == 32
    assert os.readlink(ck / "last") == "step-000004" and os.readlink(ck / "last.ckpt") == "step-000004.ckpt"
    metrics = json.loads((trained / "metrics.json").read_text())
    assert metrics["step"] == 4
    for key in ("train/loss", "val/loss", "val/centre_error_px", "val/detection_rate", "val/gripper_accuracy"):
        assert np.isfinite(metrics[key]), key
    assert (trained / "val_images" / "step-000004.png").is_file()
    assert (trained / "config.yaml").is_file()
    held = meta["held_out_episodes"]
    assert sorted(held) == ["open_drawer/000002", "push_button/000002"]  # last episode of each task


@pytest.mark.slow
def test_resume_continues_from_last_checkpoint(trained: Path, pairs_root: Path, tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "run"
    shutil.copytree(trained, out, symlinks=True)
    before = torch.load(out / "checkpoints" / "last.ckpt", weights_only=True)
    assert train(pairs_root, out, "trainer.max_steps=6") == 0
    after = torch.load(out / "checkpoints" / "last.ckpt", weights_only=True)
    assert before["global_step"] == 4 and after["global_step"] == 6
    assert "ema" in after and json.loads((out / "metrics.json").read_text())["step"] == 6


@pytest.mark.slow
def test_a_longer_run_on_other_data_starts_afresh(pairs_root: Path, tmp_path: Path) -> None:
    """The same config and data path, but the render's episodes changed: the checkpoints are moved aside and
    the model trains from step 0, instead of resuming the one trained on the old data."""
    import shutil

    data, out = tmp_path / "render", tmp_path / "run"
    shutil.copytree(pairs_root, data)
    assert train(data, out, "trainer.max_steps=4") == 0
    EpisodeStore(data / "diffusion").update_extra(render={"seed": 1})  # rendered again, another way
    assert train(data, out, "trainer.max_steps=6") == 0
    assert {p.name for p in (out / "checkpoints.stale-0").glob("step-*.ckpt")} == {"step-000002.ckpt",
                                                                                   "step-000004.ckpt"}
    assert {p.name for p in (out / "checkpoints").glob("step-*.ckpt")} == {"step-000002.ckpt", "step-000004.ckpt",
                                                                            "step-000006.ckpt"}
    assert torch.load(out / "checkpoints" / "step-000002.ckpt", weights_only=True)["global_step"] == 2


@pytest.mark.slow
def test_same_seed_same_weights_and_a_resumed_run_equals_an_uninterrupted_one(pairs_root: Path, tmp_path: Path) -> None:
    """Bit for bit on CPU: the module is built after seeding, and a resumed run continues the same streams."""
    def weights(out: Path, *extra: str) -> dict[str, torch.Tensor]:
        assert train(pairs_root, out, "trainer.seed=3", "trainer.val_every_n_steps=3",
                     "trainer.checkpoint_every_n_steps=3", "validation.images=0", *extra) == 0
        state = torch.load(out / "checkpoints" / "last.ckpt", weights_only=True)
        return {**state["state_dict"], **{f"ema.{i}": t for i, t in enumerate(state["ema"]["shadow_params"])}}

    def same(a: dict, b: dict) -> bool:
        return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)

    assert same(weights(tmp_path / "first", "trainer.max_steps=2"), weights(tmp_path / "second", "trainer.max_steps=2"))
    straight = weights(tmp_path / "straight", "trainer.max_steps=6")
    weights(tmp_path / "resumed", "trainer.max_steps=3")
    assert same(weights(tmp_path / "resumed", "trainer.max_steps=6"), straight)


@pytest.mark.slow
def test_agent_draws_untiled_views_deterministically(trained: Path, pairs_root: Path) -> None:
    agent = DiffusionAgent.load(trained)
    store = EpisodeStore(pairs_root / "diffusion")
    with store.open(store.keys()[0]) as r:
        obs, goal, task = r["observation"][0], r.meta["goal"], r.meta["task"]
    views = agent.draw_targets(obs, goal, seed=7)
    assert views.shape == (4, 32, 32, 3) and views.dtype == np.uint8
    assert np.array_equal(views, agent.draw_targets(obs, goal, seed=7))
    assert not np.array_equal(views, agent.draw_targets(obs, goal, seed=8))
    assert agent.draw_targets(obs, goal, task=task, steps=3, seed=7).shape == (4, 32, 32, 3)
    # also loadable from a periodic checkpoint folder and from its .ckpt path
    assert DiffusionAgent.load(trained / "checkpoints" / "step-000002.ckpt").view_size == 32
    with pytest.raises(AgentInputError, match="untiled"):
        agent.draw_targets(np.zeros((4, 32, 32, 3), np.uint8), goal)
    with pytest.raises(AgentInputError, match="shape"):
        agent.draw_targets(np.zeros((128, 128, 3), np.uint8), goal)
    with pytest.raises(AgentInputError, match="not a training goal"):
        agent.draw_targets(obs, "juggle three balls")


@pytest.mark.slow
def test_compiled_agent_draws_what_the_eager_agent_draws(trained: Path, pairs_root: Path) -> None:
    """``diffusion.compile`` / ``DiffusionAgent.load(compile=True)``: torch.compile (inductor) of the denoiser."""
    store = EpisodeStore(pairs_root / "diffusion")
    with store.open(store.keys()[0]) as r:
        obs, goal = r["observation"][0], r.meta["goal"]
    eager = DiffusionAgent.load(trained).draw_targets(obs, goal, steps=2, seed=3)
    compiled = DiffusionAgent.load(trained, compile=True)
    assert isinstance(compiled.backend.unet, torch._dynamo.eval_frame.OptimizedModule)
    views = compiled.draw_targets(obs, goal, steps=2, seed=3)
    # same sampler noise; fused kernels may round differently, so allow a grey level or two
    assert np.abs(views.astype(int) - eager.astype(int)).max() <= 2


@pytest.mark.slow
def test_susie_target_trains_on_the_susie_store_in_bf16_with_accumulation(pairs_root: Path, tmp_path: Path) -> None:
    assert train(pairs_root, tmp_path / "susie", "trainer.max_steps=2", "diffusion.target=susie",
                 "trainer.precision=bf16-mixed", "trainer.accumulate_grad_batches=2") == 0
    meta = json.loads((tmp_path / "susie" / "checkpoints" / "last" / "genima_diffusion.json").read_text())
    assert meta["target"] == "susie" and meta["data"].endswith("susie")


def test_bad_data_gives_one_line_errors(pairs_root: Path, tmp_path: Path, capsys) -> None:
    assert train(tmp_path / "nothing", tmp_path / "o", "trainer.max_steps=1") != 0
    assert "genima render" in capsys.readouterr().err
    assert main(["train", "diffusion", f"data={pairs_root / 'susie'}", f"out_dir={tmp_path / 'o'}",
                 "trainer.max_steps=1"]) != 0  # a susie store is not a spheres store
    assert "kind 'susie_pairs'" in capsys.readouterr().err
    assert not (tmp_path / "o" / "checkpoints").exists()


def test_non_finite_loss_is_skipped(pairs_root: Path) -> None:
    from genima.diffusion.train import build
    from genima.sections import load_config

    cfg = load_config("train_diffusion", overrides=[f"data={pairs_root}", *SMALL[:1]])
    build_module, train_set, _ = build(cfg)
    module = build_module()
    batch = torch.utils.data.default_collate([train_set[0], train_set[1]])
    assert module.training_step(batch, 0) is not None
    batch["observation"][0, 0, 0, 0] = float("nan")
    assert module.training_step(batch, 1) is None


@pytest.mark.slow
def test_untiled_model_is_trained_and_sampled_on_single_views(tmp_path: Path, capsys) -> None:
    """The tiling ablation (paper Fig. 4): with ``render.tiled=false`` every view is its own generation, in
    training, in validation, in `genima eval targets` and in the agent."""
    from diffusion.diffusion_fakes import make_store
    from genima.constants import VIEW_ORDER
    from genima.diffusion.backends.pixel import PixelBackend

    make_store(tmp_path / "targets" / "diffusion", tiled=False)
    seen: list[tuple[int, ...]] = []
    original = PixelBackend.training_loss

    def spy(self, batch):
        seen.append(tuple(batch["observation"].shape))
        return original(self, batch)

    PixelBackend.training_loss = spy
    try:
        assert train(tmp_path / "targets", tmp_path / "run", "trainer.max_steps=2") == 0
    finally:
        PixelBackend.training_loss = original
    assert seen and all(shape[1:] == (3, 32, 32) and shape[0] % len(VIEW_ORDER) == 0 for shape in seen)
    meta = json.loads((tmp_path / "run" / "checkpoints" / "last" / "genima_diffusion.json").read_text())
    assert meta["tiled"] is False and meta["image_size"] == meta["view_size"] == 32
    agent = DiffusionAgent.load(tmp_path / "run")
    assert agent.image_size == 32
    store = EpisodeStore(tmp_path / "targets" / "diffusion")
    with store.open(store.keys()[0]) as r:
        views, prompt = r["observation"][0], r.meta["prompt"]
    drawn = agent.draw_views(views, prompt)
    assert drawn.shape == (len(VIEW_ORDER), 32, 32, 3) and drawn.dtype == np.uint8
    out = tmp_path / "eval_targets"
    args = ["eval", "targets", f"data={tmp_path / 'targets'}", f"checkpoint={tmp_path / 'run'}", f"out_dir={out}",
            "max_frames=2", "images=1"]
    assert main(args) != 0  # the fake store has no demonstrations behind it for the fit score
    assert "fit=true needs the demonstrations" in capsys.readouterr().err
    assert main([*args, "fit=false"]) == 0
    assert json.loads((out / "target_accuracy.json").read_text())["frames"] == 2
