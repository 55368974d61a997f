"""Episode store: bit-exact round trip, random access, atomic episodes, append, schema checks, validation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from genima.cli import main
from genima.data.inspect import validate_dataset
from genima.data.schema import DatasetInfo, EpisodeKey, SchemaError
from genima.data.store import EpisodeStore, leftover_temporaries
from genima.identity import StaleOutputs

from .helpers import make_demos, make_episode


def test_round_trip_is_bit_exact(tmp_path: Path) -> None:
    store = make_demos(tmp_path, episodes=1)
    original = make_episode(seed=0)
    loaded = store.read_episode(EpisodeKey("open_drawer", 0))
    for name in original.ARRAYS:
        a, b = getattr(original, name), getattr(loaded, name)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), name
    assert loaded.meta() == original.meta()


def test_random_access_reads_one_view(tmp_path: Path) -> None:
    store = make_demos(tmp_path, episodes=1)
    ep = make_episode(seed=0)
    with store.open(EpisodeKey("open_drawer", 0)) as r:
        assert r["rgb"].chunks == (4, 1, 32, 32, 3)  # one view of four steps per chunk
        assert r["joint_positions"].chunks == (16, 7)
        assert np.array_equal(r["rgb"][3, 2], ep.rgb[3, 2])
        assert np.array_equal(r["rgb"][5], ep.rgb[5])  # the last, partial chunk
        assert r.num_steps == 6


def test_killed_writer_leaves_dataset_valid(tmp_path: Path) -> None:
    store = make_demos(tmp_path, episodes=2)
    ep = make_episode(seed=5)
    with pytest.raises(RuntimeError, match="simulated kill"), store.writer(EpisodeKey("open_drawer", 2),
                                                                           ep.meta()) as w:
        for t in range(3):
            w.append(rgb=ep.rgb[t], joint_positions=ep.joint_positions[t])
        raise RuntimeError("simulated kill")
    assert store.keys() == [EpisodeKey("open_drawer", 0), EpisodeKey("open_drawer", 1)]
    assert not leftover_temporaries(tmp_path)
    problems, _ = validate_dataset(tmp_path)
    assert problems == []
    assert np.array_equal(store.read_episode(EpisodeKey("open_drawer", 1)).rgb, make_episode(seed=1).rgb)


def test_temporary_file_of_a_dead_process_is_ignored(tmp_path: Path) -> None:
    store = make_demos(tmp_path, episodes=1)
    tmp = store.path(EpisodeKey("open_drawer", 0)).parent / ".000001.h5.tmp-999-abc"
    tmp.write_bytes(b"half an episode")
    assert store.keys() == [EpisodeKey("open_drawer", 0)]
    problems, warnings = validate_dataset(tmp_path)
    assert problems == [] and any("leftover temporary" in w for w in warnings)


def test_append_to_existing_dataset(tmp_path: Path) -> None:
    make_demos(tmp_path, tasks=("open_drawer",), episodes=1)
    again = make_demos(tmp_path, tasks=("push_button",), episodes=1)
    assert again.tasks() == ["open_drawer", "push_button"]
    with pytest.raises(StaleOutputs, match="image_size was 32, now 64"):
        EpisodeStore.create(tmp_path, DatasetInfo(kind="demos", fps=20, image_size=64))


def test_identity_follows_the_metadata_and_the_episodes_not_the_folder(tmp_path: Path) -> None:
    a, b = make_demos(tmp_path / "a", episodes=2), make_demos(tmp_path / "b", episodes=2)
    assert a.identity() == b.identity()  # the same episodes made the same way, elsewhere
    first = a.identity()
    a.write_episode(EpisodeKey("open_drawer", 2), make_episode(seed=2))
    assert a.identity() != first  # another episode
    b.update_extra(drawn={"diffusion": "another checkpoint"})
    assert b.identity() not in (first, a.identity())  # made another way
    assert EpisodeStore(b.root).identity() == b.identity()  # read back from disk


def test_unknown_schema_version_is_refused_with_advice(tmp_path: Path) -> None:
    make_demos(tmp_path, episodes=1)
    info = json.loads((tmp_path / "dataset.json").read_text())
    info["schema_version"] = 99
    (tmp_path / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(SchemaError, match=r"schema version 99.*re-create"):
        EpisodeStore(tmp_path)
    assert main(["data", "validate", str(tmp_path)]) == 1


def test_wrong_view_order_is_refused(tmp_path: Path) -> None:
    make_demos(tmp_path, episodes=1)
    info = json.loads((tmp_path / "dataset.json").read_text())
    info["view_order"] = info["view_order"][::-1]
    (tmp_path / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(ValueError, match="view order"):
        EpisodeStore(tmp_path)


def test_validate_catches_truncated_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = make_demos(tmp_path, episodes=2)
    path = store.path(EpisodeKey("open_drawer", 1))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert main(["data", "validate", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "open_drawer/000001" in out and "INVALID" in out
    assert str(path) in out


def test_validate_catches_corrupted_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = make_demos(tmp_path, episodes=1)
    path = store.path(EpisodeKey("open_drawer", 0))
    with store.open(EpisodeKey("open_drawer", 0)) as r:
        offset = r["rgb"].id.get_chunk_info(0).byte_offset  # first compressed image chunk
    data = bytearray(path.read_bytes())
    for i in range(offset + 20, offset + 60):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    assert main(["data", "validate", str(tmp_path)]) == 1
    assert "open_drawer/000000" in capsys.readouterr().out


def test_validate_catches_wrong_shapes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = make_demos(tmp_path, episodes=1)
    ep = make_episode(seed=3)
    per_step = ep.arrays()
    per_step.pop("camera_intrinsics")
    per_step["joint_positions"] = per_step["joint_positions"][:, :6]
    store.write(EpisodeKey("open_drawer", 1), ep.meta(), per_step, {"camera_intrinsics": ep.camera_intrinsics})
    assert main(["data", "validate", str(tmp_path)]) == 1
    assert "joint_positions" in capsys.readouterr().out


def test_good_dataset_validates_and_info_prints(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_demos(tmp_path, tasks=("open_drawer", "push_button"), episodes=2)
    assert main(["data", "validate", str(tmp_path)]) == 0
    assert main(["data", "info", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "push_button" in out and "wrist" in out and "total" in out


def test_missing_dataset_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["data", "info", str(tmp_path / "nope")]) == 1
    assert "not a genima dataset" in capsys.readouterr().err


def test_on_stale_replace_recreates_an_incompatible_dataset(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    make_demos(tmp_path, episodes=1)
    monkeypatch.setenv("GENIMA_ON_STALE", "replace")
    store = EpisodeStore.create(tmp_path, DatasetInfo(kind="demos", fps=20, image_size=64))
    assert store.info.image_size == 64 and store.keys() == []
