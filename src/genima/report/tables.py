"""The report's tables beyond the main one: perturbation drops (paper Fig. 5), recipes pooled over training
seeds, the scaling of Genima with training compute and its extrapolation, and the hallucination score of failed
against successful episodes. Each is a :class:`Section`, written the same way to the Markdown and HTML pages."""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from typing import Any

from genima.report.results import PerturbationDrop, Run, SeedPool, task_order
from genima.report.scaling import ScalingPoint


@dataclass(frozen=True)
class Section:
    """A titled table with a note under it, and its chart above it."""

    stem: str  # its records' file, plots/<stem>.json
    title: str
    header: list[str]
    rows: list[list[str]]
    note: str = ""
    records: list[dict[str, Any]] = field(default_factory=list)  # the same numbers for plots/<stem>.json
    figure: str = ""  # its chart (a path relative to the page), shown above the table

    def markdown(self) -> list[str]:
        lines = [f"## {self.title}", ""] + ([f"![{self.title}]({self.figure})", ""] if self.figure else [])
        lines += ["| " + " | ".join(self.header) + " |", "|---|" + "---:|" * (len(self.header) - 1)]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        return lines + (["", self.note, ""] if self.note else [""])


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def _num(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def drop_section(drops: list[PerturbationDrop]) -> Section:
    rows = [[d.agent, d.perturbation.replace("_", " "), _pct(d.unperturbed), _pct(d.perturbed),
             f"{100 * d.drop:+.1f}", str(d.episodes)] for d in drops]
    mean: dict[str, list[float]] = {}
    for d in drops:
        mean.setdefault(d.agent, []).append(d.drop)
    rows += [[f"**{a}**", "**mean drop**", "", "", f"**{100 * sum(v) / len(v):.1f}**", ""] for a, v in mean.items()]
    return Section("perturbation_drops", "Perturbation drops (paper Fig. 5)",
                   ["agent", "perturbation", "unperturbed %", "perturbed %", "drop (points)", "episodes"], rows,
                   "Each perturbed run against the same agent's unperturbed episodes with the same seeds, at the "
                   "same (newest) checkpoint: a paired comparison. Positive: the perturbation costs success.",
                   [{"agent": d.agent, "perturbation": d.perturbation, "unperturbed": d.unperturbed,
                     "perturbed": d.perturbed, "drop": d.drop, "episodes": d.episodes} for d in drops])


def seed_section(pools: list[SeedPool]) -> Section:
    """Each recipe over its training seeds: the pooled rate per task and on average (95 % Wilson interval of all
    its episodes), each seed's average and their standard deviation."""
    tasks = task_order([r for p in pools for r in p.runs])
    rows, records = [], []
    for pool in pools:
        pooled = pool.pooled()
        per_seed = [r.mean for r in pool.runs]
        lo, hi = pooled["ci95_pooled"]
        rows.append([pool.runs[0].agent, pool.group.replace("_", " "), pool.setting,
                     ", ".join(map(str, pool.seeds)),
                     *(_pct(pooled["tasks"][t]["success_rate"]) if t in pooled["tasks"] else "–" for t in tasks),
                     f"**{_pct(pooled['mean_success_rate'])}** ({100 * lo:.0f}-{100 * hi:.0f})",
                     " / ".join(_pct(v) for v in per_seed), _pct(statistics.stdev(per_seed)),
                     str(pooled["episodes"])])
        records.append({"agent": pool.runs[0].agent, "group": pool.group, "setting": pool.setting,
                        "seeds": pool.seeds, "success": pooled["mean_success_rate"], "ci95": [lo, hi],
                        "per_seed": per_seed, "episodes": pooled["episodes"],
                        "tasks": {t: v["success_rate"] for t, v in pooled["tasks"].items()}})
    return Section("seed_pools", "Over training seeds",
                   ["agent", "ablation", "setting", "seeds", *tasks, "mean % (95 % CI)", "per seed %",
                    "std (points)", "episodes"], rows,
                   "A recipe trained from several seeds (the ablation bars `<setting>-seed-<n>`; in a `*_seed` group "
                   "the results profile's own setting), every seed's episodes pooled per task; the mean weighs the "
                   "tasks equally. One training cannot rank two recipes closer than the seeds' spread.", records)


def scaling_section(points: list[ScalingPoint], fit: dict[str, Any] | None) -> Section:
    rows = [[q.kind, str(q.step), _num(q.cpu_minutes, 1), str(q.view_size or "–"), _num(q.median_px),
             _num(q.p90_px), _num(q.median_mm, 1), _pct(q.success), str(q.episodes or "–")] for q in points]
    note = "CPU minutes: the pixel model's training process (user + system) up to that checkpoint."
    if fit is not None:
        at = fit["cpu_minutes_at_target"]
        note += (f" Least-squares line over {fit['points']} success points at {fit['view_size']} px: "
                 f"{100 * fit['per_doubling']:+.1f} points "
                 f"per doubling of compute; it reaches {100 * fit['target']:.0f} % (the oracle) "
                 + (f"at about {at:,.0f} CPU minutes ({at / 60:,.1f} CPU hours)." if at else "never (no gain).")
                 + " A straight line in log-compute, extrapolated: an order of magnitude, not a prediction.")
    header = ["measure", "step", "CPU min", "view px", "median px", "p90 px", "gripper mm (fit)", "success %",
              "episodes"]
    return Section("scaling", "Scaling with training compute", header, rows, note, [q.record() for q in points])


def hallucination_section(runs: list[Run]) -> Section | None:
    """The geometric agent's multi-view fit residual (``agent_info.fit_rms_px_mean``) of failed against
    successful episodes, with a one-sided Mann-Whitney test that failures score higher."""
    from scipy.stats import mannwhitneyu

    rows, records = [], []
    for run in runs:
        scores = [(float(r["agent_info"]["fit_rms_px_mean"]), bool(r["success"])) for r in run.episodes()
                  if (r.get("agent_info") or {}).get("fit_rms_px_mean") is not None]
        failed = [s for s, ok in scores if not ok]
        passed = [s for s, ok in scores if ok]
        if not failed or not passed:
            continue
        p = float(mannwhitneyu(failed, passed, alternative="greater").pvalue)
        med = {"failed": statistics.median(failed), "passed": statistics.median(passed)}
        rows.append([run.label, str(len(passed)), _num(med["passed"]), str(len(failed)), _num(med["failed"]),
                     f"{p:.3g}"])
        records.append({"run": run.label, "successes": len(passed), "failures": len(failed),
                        "median_success_px": med["passed"], "median_failure_px": med["failed"], "p_value": p})
    if not rows:
        return None
    return Section("hallucination", "Hallucination score: the fit's multi-view residual",
                   ["run", "successes", "median residual px", "failures", "median residual px", "p (failed > ok)"],
                   rows, "Per episode, the mean over its queries of the RMS pixel residual of one arm configuration "
                   "fitted to the spheres drawn in all static views: drawings the views disagree on score high. "
                   "p: one-sided Mann-Whitney U test that failed episodes score higher.", records)
