"""The DVC pipeline end to end on a micro version of the tiny profile (slow; runs in CI).

A temporary git repository gets this checkout's ``dvc.yaml``, ``src/`` (the stages depend on it) and a
``params.yaml`` shrunk to minutes. ``genima quickstart`` (= ``dvc repro``) must produce the report; changing an
evaluation parameter must invalidate only the evaluation stages; a second quickstart reuses all.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]

MICRO = {
    "collect": {"tasks": ["open_drawer"], "episodes_per_task": 2, "workers": 1},
    "collect_val": {"episodes_per_task": 1, "workers": 1},
    "render": {"workers": 1},
    "render_val": {"workers": 1},
    "train_diffusion": {"trainer": {"max_steps": 4, "batch_size": 2, "val_every_n_steps": 4,
                                    "checkpoint_every_n_steps": 4}},
    "train_controller": {"trainer": {"max_steps": 4, "batch_size": 2, "val_every_n_steps": 4,
                                     "checkpoint_every_n_steps": 4}},
    "train_act_baseline": {"trainer": {"max_steps": 4, "batch_size": 2, "val_every_n_steps": 4,
                                       "checkpoint_every_n_steps": 4}},
    "eval": {"episodes": 1, "workers": 1, "sim": {"max_steps": 30}},
}


def _micro_repo(tmp: Path) -> Path:
    repo = tmp / "repo"
    repo.mkdir()
    shutil.copy(ROOT / "dvc.yaml", repo / "dvc.yaml")
    shutil.copytree(ROOT / "src", repo / "src", ignore=shutil.ignore_patterns("__pycache__"))
    params = OmegaConf.merge(OmegaConf.load(ROOT / "params.yaml"), OmegaConf.create(MICRO))
    OmegaConf.save(params, repo / "params.yaml")  # interpolations stay unresolved, as in the real file
    (repo / ".gitignore").write_text("/outputs/bench\n")
    for cmd in (["git", "init", "-q"], ["git", "config", "user.email", "t@t"], ["git", "config", "user.name", "t"],
                [sys.executable, "-m", "dvc", "init", "-q"], [sys.executable, "-m", "dvc", "config", "core.analytics",
                                                             "false"]):
        subprocess.run(cmd, cwd=repo, check=True, capture_output=True)
    return repo


def _env() -> dict[str, str]:
    return {**os.environ, "WANDB_MODE": "offline", "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}",
            "OMP_NUM_THREADS": "1"}


def _stale_stages(repo: Path) -> set[str]:
    out = subprocess.run([sys.executable, "-m", "dvc", "status", "--json"], cwd=repo, env=_env(),
                         capture_output=True, text=True, check=True).stdout
    return set(json.loads(out))


@pytest.mark.slow
def test_quickstart_runs_the_pipeline_and_dvc_tracks_params(tmp_path: Path) -> None:
    repo = _micro_repo(tmp_path)
    quickstart = [sys.executable, "-m", "genima", "quickstart"]
    proc = subprocess.run(quickstart, cwd=repo, env=_env(), capture_output=True, text=True, timeout=3000)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    assert "report:" in proc.stdout
    report = repo / "outputs" / "report"
    assert (report / "report.html").is_file() and (report / "report.md").is_file()
    metrics = json.loads((report / "metrics.json").read_text())
    assert {"expert", "oracle", "genima", "act"} <= set(metrics), metrics
    assert json.loads((repo / "metrics.json").read_text()) == metrics  # the git-tracked copy `dvc metrics` reads
    assert _stale_stages(repo) == set()
    times = json.loads((repo / "outputs" / "pipeline_times.json").read_text())
    ran = {s["stage"]: s for s in times["stages"]}
    assert {"collect_train", "render", "train_diffusion", "train_controller", "eval_genima", "report"} <= set(ran)
    assert all(s["status"] == "ran" and s["seconds"] > 0 for s in ran.values()), times
    assert sum(s["seconds"] for s in ran.values()) <= times["total_s"]

    # Changing an evaluation parameter reaches only the evaluation stages (the report follows when their
    # outputs change; nothing upstream is stale).
    params = OmegaConf.load(repo / "params.yaml")
    params.eval.episodes = 2
    OmegaConf.save(params, repo / "params.yaml")
    assert _stale_stages(repo) == {"eval_expert", "eval_oracle", "eval_genima", "eval_act_baseline"}

    # A second quickstart with nothing changed reuses every stage.
    params.eval.episodes = 1
    OmegaConf.save(params, repo / "params.yaml")
    proc = subprocess.run(quickstart, cwd=repo, env=_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "didn't change, skipping" in proc.stdout + proc.stderr
    assert "Running stage" not in proc.stdout + proc.stderr
    times = json.loads((repo / "outputs" / "pipeline_times.json").read_text())
    assert {s["status"] for s in times["stages"]} == {"reused"} and len(times["stages"]) == len(ran)
