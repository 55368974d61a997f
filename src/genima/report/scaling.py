"""Scaling: how the drawn targets' error and Genima's success follow the pixel model's training compute.

Each point is one diffusion checkpoint: its CPU minutes come from its training folder's ``cpu_time.json``
(written at every saved step, :class:`genima.training.callbacks.CPUTimeCallback`), its error from a
``genima eval targets`` of that checkpoint, its success from a ``genima eval agent=genima`` that drew with it (the
controller fixed). The extrapolation fits success against log2 of the compute by least squares and says where
the line reaches a target success (the oracle's): an honest order of magnitude, not a prediction, since the curve
must bend before 100 %.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from genima.fileio import read_json
from genima.report.results import Run


@dataclass(frozen=True)
class ScalingPoint:
    """One diffusion checkpoint's compute and what it drew: ``error`` points carry pixel (and millimetre) errors,
    ``success`` points a closed-loop success rate."""

    kind: str  # "error" | "success"
    step: int
    cpu_minutes: float | None
    view_size: int | None = None
    median_px: float | None = None
    p90_px: float | None = None
    median_mm: float | None = None
    success: float | None = None
    episodes: int | None = None
    source: str = ""

    def record(self) -> dict[str, Any]:
        return asdict(self)


def checkpoint_compute(folder: str | Path) -> tuple[int, float | None]:
    """(step, CPU minutes) of a ``<out_dir>/checkpoints/step-NNNNNN`` folder or ``.ckpt``; minutes None when its
    training recorded none."""
    path = Path(folder)
    step = int(path.name.removesuffix(".ckpt").removeprefix("step-"))
    record = path.parent.parent / "cpu_time.json"
    minutes = read_json(record).get(str(step)) if record.is_file() else None
    return step, (float(minutes) if minutes is not None else None)


def error_points(paths: list[str | Path]) -> list[ScalingPoint]:
    """A point per ``target_accuracy.json`` at or under ``paths`` whose checkpoint is a ``step-*`` folder."""
    points = []
    for p in map(Path, paths):
        for f in ([p] if p.is_file() else sorted(p.rglob("target_accuracy.json")) if p.is_dir() else []):
            acc = read_json(f)
            folder = Path(str(acc.get("checkpoint", "")))
            if not folder.name.startswith("step-") and folder.is_symlink():  # "last": the step it stands for
                folder = folder.resolve()
            if not folder.name.startswith("step-"):
                continue
            step, minutes = checkpoint_compute(folder)
            centre = acc.get("centre_error_px") or {}
            fitted = (acc.get("fit_error_mm") or {}).get("gripper") or {}
            points.append(ScalingPoint("error", step, minutes, acc.get("view_size"), centre.get("median"),
                                       centre.get("p90"), fitted.get("median"), source=str(f.parent)))
    return sorted(points, key=lambda q: (q.view_size or 0, q.step))


def _diffusion_folders(run: Run) -> list[tuple[Path, float, int, int | None]]:
    """(diffusion checkpoint, success rate, episodes, its view size) for each checkpoint a Genima run drew
    with."""
    info = run.info
    sizes = {name: entry.get("diffusion_view_size") for name, entry in (info.get("agent_info") or {}).items()}
    per = info.get("per_checkpoint")
    if per:  # several checkpoint sets: "step-004000+step-002500" names the diffusion step first
        base = Path(str((info.get("config") or {}).get("diffusion_checkpoint", ""))) / "checkpoints"
        return [(base / name.split("+")[0], float(r["mean_success_rate"]), int(r["episodes"]), sizes.get(name))
                for name, r in per.items()]
    given = (info.get("config") or {}).get("diffusion_checkpoint")
    if not given:
        return []
    folder = Path(str(given))
    if not folder.name.startswith("step-"):  # a training out_dir: the step its "last" stood for
        from genima.diffusion.agent import find_checkpoint

        try:
            folder = find_checkpoint(folder).resolve()
        except FileNotFoundError:  # moved or deleted since: the run has no compute to report
            return []
    return [(folder, float(info["mean_success_rate"]), int(info["episodes"]), next(iter(sizes.values()), None))]


def success_points(runs: list[Run]) -> list[ScalingPoint]:
    """A point per diffusion checkpoint of the unperturbed Genima runs among ``runs``."""
    points = []
    for run in runs:
        if run.agent != "genima" or run.perturb or run.region != "all" or run.ablation:
            continue
        for folder, rate, episodes, size in _diffusion_folders(run):
            if not folder.name.startswith("step-"):
                continue
            step, minutes = checkpoint_compute(folder)
            points.append(ScalingPoint("success", step, minutes, size, success=rate, episodes=episodes,
                                       source=str(run.path)))
    return sorted(points, key=lambda q: (q.view_size or 0, q.step))


def extrapolate(points: list[ScalingPoint], target: float) -> dict[str, Any] | None:
    """Least-squares line of success against log2(CPU minutes) over the success points of one view size (the
    one with the most points), and the CPU minutes at which it reaches ``target``; None with fewer than two
    points at different compute."""
    measured = [q for q in points if q.kind == "success" and q.cpu_minutes and q.success is not None]
    sizes = [q.view_size for q in measured]
    size = max(sizes, key=sizes.count) if sizes else None
    xs = [(math.log2(q.cpu_minutes), q.success) for q in measured if q.view_size == size]
    if len({x for x, _ in xs}) < 2:
        return None
    n = len(xs)
    mx, my = sum(x for x, _ in xs) / n, sum(y for _, y in xs) / n
    slope = sum((x - mx) * (y - my) for x, y in xs) / sum((x - mx) ** 2 for x, _ in xs)
    fit = {"per_doubling": slope, "intercept": my - slope * mx, "target": target, "points": n, "view_size": size}
    fit["cpu_minutes_at_target"] = (2 ** ((target - fit["intercept"]) / slope)) if slope > 0 else None
    return fit
