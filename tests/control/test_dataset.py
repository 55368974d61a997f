import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from genima.control.config import AugmentConfig
from genima.control.dataset import ControllerDataset
from genima.data.language import HashedTextEncoder
from genima.data.schema import DatasetInfo, EpisodeKey, SchemaError
from genima.data.store import EpisodeStore
from genima.data.windows import action_chunk

from .helpers import GOALS, make_controller_store


def _embeddings() -> dict[str, np.ndarray]:
    return dict(zip(GOALS, HashedTextEncoder(16).encode(list(GOALS)), strict=True))


def test_one_window_per_step_of_every_episode(controller_store):
    ds = ControllerDataset(controller_store.root, controller_store.keys(), 4, _embeddings())
    assert len(ds) == 3 * 10
    assert ds.num_views == 4 and ds.view_size == 32


def test_window_at_episode_end_is_padded_and_masked(controller_store):
    key = controller_store.keys()[1]
    ds = ControllerDataset(controller_store.root, [key], 4, _embeddings())
    _, arrays = controller_store.read(key)
    item = ds[8]  # step 8 of 10: two real actions, two padded
    assert item["mask"].tolist() == [True, True, False, False]
    np.testing.assert_allclose(item["actions"].numpy(), arrays["actions"][[8, 9, 9, 9]], rtol=1e-6)
    chunk, _ = action_chunk(arrays["actions"], 8, 4)
    np.testing.assert_allclose(item["actions"].numpy(), chunk, rtol=1e-6)
    np.testing.assert_allclose(item["joints"].numpy(), arrays["joint_positions"][8], rtol=1e-6)
    assert item["gripper"] == float(arrays["gripper_open"][8])
    np.testing.assert_allclose(item["views"].numpy(), arrays["views"][8].transpose(0, 3, 1, 2) / 255.0, atol=1e-7)
    np.testing.assert_array_equal(item["language"].numpy(), _embeddings()[GOALS[1]])


def test_workers_open_their_own_readers_and_batches_match_in_process(controller_store):
    ds = ControllerDataset(controller_store.root, controller_store.keys(), 4, _embeddings())
    ds[0]  # parent opens readers; workers must not reuse them
    main = next(iter(DataLoader(ds, batch_size=6, shuffle=False)))
    worker = next(iter(DataLoader(ds, batch_size=6, shuffle=False, num_workers=2)))
    for k in main:
        assert torch.equal(main[k], worker[k]), k


def test_augmentations_apply_to_views_only(controller_store):
    torch.manual_seed(0)
    plain = ControllerDataset(controller_store.root, controller_store.keys(), 4, _embeddings())
    aug = ControllerDataset(controller_store.root, controller_store.keys(), 4, _embeddings(), AugmentConfig())
    a, b = plain[3], aug[3]
    assert not torch.equal(a["views"], b["views"])
    assert torch.equal(a["actions"], b["actions"]) and torch.equal(a["joints"], b["joints"])


def test_other_dataset_kinds_and_missing_arrays_are_refused(tmp_path):
    EpisodeStore.create(tmp_path / "d", DatasetInfo(kind="demos", fps=20))
    with pytest.raises(SchemaError, match="kind is 'demos'"):
        ControllerDataset(tmp_path / "d", [], 4, {})
    store = make_controller_store(tmp_path / "c", episodes=1)
    store.write(EpisodeKey("broken", 0), {"goal": "g"}, {"views": np.zeros((2, 4, 8, 8, 3), np.uint8)})
    with pytest.raises(SchemaError, match=r"broken/000000: missing arrays \['joint_positions'"):
        ControllerDataset(store.root, store.keys(), 4, _embeddings())


def test_mixed_view_sizes_are_refused(tmp_path):
    make_controller_store(tmp_path / "c", episodes=1, size=32)
    store = EpisodeStore(tmp_path / "c")
    other = make_controller_store(tmp_path / "o", episodes=1, size=16)
    meta, arrays = other.read(other.keys()[0])
    store.write(EpisodeKey("open_drawer", 7), meta, arrays)
    with pytest.raises(SchemaError, match="open_drawer/000007: views of shape"):
        ControllerDataset(store.root, store.keys(), 4, _embeddings())


def _drawn_copy(store: EpisodeStore, root, keys, value: int = 7) -> EpisodeStore:
    """A `genima draw`-shaped store holding ``keys`` of ``store`` with every view pixel set to ``value``."""
    drawn = EpisodeStore.create(root, DatasetInfo(kind="controller_samples", fps=20, image_size=store.info.image_size,
                                                  extra={"variant": "controller_drawn"}))
    for key in keys:
        meta, arrays = store.read(key)
        drawn.write(key, meta, {**arrays, "views": np.full_like(arrays["views"], value)})
    return drawn


def test_drawn_views_replace_the_rendered_ones_in_a_share_of_the_windows(controller_store, tmp_path):
    keys = controller_store.keys()
    drawn = _drawn_copy(controller_store, tmp_path / "drawn", keys[:1])
    always = ControllerDataset(controller_store.root, keys, 4, _embeddings(), drawn_root=drawn.root, drawn_fraction=1.0)
    assert always.drawn.tolist() == [True, False, False]
    _, arrays = controller_store.read(keys[1])
    for i in range(10):  # episode 0 (drawn): always the drawing, with its own actions
        item = always[i]
        assert torch.allclose(item["views"], torch.full_like(item["views"], 7 / 255))
        np.testing.assert_allclose(item["actions"].numpy(), action_chunk(controller_store.read(keys[0])[1]["actions"],
                                                                         i, 4)[0], rtol=1e-6)
    np.testing.assert_allclose(always[13]["views"].numpy(), arrays["views"][3].transpose(0, 3, 1, 2) / 255.0,
                               atol=1e-7)  # episode 1 (not drawn): the rendered views

    torch.manual_seed(0)
    half = ControllerDataset(controller_store.root, keys, 4, _embeddings(), drawn_root=drawn.root, drawn_fraction=0.5)
    picked = [bool((half[i % 10]["views"] == 7 / 255).all()) for i in range(200)]
    assert 70 < sum(picked) < 130
    never = ControllerDataset(controller_store.root, keys, 4, _embeddings(), drawn_root=drawn.root, drawn_fraction=0.0)
    assert not any(bool((never[i]["views"] == 7 / 255).all()) for i in range(10))


def test_drawn_store_that_does_not_match_is_refused(controller_store, tmp_path):
    keys = controller_store.keys()
    with pytest.raises(SchemaError, match="not a `genima draw` output"):
        ControllerDataset(controller_store.root, keys, 4, _embeddings(), drawn_root=controller_store.root)
    other = make_controller_store(tmp_path / "other", episodes=1, steps=6, size=32)
    bad = _drawn_copy(other, tmp_path / "bad", other.keys())
    with pytest.raises(SchemaError, match=r"episode open_drawer/0+: drawn views \(6, 4, 32, 32, 3\)"):
        ControllerDataset(controller_store.root, keys, 4, _embeddings(), drawn_root=bad.root)
    elsewhere = _drawn_copy(controller_store, tmp_path / "elsewhere", [])
    meta, arrays = controller_store.read(keys[0])
    elsewhere.write(EpisodeKey("push_button", 0), meta, arrays)
    with pytest.raises(SchemaError, match="none of the training episodes"):
        ControllerDataset(controller_store.root, keys, 4, _embeddings(), drawn_root=elsewhere.root)
