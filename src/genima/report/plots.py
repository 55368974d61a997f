"""Report figures (matplotlib, Agg): success per task, perturbations and their drops (paper Fig. 5), ablations
(Fig. 4), spatial generalization (Fig. 6), and the scaling of the drawn targets with training compute."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from genima.fileio import atomic_path
from genima.report.results import PerturbationDrop, Run, Table
from genima.report.scaling import ScalingPoint

PALETTE = ["#3b6ea8", "#e07b39", "#5a9e55", "#c2464b", "#8267b3", "#8c6d5a", "#d17fb8", "#7f7f7f"]


def _save(fig: plt.Figure, path: Path) -> Path:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _ci_err(run: Run, task: str | None) -> tuple[float, float]:
    """Lower/upper error-bar lengths (in %) of a run's task rate, or of its mean (pooled interval)."""
    if task is None:
        lo, hi = run.mean_ci()
        v = run.mean
    else:
        t = run.tasks[task]
        lo, hi = t.get("ci95", [0.0, 1.0])
        v = t["success_rate"]
    return 100 * max(0.0, v - lo), 100 * max(0.0, hi - v)


def success_by_task(table: Table, path: Path) -> Path:
    """Grouped bars: tasks (+ average) on x, one bar per agent, 95 % intervals as error bars."""
    runs, rows = table.columns, table.rows
    x = np.arange(len(rows))
    width = 0.8 / max(1, len(runs))
    fig, ax = plt.subplots(figsize=(max(5.5, 1.3 * len(rows) + 1.5), 3.4))
    for j, r in enumerate(runs):
        vals = [100 * (v if v is not None else 0.0) for v in (row[j] for row in table.cells)]
        errs = np.array([_ci_err(r, t if t != "average" else None) if r.rate(t) is not None or t == "average"
                         else (0.0, 0.0) for t in rows]).T
        ax.bar(x + (j - (len(runs) - 1) / 2) * width, vals, width, yerr=errs, capsize=2, label=r.label,
               color=PALETTE[j % len(PALETTE)], error_kw={"elinewidth": 0.8, "alpha": 0.7})
    ax.set_xticks(x, [t.replace("_", " ") for t in rows], rotation=20, ha="right")
    _success_axis(ax, "success (%)")
    ax.legend(frameon=False, fontsize=8, ncols=min(4, len(runs)), loc="upper left", bbox_to_anchor=(0, 1.18))
    return _save(fig, path)


def _success_axis(ax: Any, label: str) -> None:
    """The y axis every success chart shares: percent, light grid, no top/right frame."""
    ax.set_ylabel(label)
    ax.set_ylim(0, 105)
    ax.grid(axis="y", alpha=0.3)
    ax.spines[["top", "right"]].set_visible(False)


def perturbations(groups: dict[str, dict[str, Run]], path: Path) -> Path:
    """Like the paper's Fig. 5: mean success without and with each perturbation, one bar per agent."""
    cats: list[str] = []
    for g in groups.values():
        cats += [c for c in g if c not in cats]
    cats = sorted(cats, key=lambda c: (c != "none", c))
    x = np.arange(len(cats))
    width = 0.8 / max(1, len(groups))
    fig, ax = plt.subplots(figsize=(max(5.5, 1.2 * len(cats) + 1.5), 3.2))
    for j, (agent, g) in enumerate(groups.items()):
        vals = [100 * g[c].mean if c in g else np.nan for c in cats]
        errs = np.array([_ci_err(g[c], None) if c in g else (0.0, 0.0) for c in cats]).T
        ax.bar(x + (j - (len(groups) - 1) / 2) * width, vals, width, yerr=errs, capsize=2, label=agent,
               color=PALETTE[j % len(PALETTE)], error_kw={"elinewidth": 0.8, "alpha": 0.7})
    ax.set_xticks(x, [c.replace("_", " ") for c in cats], rotation=15, ha="right")
    _success_axis(ax, "mean success (%)")
    ax.legend(frameon=False, fontsize=8)
    ax.set_title("Perturbations", fontsize=10)
    return _save(fig, path)


def perturbation_drops(drops: list[PerturbationDrop], path: Path) -> Path:
    """The drop of each agent's success (percentage points) under each perturbation, against the same
    episodes unperturbed: what the paper's Fig. 5 argues (Genima drops little, ACT on RGB a lot)."""
    agents = list(dict.fromkeys(d.agent for d in drops))
    cats = list(dict.fromkeys(d.perturbation for d in drops))
    x = np.arange(len(cats))
    width = 0.8 / max(1, len(agents))
    fig, ax = plt.subplots(figsize=(max(5.5, 1.2 * len(cats) + 1.5), 3.2))
    for j, agent in enumerate(agents):
        by = {d.perturbation: d for d in drops if d.agent == agent}
        vals = [100 * by[c].drop if c in by else np.nan for c in cats]
        ax.bar(x + (j - (len(agents) - 1) / 2) * width, vals, width, label=agent, color=PALETTE[j % len(PALETTE)])
    ax.axhline(0, color="#555555", lw=0.8)
    ax.set_xticks(x, [c.replace("_", " ") for c in cats], rotation=15, ha="right")
    ax.set_ylabel("drop in success (points)")
    ax.grid(axis="y", alpha=0.3)
    ax.spines[["top", "right"]].set_visible(False)
    ax.legend(frameon=False, fontsize=8)
    ax.set_title("Drop under each perturbation (same checkpoint and seeds)", fontsize=10)
    return _save(fig, path)


