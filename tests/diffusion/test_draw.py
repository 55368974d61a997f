"""`genima draw`: the diffusion agent's drawings of every rendered training frame, as controller samples."""

from __future__ import annotations

import numpy as np
import pytest

from genima.cli import main
from genima.control.train import check_drawn_source
from genima.data.schema import EpisodeKey, SchemaError
from genima.data.store import EpisodeStore
from genima.diffusion.agent import DiffusionAgent
from genima.seeding import derive_seed
from genima.targets.synthetic import write_synthetic_demos
from genima.targets.tiling import resize_views, tile


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Synthetic demos, `genima render` (diffusion + controller at 32 px) and a 2-step tiny pixel model."""
    root = tmp_path_factory.mktemp("draw")
    write_synthetic_demos(root / "demos", episodes=2, num_steps=7, image_size=48)
    assert main(["render", f"demos={root / 'demos'}", f"out_dir={root / 'targets'}", "K=3", "view_size=32",
                 "workers=1", "variants=[diffusion,controller]"]) == 0
    assert main(["train", "diffusion", f"data={root / 'targets'}", f"out_dir={root / 'ckpt'}",
                 "diffusion.pixel.channels=[16,32,32,32]", "trainer.batch_size=4", "trainer.max_steps=2",
                 "trainer.val_every_n_steps=1000", "trainer.checkpoint_every_n_steps=2", "validation.max_frames=2",
                 "validation.episodes_per_task=1", "trainer.tracking.wandb=disabled"]) == 0
    return root


def _draw(root, out, *extra: str) -> int:
    return main(["draw", f"data={root / 'targets'}", f"checkpoint={root / 'ckpt'}", f"out_dir={out}", *extra])


def test_each_step_holds_what_the_genima_agent_draws_on_that_observation(trained, tmp_path):
    out = tmp_path / "drawn"
    assert _draw(trained, out, "batch_size=1") == 0
    drawn, controller = EpisodeStore(out), EpisodeStore(trained / "targets" / "controller")
    demos = EpisodeStore(trained / "demos")
    assert drawn.keys() == controller.keys() and drawn.info.extra["variant"] == "controller_drawn"
    agent = DiffusionAgent.load(trained / "ckpt")
    key = EpisodeKey("reach_target", 1)
    meta, arrays = drawn.read(key)
    _, rendered = controller.read(key)
    _, demo = demos.read(key)
    for name in ("joint_positions", "gripper_open", "actions"):
        np.testing.assert_array_equal(arrays[name], rendered[name])
    assert arrays["views"].shape == rendered["views"].shape and not np.array_equal(arrays["views"], rendered["views"])
    for t in (0, 4):  # the closed-loop agent's path: tile the resized camera views, draw, untile, resize
        observation = tile(resize_views(demo["rgb"][t], agent.view_size))
        seed = derive_seed(0, "draw", str(key), t) % (2**31)
        expected = agent.draw_targets(observation, meta["goal"], seed=seed, task=meta["task"])
        np.testing.assert_array_equal(arrays["views"][t], resize_views(expected, 32))


def test_a_rerun_redraws_only_missing_episodes_and_other_settings_are_refused(trained, tmp_path, monkeypatch,
                                                                              capsys):
    out = tmp_path / "drawn"
    assert _draw(trained, out, "episodes_per_task=1") == 0
    store = EpisodeStore(out)
    assert store.keys() == [EpisodeKey("reach_target", 0)]
    first = store.read(store.keys()[0])[1]["views"]
    mtime = store.path(store.keys()[0]).stat().st_mtime_ns
    assert _draw(trained, out) == 0  # all episodes now: the first is kept, the second drawn
    assert len(EpisodeStore(out)) == 2 and store.path(store.keys()[0]).stat().st_mtime_ns == mtime
    np.testing.assert_array_equal(EpisodeStore(out).read(store.keys()[0])[1]["views"], first)
    assert _draw(trained, out, "seed=1") != 0
    assert f"{out}: drawn earlier with other settings" in capsys.readouterr().err
    assert len(EpisodeStore(out)) == 2
    monkeypatch.setenv("GENIMA_ON_STALE", "replace")
    assert _draw(trained, out, "seed=1", "episodes_per_task=1") == 0
    assert len(EpisodeStore(out)) == 1


def test_controller_refuses_drawings_of_other_data(trained, tmp_path):
    out = tmp_path / "drawn"
    assert _draw(trained, out, "episodes_per_task=1") == 0
    check_drawn_source(out, trained / "targets")
    with pytest.raises(SchemaError, match=r"was drawn from .*targets, not from data=.*elsewhere"):
        check_drawn_source(out, tmp_path / "elsewhere")


def test_a_missing_render_variant_is_named(trained, tmp_path, capsys):
    assert main(["draw", f"data={tmp_path}", f"checkpoint={trained / 'ckpt'}", f"out_dir={tmp_path / 'o'}"]) != 0
    assert f"{tmp_path / 'diffusion'}" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_the_drawings_do_not_depend_on_the_number_of_workers(trained, tmp_path):
    assert _draw(trained, tmp_path / "one", "workers=1") == 0
    assert _draw(trained, tmp_path / "two", "workers=2") == 0
    one, two = EpisodeStore(tmp_path / "one"), EpisodeStore(tmp_path / "two")
    assert one.keys() == two.keys()
    for key in one:
        np.testing.assert_array_equal(one.read(key)[1]["views"], two.read(key)[1]["views"])


def test_an_episode_missing_from_the_diffusion_pairs_is_named_before_any_drawing(trained, tmp_path, capsys):
    import shutil

    shutil.copytree(trained / "targets", tmp_path / "targets")
    pairs = EpisodeStore(tmp_path / "targets" / "diffusion")
    pairs.path(EpisodeKey("reach_target", 1)).unlink()
    out = tmp_path / "drawn"
    assert main(["draw", f"data={tmp_path / 'targets'}", f"checkpoint={trained / 'ckpt'}", f"out_dir={out}"]) != 0
    assert "episodes ['reach_target/000001'] are missing" in capsys.readouterr().err
    assert not out.exists()
