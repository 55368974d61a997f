import numpy as np
import pytest
import torch

from genima.control.normalize import STAT_NAMES, Normalizer, compute_stats
from genima.data.schema import DatasetInfo, EpisodeKey, SchemaError
from genima.data.store import EpisodeStore

from .helpers import make_controller_store


def test_stats_are_computed_over_every_step_of_the_given_episodes(tmp_path):
    store = make_controller_store(tmp_path / "c", episodes=3)
    keys = store.keys()[:2]
    stats = compute_stats(store, keys)
    actions = np.concatenate([store.read(k)[1]["actions"] for k in keys])
    states = np.concatenate([store.read(k)[1]["joint_positions"] for k in keys])
    np.testing.assert_allclose(stats["action_mean"], actions.mean(0))
    np.testing.assert_allclose(stats["action_std"], actions.std(0))
    np.testing.assert_allclose(stats["state_min"], states.min(0))
    np.testing.assert_allclose(stats["state_max"], states.max(0))
    assert set(stats) == set(STAT_NAMES)


def _stats() -> dict[str, np.ndarray]:
    g = np.random.default_rng(0)
    a, s = g.normal(size=(50, 8)), g.normal(size=(50, 7))
    a[:, 7] = g.integers(0, 2, 50)
    a[:, 6] = 0.3  # a joint that never moves
    return {"action_mean": a.mean(0), "action_std": a.std(0), "action_min": a.min(0), "action_max": a.max(0),
            "state_mean": s.mean(0), "state_std": s.std(0), "state_min": s.min(0), "state_max": s.max(0)}


def test_zscore_leaves_gripper_alone_and_inverts_exactly():
    n = Normalizer(_stats(), "zscore")
    a = torch.randn(3, 5, 8)
    a[..., 7] = 1.0
    z = n.action(a)
    assert torch.equal(z[..., 7], a[..., 7])
    torch.testing.assert_close(n.unaction(z), a)
    assert torch.isfinite(z).all()  # the constant joint is not divided by ~0


def test_minmax_maps_the_data_range_to_minus_one_one():
    stats = _stats()
    n = Normalizer(stats, "minmax")
    lo, hi = torch.tensor(stats["action_min"]).float(), torch.tensor(stats["action_max"]).float()
    out_lo, out_hi = n.action(lo), n.action(hi)
    moving = torch.arange(8) != 6
    torch.testing.assert_close(out_lo[moving], -torch.ones(7))
    torch.testing.assert_close(out_hi[moving], torch.ones(7))
    assert out_lo[6] == 0.0  # constant dimension maps to its centre
    x = torch.randn(4, 8)
    torch.testing.assert_close(n.unaction(n.action(x)), x)


@pytest.mark.parametrize("mode", ["zscore", "minmax"])
def test_stats_survive_a_state_dict_round_trip(mode, tmp_path):
    stats = _stats()
    torch.save(Normalizer(stats, mode).state_dict(), tmp_path / "n.pt")
    zeros = {k: np.zeros_like(v) for k, v in stats.items()}
    loaded = Normalizer(zeros, mode)
    loaded.load_state_dict(torch.load(tmp_path / "n.pt"))
    for k, v in loaded.stats().items():
        np.testing.assert_allclose(v, stats[k], rtol=1e-6)


def test_bad_action_shape_names_the_episode(tmp_path):
    store = EpisodeStore.create(tmp_path / "c", DatasetInfo(kind="controller_samples", fps=20))
    store.write(EpisodeKey("t", 0), {"goal": "g"}, {"actions": np.zeros((3, 6)), "joint_positions": np.zeros((3, 7))})
    with pytest.raises(SchemaError, match=r"t/000000.*'actions'"):
        compute_stats(store, store.keys())
