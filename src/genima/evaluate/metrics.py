"""Success statistics: Wilson intervals and the per-task aggregation written to ``eval_info.json``.

The paper (§3, Table 1) reports success rates in percent over 50 episodes per task and the last three
checkpoints. A 95 % Wilson score interval is reported beside each rate: with 10-50 episodes a normal
approximation gives intervals outside [0, 1] at 0 % and 100 %, the Wilson interval does not.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

#: z for a two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion, as fractions in [0, 1].

    ``n == 0`` gives ``(0.0, 1.0)``: nothing is known.
    """
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def task_summary(records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Counts, success rate and 95 % CI of one task's episode records.

    Episodes that ended in an error count as failures in the rate (a crash is not a success) and are
    also counted separately, so a reader can tell a weak agent from a broken run.
    """
    records = list(records)
    n = len(records)
    successes = sum(1 for r in records if r.get("success"))
    errors = sum(1 for r in records if r.get("reason") == "error")
    lo, hi = wilson_interval(successes, n)
    steps = [int(r.get("steps", 0)) for r in records]
    return {
        "episodes": n,
        "successes": successes,
        "errors": errors,
        "success_rate": successes / n if n else 0.0,
        "ci95": [lo, hi],
        "mean_steps": sum(steps) / n if n else 0.0,
        "reasons": _count(r.get("reason", "unknown") for r in records),
        "time_s": {k: sum(float(r.get("time_s", {}).get(k, 0.0)) for r in records)
                   for k in sorted({k for r in records for k in r.get("time_s", {})})},
    }


def aggregate(records: Iterable[Mapping[str, Any]], tasks: list[str] | None = None) -> dict[str, Any]:
    """Per-task summaries plus their mean (tasks weighted equally, like the paper's "average" row).

    ``tasks`` fixes the order and includes tasks without episodes (rate 0, 0 episodes); by default the
    tasks found in ``records`` in sorted order.
    """
    records = list(records)
    by_task: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        by_task.setdefault(str(r["task"]), []).append(r)
    order = list(tasks) if tasks is not None else sorted(by_task)
    per_task = {t: task_summary(by_task.get(t, [])) for t in order}
    n = sum(s["episodes"] for s in per_task.values())
    successes = sum(s["successes"] for s in per_task.values())
    rates = [s["success_rate"] for s in per_task.values() if s["episodes"]]
    lo, hi = wilson_interval(successes, n)
    return {
        "tasks": per_task,
        "mean_success_rate": sum(rates) / len(rates) if rates else 0.0,
        "episodes": n,
        "successes": successes,
        "errors": sum(s["errors"] for s in per_task.values()),
        "ci95_pooled": [lo, hi],
    }


def average_runs(runs: Mapping[str, Mapping[str, Any]], tasks: list[str]) -> dict[str, Any]:
    """The paper's protocol: per-task success averaged over checkpoints (§3, "last three checkpoints").

    ``runs`` maps a checkpoint name to its :func:`aggregate` result. The episodes of all checkpoints are
    pooled for the counts and the Wilson interval (50 x 3 = 150 per task in the paper).
    """
    per_task: dict[str, Any] = {}
    for t in tasks:
        parts = [r["tasks"][t] for r in runs.values() if t in r["tasks"]]
        n = sum(p["episodes"] for p in parts)
        s = sum(p["successes"] for p in parts)
        lo, hi = wilson_interval(s, n)
        per_task[t] = {
            "episodes": n, "successes": s, "errors": sum(p["errors"] for p in parts),
            "success_rate": s / n if n else 0.0, "ci95": [lo, hi],
            "per_checkpoint": {name: r["tasks"][t]["success_rate"] for name, r in runs.items() if t in r["tasks"]},
        }
    rates = [v["success_rate"] for v in per_task.values() if v["episodes"]]
    n = sum(v["episodes"] for v in per_task.values())
    s = sum(v["successes"] for v in per_task.values())
    lo, hi = wilson_interval(s, n)
    return {"tasks": per_task, "mean_success_rate": sum(rates) / len(rates) if rates else 0.0,
            "episodes": n, "successes": s, "errors": sum(v["errors"] for v in per_task.values()),
            "ci95_pooled": [lo, hi], "checkpoints": list(runs)}


def _count(items: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for it in items:
        out[it] = out.get(it, 0) + 1
    return dict(sorted(out.items()))
