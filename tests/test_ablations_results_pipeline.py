"""The results pipeline end to end at micro size (slow; runs in CI): every Table 1 agent, a Fig. 5 category, the
Fig. 6 held-out region and the report, made by `dvc repro` of pipelines/results/dvc.yaml in a fresh repository."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
TRAIN = {"trainer": {"max_steps": 3, "batch_size": 2, "checkpoint_every_n_steps": 1, "val_every_n_steps": 3,
                     "keep_last_checkpoints": 3}}
# One collect or drawing worker runs its jobs in the stage's own process, and so do the evaluations with
# workers=0: a spawned worker would import torch and diffusers again in each of the ~20 evaluations. The worker
# pool is tested on its own (tests/test_workers.py) and in a pipeline by tests/test_quickstart_pipeline.py.
MICRO = {
    "collect": {"tasks": ["push_button"], "episodes_per_task": 2, "workers": 1},
    "collect_val": {"episodes_per_task": 1, "workers": 1},
    "render": {"workers": 1},
    "render_val": {"workers": 1},
    "draw": {"workers": 1},
    "train_diffusion": {**TRAIN, "validation": {"max_frames": 2}},
    "train_susie": {**TRAIN, "validation": {"max_frames": 2}},
    "train_controller": TRAIN, "train_act_baseline": TRAIN,
    "train_dp_baseline": {**TRAIN, "controller": {"diffusion_policy": {"inference_steps": 4}}},
    "eval": {"episodes": 1, "workers": 0, "videos": 0, "sim": {"max_steps": 20}},
    "eval_targets": {"max_frames": 2},
}


def _micro_repo(tmp: Path) -> Path:
    repo = tmp / "repo"
    (repo / "pipelines" / "results").mkdir(parents=True)
    shutil.copytree(ROOT / "src", repo / "src", ignore=shutil.ignore_patterns("__pycache__"))
    params = OmegaConf.merge(OmegaConf.load(ROOT / "pipelines/results/params.yaml"), OmegaConf.create(MICRO))
    OmegaConf.save(params, repo / "pipelines/results/params.yaml")
    stages = yaml.safe_load((ROOT / "pipelines/results/dvc.yaml").read_text())
    for name in ("eval_perturbed_genima", "eval_perturbed_act"):  # one Fig. 5 category is enough here
        stages["stages"][name]["foreach"] = ["lighting"]
    micro_vars = {"fig5_episodes": 1, "scaling_targets": ["step-000003"], "scaling_genima": ["step-000002"],
                  "scaling_drawn": ["step-000002"], "full_budget_steps": 4}
    stages["vars"] = [{k: micro_vars.get(k, x) for k, x in v.items()} for v in stages["vars"]]
    (repo / "pipelines/results/dvc.yaml").write_text(yaml.safe_dump(stages, sort_keys=False))
    for cmd in (["git", "init", "-q"], ["git", "config", "user.email", "t@t"], ["git", "config", "user.name", "t"],
                [sys.executable, "-m", "dvc", "init", "-q"],
                [sys.executable, "-m", "dvc", "config", "core.analytics", "false"]):
        subprocess.run(cmd, cwd=repo, check=True, capture_output=True)
    return repo


@pytest.mark.slow
@pytest.mark.timeout(1800)  # ~9 minutes beside the other test worker on 2 cores
def test_the_results_pipeline_makes_table1_fig5_and_the_report(tmp_path: Path) -> None:
    repo = _micro_repo(tmp_path)
    env = {**os.environ, "WANDB_MODE": "offline", "OMP_NUM_THREADS": "1",
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run([sys.executable, "-m", "dvc", "repro", "pipelines/results/dvc.yaml"], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=3000)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    results = repo / "outputs" / "results"
    for agent in ("expert", "oracle", "genima", "geometric", "act", "diffusion-policy", "susie"):
        info = json.loads((results / "eval" / agent / "eval_info.json").read_text())
        assert info["protocol"] == "mean over the newest 3 checkpoints" or agent in ("expert",), agent
        assert info["errors"] == 0, (agent, info["tasks"])
        assert json.loads((results / "eval" / agent / "metrics.json").read_text())["episodes"] >= 1
    perturbed = json.loads((results / "eval" / "genima-lighting" / "eval_info.json").read_text())
    assert perturbed["perturb"] == ["lighting"]
    metrics = json.loads((results / "report" / "metrics.json").read_text())
    assert {"expert", "genima", "act", "susie", "geometric"} <= {k.split(" ")[0] for k in metrics}
    report = (results / "report" / "report.md").read_text()
    assert "lighting" in report
    for agent in ("genima", "act"):  # Fig. 6: evaluated inside the quadrant held out of training
        held_out = json.loads((results / "eval" / f"spatial-{agent}" / "eval_info.json").read_text())
        assert held_out["config"]["sim"]["region"] == "test" and held_out["errors"] == 0
    assert "Spatial generalization (paper Fig. 6)" in report
    assert "## Scaling with training compute" in report and "## Perturbation drops (paper Fig. 5)" in report
    scaled = json.loads((results / "scaling" / "targets" / "step-000003" / "target_accuracy.json").read_text())
    assert scaled["fit_error_mm"]["gripper"]["median"] is not None
    assert json.loads((results / "checkpoints" / "diffusion" / "cpu_time.json").read_text())["3"] > 0
    drawn = json.loads((results / "scaling" / "genima_drawn" / "step-000002" / "eval_info.json").read_text())
    assert drawn["errors"] == 0 and drawn["config"]["diffusion_checkpoint"].endswith("checkpoints/step-000002")
    assert drawn["config"]["controller_checkpoint"] == "outputs/results/scaling_drawn/step-000002/controller"
