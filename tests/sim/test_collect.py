"""``genima collect``: a valid demos dataset, summary, resume after a kill, determinism, bad input."""

from __future__ import annotations

import os

import numpy as np
import pytest

from genima.constants import LINK_NAMES, VIEW_ORDER
from genima.data.schema import EpisodeKey, demo_arrays
from genima.data.store import EpisodeStore
from genima.fileio import read_json
from genima.sim.collect import run
from genima.sim.config import CollectConfig, SimConfig
from genima.sim.tasks import UnknownTaskError

SIZE = 16


def _cfg(out, **kw) -> CollectConfig:
    base = {"tasks": ["push_button"], "episodes_per_task": 2, "workers": 1, "seed": 7, "out_dir": str(out),
            "sim": SimConfig(image_size=SIZE)}
    base.update(kw)
    return CollectConfig(**base)


def _arrays(root, key):
    return EpisodeStore(root).read(key)[1]


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    assert run(_cfg(out)) == 0
    return out


def test_dataset_follows_the_demos_contract(collected):
    store = EpisodeStore(collected)
    assert store.info.kind == "demos" and store.info.view_order == list(VIEW_ORDER)
    assert len(store.info.cameras) == len(VIEW_ORDER) and store.info.image_size == SIZE
    assert store.keys() == [EpisodeKey("push_button", 0), EpisodeKey("push_button", 1)]
    specs = demo_arrays(len(VIEW_ORDER), SIZE, len(LINK_NAMES))
    ep = store.read_episode(EpisodeKey("push_button", 0))
    for name, spec in specs.items():
        arr = getattr(ep, name)
        lead = () if not spec.per_step else (ep.num_steps,)
        assert arr.shape == (*lead, *spec.shape), name
        assert arr.dtype == np.dtype(spec.dtype), name
    assert ep.success and ep.task == "push_button" and ep.goal and ep.fps == 20
    assert ep.gripper_open[0] == 1 and ep.gripper_open.min() == 0  # the expert closes the gripper
    np.testing.assert_array_equal(ep.actions[-1], ep.actions[-2])  # the final step holds the last target
    summary = read_json(collected / "summary.json")
    assert summary["tasks"]["push_button"]["episodes"] == 2
    assert summary["tasks"]["push_button"]["attempts"] >= summary["tasks"]["push_button"]["successes"] == 2
    assert summary["total"]["episodes"] == 2 and summary["wall_time_s"] > 0
    assert (collected / "config.yaml").is_file()


def test_resume_after_a_kill_redoes_only_the_missing_episode(collected):
    store = EpisodeStore(collected)
    done, lost = store.path(EpisodeKey("push_button", 0)), store.path(EpisodeKey("push_button", 1))
    original = _arrays(collected, EpisodeKey("push_button", 1))
    mtime = os.stat(done).st_mtime_ns
    # a kill during episode 1: its file and record are gone, a temporary file is left behind
    os.unlink(lost)
    os.unlink(collected / "records" / "push_button" / "000001.json")
    (lost.parent / ".000001.h5.tmp-999-abc").write_bytes(b"partial")
    assert run(_cfg(collected)) == 0
    assert os.stat(done).st_mtime_ns == mtime  # untouched
    redone = _arrays(collected, EpisodeKey("push_button", 1))
    for name, arr in original.items():
        np.testing.assert_array_equal(redone[name], arr, err_msg=name)
    assert not list(lost.parent.glob(".*tmp*"))


@pytest.mark.slow
def test_same_seed_same_arrays_with_two_workers(collected, tmp_path):
    assert run(_cfg(tmp_path, workers=2)) == 0
    for index in (0, 1):
        key = EpisodeKey("push_button", index)
        a, b = _arrays(collected, key), _arrays(tmp_path, key)
        assert sorted(a) == sorted(b)
        for name in a:
            np.testing.assert_array_equal(a[name], b[name], err_msg=f"{key} {name}")


def test_unknown_task_is_refused_before_writing(tmp_path):
    with pytest.raises(UnknownTaskError, match=r"valid tasks: .*push_button"):
        run(_cfg(tmp_path / "out", tasks=["push_button", "open_fridge"]))
    assert not (tmp_path / "out").exists()


def test_failed_attempts_are_counted_with_their_reason(tmp_path, monkeypatch):
    from genima.sim import physics as physics_module

    monkeypatch.setattr(physics_module, "MAX_QVEL", 1e-6)  # every attempt "explodes"
    assert run(_cfg(tmp_path, episodes_per_task=1, max_attempts_factor=2)) == 0
    summary = read_json(tmp_path / "summary.json")["tasks"]["push_button"]
    assert summary == {"attempts": 2, "successes": 0, "episodes": 0, "expert_success_rate": 0.0,
                       "failure_reasons": {"unstable simulation": 2}}
    assert EpisodeStore(tmp_path).keys() == []


