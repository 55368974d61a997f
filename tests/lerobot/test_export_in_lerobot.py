"""The real ``lerobot`` (0.6, in its own Python 3.12 environment: scripts/lerobot_env.sh) opens a genima export
with ``LeRobotDataset``, reads the frames, states and task strings genima wrote, and takes training steps of its
ACT policy on it. Skipped, saying why, where that environment is not built."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from data.helpers import make_demos
from genima.data.store import EpisodeStore
from genima.lerobot.config import ExportLerobotConfig
from genima.lerobot.export import export

ROOT = Path(__file__).resolve().parents[2]
LEROBOT_PYTHON = Path(os.environ.get("GENIMA_LEROBOT_PYTHON", ROOT / ".venv-lerobot" / "bin" / "python"))


def _expected(store: EpisodeStore, repo_id: str) -> dict:
    """Frames to check on LeRobot's side: the first and last of each episode."""
    probes, first = [], 0
    for e, key in enumerate(store):
        meta, a = store.read(key)
        T = a["rgb"].shape[0]
        for t in (0, T - 1):
            state = np.concatenate([a["joint_positions"][t], [a["gripper_open"][t]]]).astype(np.float32)
            probes.append({"index": first + t, "episode_index": e, "frame_index": t, "task": meta["goal"],
                           "state": [x.item() for x in state], "image_shape": [3, *a["rgb"].shape[2:4]],
                           "pixel_sums": {f"observation.images.{v}": int(a["rgb"][t, i].astype(np.int64).sum())
                                          for i, v in enumerate(store.info.view_order)}})
        first += T
    return {"repo_id": repo_id, "probes": probes}


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_lerobot_opens_the_export_and_trains_act_on_it(tmp_path: Path) -> None:
    if not LEROBOT_PYTHON.is_file():
        pytest.skip(f"LeRobot's environment is not built ({LEROBOT_PYTHON} is missing): run scripts/lerobot_env.sh, "
                    "which needs Python 3.12")
    store = make_demos(tmp_path / "demos", tasks=("open_drawer", "push_button"), episodes=2, steps=6, size=32)
    out = export(ExportLerobotConfig(demos=str(store.root), out_dir=str(tmp_path / "lr"), repo_id="genima/test"))
    (tmp_path / "expected.json").write_text(json.dumps(_expected(store, "genima/test")))
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "hf"),
           "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([str(LEROBOT_PYTHON), str(Path(__file__).with_name("lerobot_side.py")), str(out),
                           str(tmp_path / "expected.json")], capture_output=True, text=True, env=env, timeout=850)
    assert proc.returncode == 0, proc.stderr[-3000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (seen["frames"], seen["episodes"], seen["fps"]) == (24, 4, 20)
    assert seen["tasks"] == ["open drawer", "push button"]
    views = [f"observation.images.{v}" for v in store.info.view_order]
    assert seen["camera_keys"] == views and seen["probes_checked"] == 8
    assert seen["input_features"] == sorted([*views, "observation.state"])  # genima.* extras left to genima
    assert len(seen["losses"]) == 3 and all(math.isfinite(x) for x in seen["losses"])
