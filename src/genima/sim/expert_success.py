"""``python -m genima.sim.expert_success [TASK ...] [--seeds N]``: the scripted experts' success rate per task
(physics only, no rendering; the numbers in docs/results.md "Expert success")."""

from __future__ import annotations

import argparse

from genima.sim.collect import run_expert_episode
from genima.sim.config import SimConfig


def measure(task: str, seeds: int) -> tuple[int, list[tuple[int, str]]]:
    from genima.sim.env import PandaEnv

    env = PandaEnv(task, SimConfig(image_size=16), render=False)
    failures = []
    for seed in range(seeds):
        episode, reason = run_expert_episode(env, seed)
        if episode is None:
            failures.append((seed, reason or ""))
    return seeds - len(failures), failures


def main(argv: list[str] | None = None) -> int:
    from genima.sim.tasks import task_names

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("tasks", nargs="*", help="tasks (default: all registered)")
    p.add_argument("--seeds", type=int, default=20)
    args = p.parse_args(argv)
    print("| task | expert success | seeds failed |\n|---|---|---|")
    for task in args.tasks or task_names():
        ok, failures = measure(task, args.seeds)
        failed = ", ".join(f"{s} ({r.split(':')[0]})" for s, r in failures) or "-"
        print(f"| {task} | {ok}/{args.seeds} ({100 * ok / args.seeds:.0f} %) | {failed} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