def test_a_resume_with_another_seed_is_refused_and_the_store_keeps_its_own(collected, tmp_path):
    import shutil

    from genima.identity import StaleOutputs

    out = tmp_path / "demos"
    shutil.copytree(collected, out)
    with pytest.raises(StaleOutputs, match="seed was 7, now 8"):
        run(_cfg(out, seed=8))
    assert EpisodeStore(out).info.extra["collect"]["seed"] == 7


def test_a_resume_with_other_simulator_code_is_refused_and_a_store_without_a_digest_resumes(collected, tmp_path,
                                                                                            monkeypatch):
    import shutil

    import genima.sim.collect
    from genima.data.store import DATASET_FILE
    from genima.fileio import write_json
    from genima.identity import StaleOutputs

    out = tmp_path / "demos"
    shutil.copytree(collected, out)
    recorded = EpisodeStore(out).info.extra["collect"]["code"]
    monkeypatch.setattr(genima.sim.collect, "code_identity", lambda command: "another-version")
    with pytest.raises(StaleOutputs, match=f"code was '{recorded}', now 'another-version'"):
        run(_cfg(out))
    info = read_json(out / DATASET_FILE)
    del info["extra"]["collect"]["code"]  # a store made before code digests were recorded
    write_json(out / DATASET_FILE, info)
    episodes = {f: f.stat().st_mtime_ns for f in (out / "episodes").rglob("*") if f.is_file()}
    assert episodes and run(_cfg(out)) == 0  # taken as made by this code: nothing collected again
    assert {f: f.stat().st_mtime_ns for f in (out / "episodes").rglob("*") if f.is_file()} == episodes
    assert EpisodeStore(out).info.extra["collect"]["code"] == "another-version"


def test_a_lost_episode_file_is_collected_again(collected, tmp_path):
    import shutil

    out = tmp_path / "demos"
    shutil.copytree(collected, out)
    key = EpisodeKey("push_button", 1)
    before = _arrays(out, key)["joint_positions"]
    EpisodeStore(out).path(key).unlink()
    assert run(_cfg(out)) == 0
    np.testing.assert_array_equal(_arrays(out, key)["joint_positions"], before)  # the same seeds, the same demo


def test_an_empty_task_list_is_refused_by_name(tmp_path, capsys):
    from genima.cli import main

    assert main(["collect", "tasks=[]", f"out_dir={tmp_path / 'd'}"]) == 2
    assert "config key 'collect.tasks' is empty" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_an_out_dir_that_cannot_be_written_is_one_line(tmp_path, capsys):
    from genima.cli import main

    (tmp_path / "a_file").write_text("")
    assert main(["collect", "tasks=[push_button]", "episodes_per_task=1", f"out_dir={tmp_path / 'a_file' / 'd'}",
                 "sim.image_size=16"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a_file" in err[0] and "Traceback" not in err[0]


def test_two_shards_into_one_folder_make_the_unsharded_dataset(collected, tmp_path):
    out = tmp_path / "demos"
    for i in range(2):
        assert run(_cfg(out, shard=f"{i}/2")) == 0
    store = EpisodeStore(out)
    assert store.keys() == EpisodeStore(collected).keys()
    for key in store:
        np.testing.assert_array_equal(_arrays(out, key)["joint_positions"], _arrays(collected, key)["joint_positions"])


def test_a_full_disk_is_one_line(tmp_path, capsys, monkeypatch):
    import errno

    from genima.cli import main
    from genima.sim import collect

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "d" / "config.yaml"))

    monkeypatch.setattr(collect, "save_resolved_config", full)
    assert main(["collect", "tasks=[push_button]", "episodes_per_task=1", f"out_dir={tmp_path / 'd'}",
                 "sim.image_size=16", "workers=1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"genima: error: {tmp_path / 'd' / 'config.yaml'}: No space left on device"]


def test_grid_sampled_demonstrations_stand_on_the_grid(tmp_path):
    from genima.sim.placement import grid_placement

    out = tmp_path / "grid"
    assert run(_cfg(out, episodes_per_task=4, pose_sampling="grid")) == 0
    store = EpisodeStore(out)
    for key in store:
        meta, _ = store.read(key)
        assert meta["extra"]["placement"] == pytest.approx(list(grid_placement(key.index, 4)), abs=1e-9)
