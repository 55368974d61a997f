"""``genima import lerobot``: a genima export comes back exactly; another dataset comes in as a recording; what
the reader cannot take is refused by name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from data.helpers import make_demos
from genima.cli import main
from genima.data.store import EpisodeStore
from genima.lerobot.config import ExportLerobotConfig, ImportLerobotConfig
from genima.lerobot.export import export
from genima.lerobot.importer import import_dataset
from genima.lerobot.layout import LerobotFormatError


@pytest.fixture
def exported(tmp_path: Path) -> tuple[Path, Path]:
    make_demos(tmp_path / "demos", tasks=("open_drawer", "push_button"), episodes=2, steps=5, size=16)
    out = export(ExportLerobotConfig(demos=str(tmp_path / "demos"), out_dir=str(tmp_path / "lr"),
                                     data_file_mb=1e-6))  # one data file per episode: the reader follows them
    return tmp_path / "demos", out


def test_a_round_trip_is_exact(exported: tuple[Path, Path], tmp_path: Path) -> None:
    demos, lr = exported
    assert main(["import", "lerobot", f"dataset={lr}", f"out_dir={tmp_path / 'back'}"]) == 0
    a, b = EpisodeStore(demos), EpisodeStore(tmp_path / "back")
    assert b.info == a.info and list(b) == list(a)
    for key in a:
        with a.open(key) as ra, b.open(key) as rb:
            assert rb.meta == ra.meta
            assert rb.names() == ra.names()
            for name in ra.names():
                x, y = ra[name][()], rb[name][()]
                assert x.dtype == y.dtype and np.array_equal(x, y), f"{key} {name}"
                assert ra[name].attrs.get("per_step", True) == rb[name].attrs.get("per_step", True)


def test_another_labs_dataset_comes_in_as_a_recording(exported: tuple[Path, Path], tmp_path: Path) -> None:
    demos, lr = exported
    (lr / "meta/genima.json").unlink()  # what LeRobot alone knows: images, state, action, task strings
    store = import_dataset(ImportLerobotConfig(dataset=str(lr), out_dir=str(tmp_path / "rec")))
    assert store.info.kind == "recorded_demos" and store.tasks() == ["open_drawer", "push_button"]
    source = EpisodeStore(demos)
    for key in source:
        meta, want = source.read(key)
        got_meta, got = store.read(key)
        assert got_meta["goal"] == meta["goal"]
        assert np.array_equal(got["rgb"], want["rgb"]) and np.array_equal(got["gripper_open"], want["gripper_open"])
        # the state and actions travel as LeRobot's float32
        assert np.array_equal(got["joint_positions"], want["joint_positions"].astype(np.float32).astype(np.float64))
        assert np.array_equal(got["actions"], want["actions"].astype(np.float32).astype(np.float64))


def test_a_recordings_task_name_can_be_given(exported: tuple[Path, Path], tmp_path: Path) -> None:
    _, lr = exported
    (lr / "meta/genima.json").unlink()
    store = import_dataset(ImportLerobotConfig(dataset=str(lr), out_dir=str(tmp_path / "rec"), task="wipe"))
    assert store.tasks() == ["wipe"] and len(store) == 4


@pytest.mark.parametrize(("edit", "message"), [
    (lambda info: info.update(codebase_version="v2.1"), "codebase_version 'v2.1'"),
    (lambda info: info["features"]["observation.images.front"].update(dtype="video"),
     "'observation.images.front' is stored as mp4 video"),
    (lambda info: info["features"].pop("observation.state"), "no feature 'observation.state'"),
])
def test_what_the_reader_cannot_take_is_refused_by_name(exported: tuple[Path, Path], tmp_path: Path, edit, message,
                                                        capsys: pytest.CaptureFixture) -> None:
    _, lr = exported
    (lr / "meta/genima.json").unlink()
    info = json.loads((lr / "meta/info.json").read_text())
    edit(info)
    (lr / "meta/info.json").write_text(json.dumps(info))
    assert main(["import", "lerobot", f"dataset={lr}", f"out_dir={tmp_path / 'rec'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0
    assert not (tmp_path / "rec").exists()


def test_a_missing_data_file_names_the_episode_and_leaves_no_store(exported: tuple[Path, Path],
                                                                   tmp_path: Path) -> None:
    _, lr = exported
    (lr / "data/chunk-000/file-002.parquet").unlink()
    with pytest.raises(LerobotFormatError, match="episode 2's data file"):
        import_dataset(ImportLerobotConfig(dataset=str(lr), out_dir=str(tmp_path / "back")))
    assert not (tmp_path / "back").exists()


def test_not_a_lerobot_dataset_is_named(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(LerobotFormatError, match=r"not a LeRobotDataset \(no meta/info.json\)"):
        import_dataset(ImportLerobotConfig(dataset=str(tmp_path / "empty"), out_dir=str(tmp_path / "back")))
