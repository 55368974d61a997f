"""Tracking: run names (the stage, the DVC experiment under `dvc exp run`, the start time), the CSV logs of a
resumed run, and a real offline wandb run that prints no banner."""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import pytest

from genima.training.config import TrackingConfig
from genima.training.tracking import build_loggers, run_name

NOW = datetime(2025, 3, 4, 5, 6, 7, tzinfo=timezone.utc)


def test_run_name_carries_the_experiment_the_stage_and_the_time(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DVC_EXP_NAME", "urban-sign")
    assert run_name(TrackingConfig(), "train_diffusion", NOW) == "urban-sign-train_diffusion-20250304T050607Z"


def test_run_name_outside_dvc_and_when_set(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DVC_EXP_NAME", raising=False)
    assert run_name(TrackingConfig(), "train_controller", NOW) == "train_controller-20250304T050607Z"
    assert run_name(TrackingConfig(run_name="mine"), "train_controller", NOW) == "mine"


def test_the_csv_logs_of_a_resumed_run_are_joined_for_the_plots(tmp_path: Path) -> None:
    from genima.training.tracking import merge_csv_logs

    logs = tmp_path / "logs"
    (logs / "version_0").mkdir(parents=True)
    (logs / "version_1").mkdir()
    (logs / "version_10").mkdir()  # sorted by number, not by name
    (logs / "version_0" / "metrics.csv").write_text("step,train/loss\n1,5\n2,4\n3,3\n4,2.5\n")
    (logs / "version_1" / "metrics.csv").write_text("step,train/loss,val/loss\n3,3.1,\n4,2.4,2.6\n5,2\n")
    (logs / "version_10" / "metrics.csv").write_text("step,train/loss\n6,1.5\n")
    merged = merge_csv_logs(tmp_path)
    assert merged == logs / "metrics.csv"
    assert merged.read_text().splitlines() == ["step,train/loss,val/loss", "1,5,", "2,4,", "3,3.1,", "4,2.4,2.6",
                                               "5,2,", "6,1.5,"]
    assert merge_csv_logs(tmp_path / "nothing") is None


def test_an_offline_wandb_run_prints_one_line_of_ours_not_wandbs_banner(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    for var in ("WANDB_SILENT", "WANDB_QUIET", "WANDB_MODE"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("WANDB_DIR", str(tmp_path))
    with caplog.at_level("INFO", logger="genima.train"):
        loggers = build_loggers(TrackingConfig(wandb="offline", local="none"), tmp_path, "controller", {"a": 1})
    run = loggers[0].experiment  # wandb.init happens here
    run.log({"loss": 1.0})
    run.finish()
    printed = capfd.readouterr()
    assert "wandb:" not in printed.out + printed.err
    assert any("kept offline under" in r.getMessage() for r in caplog.records)
    assert list((tmp_path / "wandb").glob("offline-run-*"))  # the run is there to sync


def test_a_stage_sharing_its_parents_wandb_service_keeps_its_run_in_its_own_outputs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A stage started by a process that has a wandb service (WANDB_SERVICE, e.g. a sweep or the test suite)
    connects to it; its relative ``out_dir`` must still hold the run, not the service's working directory."""
    import os
    import subprocess
    import sys

    import wandb

    monkeypatch.chdir(tmp_path)
    parent = wandb.init(mode="offline", dir=str(tmp_path), project="parent", settings=wandb.Settings(silent=True))
    try:
        assert os.environ.get("WANDB_SERVICE")  # what a child process inherits
        stage = tmp_path / "stage"
        stage.mkdir()
        child = ("from genima.training.config import TrackingConfig\n"
                 "from genima.training.tracking import build_loggers, finish_runs\n"
                 "loggers = build_loggers(TrackingConfig(wandb='offline', local='none'), 'out', 'controller', {})\n"
                 "loggers[0].experiment.log({'loss': 1.0})\n"
                 "finish_runs(loggers)\n")
        subprocess.run([sys.executable, "-c", child], cwd=stage, check=True, capture_output=True, timeout=300)
    finally:
        parent.finish()
    assert list((stage / "out" / "wandb").glob("offline-run-*/run-*.wandb"))
    assert not (tmp_path / "out").exists()  # nothing under the service's working directory
