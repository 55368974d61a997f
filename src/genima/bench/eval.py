"""``genima bench eval``: closed-loop episodes per minute with 1 and 2 worker processes, in the same run.

For each agent (the scripted expert; the tiny Genima agent from trained checkpoints) the same evaluation
episodes run once per worker count through ``genima eval`` itself (fresh output folders), so the numbers
include worker start-up, model loading and video-free episode execution exactly as a user's run does.
Reported: episodes/min (wall clock, and without start-up: from the busiest worker's summed episode
durations), the speed-up over the first worker count (the baseline, 1 worker), and where the
time of an episode goes (physics ``sim``, camera rendering ``obs_render``, target-sphere ``render``,
``diffusion``, ``controller``, expert planning), summed over all episodes.

The authors' evaluation ran serially; near-linear scaling needs as many free cores as workers (on a
shared 2-core machine other load shows up directly in the ratio).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

from genima.bench.common import print_table, save_results
from genima.bench.config import BenchConfig
from genima.errors import GenimaError
from genima.evaluate.config import EvalConfig
from genima.log import get_logger
from genima.sim.config import SimConfig

log = get_logger("genima.bench")

#: Parts of an episode's time, in the order they are reported.
PARTS = ("sim", "obs_render", "render", "diffusion", "controller", "expert")


def _eval_cfg(cfg: BenchConfig, agent: str, workers: int, out_dir: Path) -> EvalConfig:
    return EvalConfig(agent=agent, tasks=list(cfg.eval_tasks), episodes=cfg.eval_episodes, workers=workers,
                      checkpoints=cfg.eval_checkpoints, out_dir=str(out_dir),
                      diffusion_checkpoint=cfg.eval_diffusion_checkpoint,
                      controller_checkpoint=cfg.eval_controller_checkpoint, train_demos="", videos=0,
                      sim=SimConfig(image_size=cfg.eval_image_size))


def measure(cfg: BenchConfig, agent: str, workers: int) -> dict[str, Any]:
    """Run the benchmark episodes of one agent with ``workers`` processes; wall time and the split by part."""
    from genima.evaluate.rollout import run as evaluate

    out_dir = Path(cfg.out_dir) / "eval_runs" / f"{agent}_w{workers}"
    shutil.rmtree(out_dir, ignore_errors=True)  # measure a fresh run, never a resumed one
    start = time.perf_counter()
    evaluate(_eval_cfg(cfg, agent, workers, out_dir))
    wall = time.perf_counter() - start
    from genima.fileio import read_json

    info = read_json(out_dir / "eval_info.json")
    n = int(info["episodes"])
    # Busy time of the busiest worker (sum of its episodes' durations): throughput without start-up
    # (process spawn, imports, env and model loading), which dominates short benchmark runs.
    busy: dict[int, float] = {}
    parts: dict[str, float] = {}
    steps = 0.0
    for f in (out_dir / "episodes").rglob("*.json"):
        rec = read_json(f)
        busy[int(rec.get("pid", 0))] = busy.get(int(rec.get("pid", 0)), 0.0) + float(rec["time_s"].get("total", 0))
        for k, v in rec["time_s"].items():
            if k != "total":
                parts[k] = parts.get(k, 0.0) + float(v)
        steps += float(rec.get("steps", 0))
    span = max(busy.values()) if busy else wall
    return {"agent": agent, "workers": workers, "episodes": n, "wall_s": wall, "episodes_per_min": 60 * n / wall,
            "busy_s": span, "steady_episodes_per_min": 60 * n / span, "startup_s": wall - span,
            "steps": steps, "success_rate": info["mean_success_rate"], "errors": info["errors"],
            "time_s": parts}


def run(cfg: BenchConfig) -> int:
    results: list[dict[str, Any]] = []
    skipped: dict[str, str] = {}
    for agent in cfg.eval_agents:
        for workers in cfg.eval_workers:
            try:
                results.append(measure(cfg, agent, workers))
            except (GenimaError, FileNotFoundError) as exc:  # missing / unfit checkpoints: say so, go on
                skipped[agent] = str(exc)
                log.warning("bench eval: %s skipped: %s", agent, exc)
                break
    base = {r["agent"]: r for r in results if r["workers"] == cfg.eval_workers[0]}
    rows = []
    for r in results:
        b = base.get(r["agent"])
        r["speedup"] = r["episodes_per_min"] / b["episodes_per_min"] if b else None
        r["steady_speedup"] = r["steady_episodes_per_min"] / b["steady_episodes_per_min"] if b else None
        total = sum(r["time_s"].get(p, 0.0) for p in PARTS) or 1.0
        split = {p: r["time_s"].get(p, 0.0) / total for p in PARTS if r["time_s"].get(p)}
        r["split"] = split
        rows.append((r["agent"], str(r["workers"]), str(r["episodes"]), f"{r['wall_s']:.1f}",
                     f"{r['episodes_per_min']:.2f}", f"{r['speedup']:.2f}x" if r["speedup"] else "-",
                     f"{r['steady_episodes_per_min']:.2f}",
                     f"{r['steady_speedup']:.2f}x" if r["steady_speedup"] else "-",
                     f"{r['success_rate']:.0%}",
                     ", ".join(f"{p} {100 * f:.0f}%" for p, f in sorted(split.items(), key=lambda kv: -kv[1]))))
    path = save_results(cfg.out_dir, "eval", {"config": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__
                                                         if k.startswith("eval_")},
                                              "results": results, "skipped": skipped})
    print_table(f"eval benchmark ({', '.join(cfg.eval_tasks)}, {cfg.eval_episodes} episodes per task and "
                f"checkpoint, {cfg.eval_checkpoints} checkpoint(s), "
                f"{cfg.eval_image_size}px) -> {path}", rows,
                ("agent", "workers", "episodes", "wall s", "episodes/min", "vs 1 worker",
                 "episodes/min w/o start-up", "vs 1 worker", "success",
                 "time split (per-episode seconds summed)"))
    for agent, why in skipped.items():
        print(f"skipped {agent}: {why}")
    return 0
