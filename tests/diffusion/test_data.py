"""Training pairs of the diffusion agent: tiled frames or untiled views, augmented identically in both images."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from diffusion.diffusion_fakes import make_store
from genima.constants import VIEW_ORDER
from genima.diffusion.data import DiffusionPairs, changed_pixels, flatten_views, moving_frames


def test_untiled_frames_hold_the_four_views_and_flatten_into_single_view_images(tmp_path):
    store = make_store(tmp_path / "d", tiled=False, view_size=16)
    pairs = DiffusionPairs(store, store.keys())
    item = pairs[0]
    assert pairs.size == 16 and item["observation"].shape == (len(VIEW_ORDER), 3, 16, 16)
    assert item["changed"].shape == (len(VIEW_ORDER), 1, 16, 16)
    batch = {"observation": torch.stack([item["observation"]] * 2), "target": torch.stack([item["target"]] * 2),
             "changed": torch.stack([item["changed"]] * 2), "prompt": ["a", "b"]}
    flat = flatten_views(batch)
    assert flat["observation"].shape == (2 * len(VIEW_ORDER), 3, 16, 16)
    assert flat["prompt"] == ["a"] * len(VIEW_ORDER) + ["b"] * len(VIEW_ORDER)
    tiled = make_store(tmp_path / "t", view_size=16)
    assert DiffusionPairs(tiled, tiled.keys())[0]["observation"].shape == (3, 32, 32)
    assert flatten_views(batch | {"observation": batch["observation"][:, 0]})["prompt"] == ["a", "b"]


def test_the_random_crop_moves_observation_and_target_together(tmp_path):
    store = make_store(tmp_path / "d", view_size=16)
    plain = DiffusionPairs(store, store.keys())
    cropped = DiffusionPairs(store, store.keys(), crop_padding=4)
    torch.manual_seed(0)
    moved = 0
    for i in range(8):
        a, b = plain[i], cropped[i]
        shift_obs = not torch.equal(a["observation"], b["observation"])
        shift_tgt = not torch.equal(a["target"], b["target"])
        assert shift_obs == shift_tgt  # never one without the other
        moved += shift_obs
        # the sphere pixels (target differs from observation) keep their place relative to the observation
        assert torch.equal(a["changed"].sum(), b["changed"].sum()) or shift_obs
    assert moved > 0


def test_changed_pixels_count_where_an_observation_differs_from_the_next() -> None:
    obs = np.zeros((3, 4, 5, 3), np.uint8)
    obs[1, 0, :2, 0] = 200  # two pixels change in one channel
    obs[2] = obs[1]
    obs[2, 3, 4] = 5  # below the threshold: sensor noise, not a change
    assert changed_pixels(obs).tolist() == [2, 0]


def test_still_frames_keep_only_the_last_of_their_run_and_only_when_asked(tmp_path: Path) -> None:
    from genima.diffusion.train import build
    from genima.sections import load_config

    store = make_store(tmp_path / "d", view_size=16, episodes=2, steps=8, still=3)  # steps 0-3 look the same
    frames = moving_frames(store, store.keys(), max_changed_pixels=0)
    assert [f.step for f in frames if f.key == store.keys()[0]] == [3, 4, 5, 6, 7]
    assert len(frames) == 5 * len(store.keys())
    assert len(moving_frames(store, store.keys(), max_changed_pixels=10**6)) == len(store.keys())  # all still
    overrides = [f"data={tmp_path / 'd'}", "validation.episodes_per_task=0", f"out_dir={tmp_path / 'run'}"]
    _, every, _ = build(load_config("train_diffusion", overrides=overrides))
    assert len(every) == 8 * len(store.keys())  # the default trains on every frame
    _, moving, _ = build(load_config("train_diffusion", overrides=[*overrides, "still_frames.drop=true",
                                                                    "still_frames.max_changed_pixels=0"]))
    assert [(f.key, f.step) for f in moving.frames] == [(f.key, f.step) for f in frames]
    # the last still frame is the one kept: its target is the furthest ahead of the run
    first = moving[0]
    assert first["step"] == 3 and not torch.equal(first["target"], every[0]["target"])
    assert torch.equal(first["observation"], every[0]["observation"])