def _by_view_size(ax: Any, points: list[ScalingPoint], sizes: list[int | None],
                  value: Callable[[ScalingPoint], float | None], marker: str) -> None:
    """One line per view size of ``value`` against CPU minutes, coloured by the size's place in ``sizes``."""
    for size in sorted({q.view_size for q in points}, key=str):
        series = sorted((q for q in points if q.view_size == size and value(q) is not None),
                        key=lambda q: q.cpu_minutes)
        if series:
            ax.plot([q.cpu_minutes for q in series], [value(q) for q in series], marker,
                    color=PALETTE[sizes.index(size)], label=f"{size} px views")


def scaling(points: list[ScalingPoint], path: Path) -> Path:
    """Drawn-target error (median px at the model's own view size, and mm after the kinematic fit where
    measured) and Genima's success against the pixel model's training CPU minutes, one series per view size."""
    fig, (err_ax, mm_ax, ok_ax) = plt.subplots(1, 3, figsize=(11.5, 3.3))
    timed = [q for q in points if q.cpu_minutes is not None]
    sizes = sorted({q.view_size for q in timed}, key=str)
    errors = [q for q in timed if q.kind == "error"]
    _by_view_size(err_ax, errors, sizes, lambda q: q.median_px, "o-")
    _by_view_size(mm_ax, errors, sizes, lambda q: q.median_mm, "s-")
    _by_view_size(ok_ax, [q for q in timed if q.kind == "success"], sizes,
                  lambda q: None if q.success is None else 100 * q.success, "o-")
    err_ax.set_ylabel("median sphere-centre error (px)")
    mm_ax.set_ylabel("gripper error after the fit (mm)")
    for ax in (err_ax, mm_ax):
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    _success_axis(ok_ax, "Genima success (%)")
    for ax in (err_ax, mm_ax, ok_ax):
        ax.set_xlabel("pixel model training (CPU minutes)")
        ax.set_xscale("log", base=2)
        ax.spines[["top", "right"]].set_visible(False)
        if ax.lines:
            ax.legend(frameon=False, fontsize=7)
    fig.suptitle("Scaling with the pixel model's training compute", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def ablation(name: str, runs: list[Run], path: Path) -> Path:
    """Like the paper's Fig. 4: mean success over tasks for each value of one ablated setting."""
    fig, ax = plt.subplots(figsize=(4.2, 0.45 * len(runs) + 1.2))
    y = np.arange(len(runs))
    vals = [100 * r.mean for r in runs]
    errs = np.array([_ci_err(r, None) for r in runs]).T
    ax.barh(y, vals, xerr=errs, color=PALETTE[0], capsize=2, error_kw={"elinewidth": 0.8, "alpha": 0.7})
    for yi, v, up in zip(y, vals, errs[1], strict=True):
        ax.text(min(v + up + 2, 97), yi, f"{v:.0f}", va="center", fontsize=8)
    ax.set_yticks(y, [r.ablation_value or r.label for r in runs])
    ax.invert_yaxis()
    ax.set_xlim(0, 110)
    ax.set_xlabel("mean success (%)")
    ax.set_title(name.replace("_", " "), fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    ax.spines[["top", "right"]].set_visible(False)
    return _save(fig, path)


def spatial(runs: list[Run], path: Path) -> Path:
    """Like the paper's Fig. 6: per run, the training demonstrations' object placements and the held-out test
    placements coloured by success, over the task's pose range (x, y as fractions of their ranges)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(3.4 * len(runs), 3.4), squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        train = np.array(run.train_placements()).reshape(-1, 2)
        test = run.placements()
        ax.add_patch(plt.Rectangle((0.5, 0.5), 0.5, 0.5, color="#eeeeee", zorder=0, label="held-out region"))
        ax.scatter(train[:, 0], train[:, 1], s=10, c="#9a9a9a", label="training demos")
        for ok, color, name in ((True, PALETTE[2], "test: success"), (False, PALETTE[3], "test: failure")):
            pts = np.array([(u, v) for u, v, s in test if s == ok]).reshape(-1, 2)
            ax.scatter(pts[:, 0], pts[:, 1], s=18, c=color, label=name)
        rate = sum(s for _, _, s in test) / len(test) if test else 0.0
        ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="x (fraction of range)", ylabel="y (fraction of range)",
               title=f"{run.label}: {100 * rate:.0f} % on held-out")
        ax.set_aspect("equal")
    axes[0][0].legend(frameon=False, fontsize=7, loc="lower left")
    return _save(fig, path)
