"""`genima draw` on a real collected and rendered episode with a real (2-step) pixel model: the controller's
training samples with the model's own drawings, which a controller then trains on."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from genima.cli import main
from genima.data.store import EpisodeStore
from genima.diffusion.agent import DiffusionAgent
from genima.diffusion.module import as_views
from genima.seeding import derive_seed
from genima.targets.tiling import resize_views

pytestmark = pytest.mark.slow

TRAIN = ["diffusion.pixel.channels=[16,32,32,32]", "trainer.batch_size=4", "trainer.val_every_n_steps=1000",
         "trainer.checkpoint_every_n_steps=2", "validation.max_frames=2", "validation.episodes_per_task=1",
         "trainer.tracking.wandb=disabled"]


def _train(root: Path, name: str, steps: int) -> Path:
    out = root / name
    assert main(["train", "diffusion", f"data={root / 'targets'}", f"out_dir={out}", f"trainer.max_steps={steps}",
                 *TRAIN]) == 0
    return out


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    """One push_button demonstration rendered as diffusion pairs and controller samples, and a pixel model."""
    root = tmp_path_factory.mktemp("draw")
    assert main(["collect", f"out_dir={root / 'demos'}", "episodes_per_task=1", "workers=1",
                 "tasks=[push_button]"]) == 0
    assert main(["render", f"demos={root / 'demos'}", f"out_dir={root / 'targets'}",
                 "variants=[diffusion,controller]", "workers=1"]) == 0
    _train(root, "pixel", 2)
    return root


def _draw(root: Path, out: str, *args: str) -> int:
    return main(["draw", f"data={root / 'targets'}", f"checkpoint={root / 'pixel'}", f"out_dir={root / out}",
                 "batch_size=8", *args])


def test_drawn_samples_are_the_models_drawings_beside_the_demonstrations_state(rendered: Path) -> None:
    assert _draw(rendered, "drawn", "workers=0") == 0
    source, drawn = EpisodeStore(rendered / "targets" / "controller"), EpisodeStore(rendered / "drawn" / "controller")
    pairs = EpisodeStore(rendered / "targets" / "diffusion")
    assert drawn.info.kind == "controller_samples" and drawn.keys() == source.keys()
    assert drawn.info.extra["render"] == source.info.extra["render"]  # the oracle's spheres stay the training data's
    key = source.keys()[0]
    _, got = drawn.read(key)
    _, want = source.read(key)
    for name in ("joint_positions", "gripper_open", "actions"):
        np.testing.assert_array_equal(got[name], want[name])
    assert got["views"].shape == want["views"].shape and got["views"].dtype == np.uint8
    assert not np.array_equal(got["views"], want["views"])  # drawn, not the rendered spheres

    agent = DiffusionAgent.load(rendered / "pixel")  # what the Genima agent draws on the same observations
    meta, arrays = pairs.read(key)
    obs = arrays["observation"][:8]
    expected = as_views(agent.draw_tiled(obs, [meta["prompt"]] * len(obs), None,
                                         derive_seed(0, "draw", key, 0) % 2**31), len(obs))
    np.testing.assert_array_equal(got["views"][:8], resize_views(expected, want["views"].shape[2]))


def test_workers_draw_the_same_bytes_and_a_rerun_resumes(rendered: Path) -> None:
    if not (rendered / "drawn" / "controller").is_dir():
        assert _draw(rendered, "drawn", "workers=0") == 0
    assert _draw(rendered, "drawn_w2", "workers=2") == 0
    one, two = EpisodeStore(rendered / "drawn" / "controller"), EpisodeStore(rendered / "drawn_w2" / "controller")
    key = one.keys()[0]
    np.testing.assert_array_equal(one.read(key)[1]["views"], two.read(key)[1]["views"])
    path = two.path(key)
    before = os.stat(path).st_mtime_ns
    assert _draw(rendered, "drawn_w2", "workers=2") == 0
    assert os.stat(path).st_mtime_ns == before  # every episode already drawn: nothing rewritten


def test_new_weights_are_another_run_and_a_controller_trains_on_the_drawings(rendered: Path, monkeypatch) -> None:
    from control.helpers import train_tiny_controller
    from genima.identity import ON_STALE_ENV

    monkeypatch.setenv(ON_STALE_ENV, "error")  # restored after the test; --on-stale below sets it

    assert _draw(rendered, "drawn_retrained", "workers=0") == 0
    other = _train(rendered, "pixel_more", 4)
    args = ["draw", f"data={rendered / 'targets'}", f"checkpoint={other}", f"out_dir={rendered / 'drawn_retrained'}",
            "batch_size=8", "workers=0"]
    assert main(args) == 2  # refused: the folder holds another model's drawings
    assert main([args[0], "--on-stale", "replace", *args[1:]]) == 0
    ckpt = train_tiny_controller(rendered, "genima", steps=1, data=rendered / "drawn_retrained")
    assert any(ckpt.rglob("*.safetensors"))


def test_bad_input_gets_one_line_naming_the_path(rendered: Path, tmp_path: Path, capsys) -> None:
    assert main(["draw", f"data={tmp_path}", f"checkpoint={rendered / 'pixel'}", f"out_dir={tmp_path / 'o'}"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(tmp_path / "diffusion") in err[0]
    assert not (tmp_path / "o").exists()
