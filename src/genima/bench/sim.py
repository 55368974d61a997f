"""``genima bench sim``: environment steps per second with the four views rendered (vs physics alone, in
the same run), and ``genima collect`` demos per minute with 1 and 2 workers (ratio = scaling)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from genima.bench.common import best_of, print_table, save_results
from genima.bench.config import BenchConfig
from genima.log import get_logger
from genima.sim.config import CollectConfig, SimConfig

log = get_logger(__name__)


def _steps_per_second(task: str, size: int, render: bool, steps: int, repeats: int) -> float:
    from genima.sim.env import PandaEnv

    env = PandaEnv(task, SimConfig(image_size=size), render=render)
    env.reset(seed=0)
    actions = env.expert_plan().actions()
    actions = np.concatenate([actions] * (1 + steps // len(actions)))[:steps]

    def episode() -> None:
        env.reset(seed=0)
        for a in actions:
            env.step(a)

    seconds = best_of(episode, repeats)
    env.close()
    return steps / seconds


def _demos_per_minute(cfg: BenchConfig, workers: int, root: Path) -> float:
    from genima.sim.collect import run as collect

    ccfg = CollectConfig(tasks=[cfg.sim_task], episodes_per_task=cfg.sim_collect_episodes, workers=workers,
                         out_dir=str(root / f"workers{workers}"), seed=0,
                         sim=SimConfig(image_size=cfg.sim_collect_image_size))
    start = time.perf_counter()
    collect(ccfg)
    return cfg.sim_collect_episodes / ((time.perf_counter() - start) / 60.0)


def run(cfg: BenchConfig) -> int:
    results: dict = {"task": cfg.sim_task, "steps": cfg.sim_steps}
    physics = _steps_per_second(cfg.sim_task, cfg.sim_image_sizes[0], False, cfg.sim_steps, cfg.repeats)
    rows = [("physics + FK only (no rendering)", f"{physics:.0f}", "1.00")]
    results["physics_steps_per_s"] = physics
    for size in cfg.sim_image_sizes:
        sps = _steps_per_second(cfg.sim_task, size, True, cfg.sim_steps, cfg.repeats)
        results[f"steps_per_s_{size}"] = sps
        rows.append((f"4 views at {size}x{size}", f"{sps:.1f}", f"{sps / physics:.3f}"))
    print_table(f"env steps/s, task {cfg.sim_task} (best of {cfg.repeats})", rows, ("setting", "steps/s", "ratio"))
    rows = []
    with tempfile.TemporaryDirectory(prefix="genima-bench-sim-") as tmp:
        base = None
        for workers in cfg.sim_workers:
            dpm = _demos_per_minute(cfg, workers, Path(tmp))
            base = base or dpm
            results[f"demos_per_min_{workers}_workers"] = dpm
            rows.append((str(workers), f"{dpm:.2f}", f"{dpm / base:.2f}"))
    print_table(f"collect demos/min ({cfg.sim_collect_episodes} demos of {cfg.sim_task} at "
                f"{cfg.sim_collect_image_size} px)", rows, ("workers", "demos/min", "speed-up"))
    path = save_results(cfg.out_dir, "sim", results)
    log.info(f"results in {path}")
    return 0
