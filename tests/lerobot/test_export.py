"""``genima export lerobot`` writes LeRobotDataset v3's layout: info, tasks, episodes, stats and data files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from data.helpers import make_demos
from genima.cli import main
from genima.lerobot.config import ExportLerobotConfig
from genima.lerobot.export import export
from genima.lerobot.layout import LerobotFormatError


@pytest.fixture
def demos(tmp_path: Path) -> Path:
    make_demos(tmp_path / "demos", tasks=("open_drawer", "push_button"), episodes=2, steps=5, size=16)
    return tmp_path / "demos"


def test_the_export_has_lerobots_features_files_and_counts(demos: Path, tmp_path: Path) -> None:
    out = export(ExportLerobotConfig(demos=str(demos), out_dir=str(tmp_path / "lr")))
    info = json.loads((out / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 20 and info["video_path"] is None
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (4, 20, 2)
    f = info["features"]
    assert [k for k in f if k.startswith("observation.images.")] == [
        "observation.images.wrist", "observation.images.front", "observation.images.right_shoulder",
        "observation.images.left_shoulder"]
    assert f["observation.images.front"] == {"dtype": "image", "shape": [16, 16, 3],
                                             "names": ["height", "width", "channels"]}
    assert f["observation.state"]["shape"] == [8] and f["observation.state"]["names"][-1] == "gripper_open"
    assert f["action"]["dtype"] == "float32"
    assert f["genima.link_poses"]["dtype"] == "float64" and f["genima.camera_intrinsics"]["shape"] == [4, 3, 3]
    tasks = pd.read_parquet(out / "meta/tasks.parquet")
    assert sorted(tasks.index) == ["open drawer", "push button"] and sorted(tasks["task_index"]) == [0, 1]
    episodes = pd.read_parquet(out / "meta/episodes/chunk-000/file-000.parquet")
    assert list(episodes["dataset_from_index"]) == [0, 5, 10, 15] and list(episodes["length"]) == [5] * 4
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    assert data.num_rows == 20 and list(data.column("index").to_pylist()) == list(range(20))
    assert data.column("timestamp").to_pylist()[:2] == [0.0, np.float32(1 / 20).item()]
    assert json.loads(data.schema.metadata[b"huggingface"])["info"]["features"]["observation.images.front"] == {
        "_type": "Image"}
    stats = json.loads((out / "meta/stats.json").read_text())
    assert stats["observation.state"]["count"] == [20]
    assert np.asarray(stats["observation.images.front"]["mean"]).shape == (3, 1, 1)
    assert {"min", "max", "mean", "std", "count", "q01", "q50", "q99"} <= set(stats["action"])
    genima = json.loads((out / "meta/genima.json").read_text())
    assert [e["key"] for e in genima["episodes"]] == ["open_drawer/000000", "open_drawer/000001",
                                                      "push_button/000000", "push_button/000001"]
    assert genima["static_arrays"] == ["camera_intrinsics"]


def test_a_small_file_limit_gives_each_episode_its_own_data_file(demos: Path, tmp_path: Path) -> None:
    out = export(ExportLerobotConfig(demos=str(demos), out_dir=str(tmp_path / "lr"), data_file_mb=1e-6))
    files = sorted(p.name for p in (out / "data/chunk-000").iterdir())
    assert files == ["file-000.parquet", "file-001.parquet", "file-002.parquet", "file-003.parquet"]
    episodes = pd.read_parquet(out / "meta/episodes/chunk-000/file-000.parquet")
    assert list(episodes["data/file_index"]) == [0, 1, 2, 3]


def test_tasks_pick_episodes_and_an_unknown_one_is_named(demos: Path, tmp_path: Path) -> None:
    out = export(ExportLerobotConfig(demos=str(demos), out_dir=str(tmp_path / "a"), tasks=["push_button"]))
    assert json.loads((out / "meta/info.json").read_text())["total_episodes"] == 2
    with pytest.raises(LerobotFormatError, match=r"no task\(s\) \['open_box'\]"):
        export(ExportLerobotConfig(demos=str(demos), out_dir=str(tmp_path / "b"), tasks=["open_box"]))


def test_an_existing_out_dir_is_refused_in_one_line_and_left_alone(demos: Path, tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "lr").mkdir()
    (tmp_path / "lr" / "mine.txt").write_text("keep")
    assert main(["export", "lerobot", f"demos={demos}", f"out_dir={tmp_path / 'lr'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "exists" in err
    assert (tmp_path / "lr" / "mine.txt").read_text() == "keep"


def test_an_interrupted_export_leaves_nothing(demos: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from genima.lerobot import export as export_module

    def broken(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(export_module, "_write_data", broken)
    with pytest.raises(KeyboardInterrupt):
        export(ExportLerobotConfig(demos=str(demos), out_dir=str(tmp_path / "lr")))
    assert list(tmp_path.iterdir()) == [demos]
