"""Scaling points from real-shaped files: a training folder's cpu_time.json, `genima eval targets` outputs and
Genima evaluations of single checkpoints or of the newest three."""

from __future__ import annotations

from pathlib import Path

import pytest

from genima.fileio import write_json
from genima.report.results import find_runs
from genima.report.scaling import ScalingPoint, checkpoint_compute, error_points, extrapolate, success_points


def _training(root: Path, minutes: dict[int, float]) -> Path:
    out = root / "diffusion"
    for step in minutes:
        (out / "checkpoints" / f"step-{step:06d}").mkdir(parents=True)
    write_json(out / "cpu_time.json", {str(s): m for s, m in minutes.items()})
    return out


def _genima(root: Path, name: str, diffusion: str, rate: float, per_checkpoint: dict | None = None,
            view_size: int = 64) -> None:
    write_json(root / name / "eval_info.json", {
        "label": name, "agent": "genima", "tasks": {"a": {"success_rate": rate, "episodes": 60}},
        "mean_success_rate": rate, "episodes": 60, "per_checkpoint": per_checkpoint,
        "agent_info": {k: {"diffusion_view_size": view_size} for k in (per_checkpoint or {"default": 0})},
        "config": {"diffusion_checkpoint": diffusion, "sim": {"region": "all"}}})


def test_points_join_each_checkpoint_with_its_training_cpu_minutes(tmp_path: Path) -> None:
    train = _training(tmp_path, {500: 10.0, 1000: 20.0, 2000: 40.0})
    for step, px in ((500, 3.0), (1000, 2.0)):
        write_json(tmp_path / "targets" / str(step) / "target_accuracy.json", {
            "checkpoint": str(train / "checkpoints" / f"step-{step:06d}"), "view_size": 64,
            "centre_error_px": {"median": px, "p90": 2 * px}, "fit_error_mm": {"gripper": {"median": 5 * px}}})
    write_json(tmp_path / "targets" / "last" / "target_accuracy.json", {"checkpoint": str(train / "last")})
    errors = error_points([tmp_path / "targets"])
    assert [(q.step, q.cpu_minutes, q.median_px, q.median_mm) for q in errors] == [(500, 10.0, 3.0, 15.0),
                                                                                  (1000, 20.0, 2.0, 10.0)]
    runs_dir = tmp_path / "eval"
    _genima(runs_dir, "one", str(train / "checkpoints" / "step-000500"), 0.2)
    per = {"step-001000+step-000300": {"mean_success_rate": 0.3, "episodes": 60},
           "step-002000+step-000400": {"mean_success_rate": 0.4, "episodes": 60}}
    _genima(runs_dir, "three", str(train), 0.35, per)
    large = _training(tmp_path / "128", {2000: 41.0})
    _genima(runs_dir, "large", str(large / "checkpoints" / "step-002000"), 0.5, view_size=128)
    success = success_points(find_runs([runs_dir]))
    assert [(q.step, q.cpu_minutes, q.view_size, q.success) for q in success] == [
        (500, 10.0, 64, 0.2), (1000, 20.0, 64, 0.3), (2000, 40.0, 64, 0.4), (2000, 41.0, 128, 0.5)]
    fit = extrapolate(success, 0.8)  # over the 64-px series only: the view size with the most points
    assert fit["view_size"] == 64 and fit["points"] == 3 and fit["per_doubling"] == pytest.approx(0.1)


def test_a_checkpoint_without_recorded_cpu_time_has_none() -> None:
    assert checkpoint_compute(Path("/nowhere/checkpoints/step-000250")) == (250, None)


def test_extrapolation_is_a_line_in_log_compute() -> None:
    points = [ScalingPoint("success", s, m, success=r) for s, m, r in ((1, 10.0, 0.2), (2, 20.0, 0.3), (3, 40.0, 0.4))]
    fit = extrapolate(points, 0.8)
    assert fit["per_doubling"] == pytest.approx(0.1)
    assert fit["cpu_minutes_at_target"] == pytest.approx(10 * 2 ** 6)
    flat = [ScalingPoint("success", s, m, success=0.3) for s, m in ((1, 10.0), (2, 20.0))]
    assert extrapolate(flat, 0.8)["cpu_minutes_at_target"] is None  # no gain: never
    assert extrapolate(points[:1], 0.8) is None
