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


def test_raw_views_follow_the_views_and_come_from_the_raw_store(tmp_path):
    drawn = make_controller_store(tmp_path / "drawn", seed=0)
    raw = make_controller_store(tmp_path / "raw", seed=1)
    ds = ControllerDataset(drawn.root, drawn.keys(), 4, _embeddings(), views=[1, 2, 3], raw_root=raw.root,
                           raw_views=[0])
    assert ds.num_views == 4
    key = drawn.keys()[1]
    item = ds[10 + 3]  # episode 1, step 3
    views = np.concatenate([drawn.read(key)[1]["views"][3][[1, 2, 3]], raw.read(key)[1]["views"][3][[0]]])
    np.testing.assert_allclose(item["views"].numpy(), views.transpose(0, 3, 1, 2) / 255.0, atol=1e-7)
    np.testing.assert_array_equal(item["actions"].numpy(), ControllerDataset(drawn.root, drawn.keys(), 4,
                                                                             _embeddings())[13]["actions"].numpy())


def test_a_raw_store_of_other_episodes_or_steps_is_refused_by_episode(tmp_path):
    drawn = make_controller_store(tmp_path / "drawn", episodes=3)
    fewer = make_controller_store(tmp_path / "fewer", episodes=2)
    with pytest.raises(SchemaError, match="no episode open_drawer/000002"):
        ControllerDataset(drawn.root, drawn.keys(), 4, _embeddings(), raw_root=fewer.root, raw_views=[0])
    shorter = make_controller_store(tmp_path / "shorter", episodes=3, steps=7)
    with pytest.raises(SchemaError, match=r"open_drawer/000000: raw views of shape \(7, 4, 32, 32, 3\)"):
        ControllerDataset(drawn.root, drawn.keys(), 4, _embeddings(), raw_root=shorter.root, raw_views=[0])
