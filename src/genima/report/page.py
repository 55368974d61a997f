"""``genima report results=[DIRS] out_dir=OUT``: Markdown and HTML pages of evaluation results.

``OUT/`` gets

* ``report.md`` and ``report.html``: the success table in the layout of the paper's Table 1 (tasks x
  agents, best of each row in bold, mean over tasks last), a per-task bar chart, the perturbation chart
  (Fig. 5) and ablation plots (Fig. 4) when such runs exist (with the recipes an ablation retrained from
  several seeds pooled over them), time per episode spent in each part, sample
  drawn target images and links to rollout videos (copied into ``OUT/media`` so the folder is portable);
* ``metrics.json``: ``{run label: {task: success rate, ..., "mean": ...}}``, read by ``dvc metrics show``
  (also written to ``metrics_file`` when set: the root pipeline's git-tracked ``metrics.json``, which holds a
  known-good tiny run, so that ``dvc metrics diff`` compares a user's run with it);
* ``plots/*.json`` and ``plots/*.csv``: flat records for ``dvc plots show`` (``success_by_task``,
  ``perturbations``, ``ablation_<name>``) and ``plots/*.png`` figures.
"""

from __future__ import annotations

import csv
import html
import io
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

from genima.config import save_resolved_config
from genima.fileio import atomic_path, write_json, write_text
from genima.log import get_logger
from genima.report import plots
from genima.report.config import ReportConfig
from genima.report.results import (
    Run,
    Table,
    ablation_groups,
    find_runs,
    perturbation_drops,
    perturbation_groups,
    seed_pools,
    spatial_runs,
    timing_rows,
)
from genima.report.scaling import error_points, extrapolate, success_points
from genima.report.tables import Section, drop_section, hallucination_section, scaling_section, seed_section

log = get_logger("genima.report")

#: Sample target images and videos copied per run.
MEDIA_PER_RUN = 2


def pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def metrics(runs: list[Run]) -> dict[str, Any]:
    """``dvc metrics show`` reads nested numbers: run label -> task -> success rate (and mean, episodes)."""
    return {r.label: {**{t: round(float(v["success_rate"]), 4) for t, v in r.tasks.items()},
                      "mean": round(r.mean, 4),
                      "episodes": int(sum(int(v.get("episodes", 0)) for v in r.tasks.values()))}
            for r in runs}


def plot_records(table: Table, pert: dict[str, dict[str, Run]], abl: dict[str, list[Run]]) -> dict[str, list[dict]]:
    """Flat records (one row per bar) for ``dvc plots show``; keys are file stems under ``plots/``."""
    out: dict[str, list[dict]] = {"success_by_task": []}
    for j, r in enumerate(table.columns):
        for i, task in enumerate(table.rows):
            v = table.cells[i][j]
            if v is not None:
                out["success_by_task"].append({"task": task, "agent": r.label, "success": round(100 * v, 2)})
    if pert:
        out["perturbations"] = [{"perturbation": c, "agent": a, "success": round(100 * run.mean, 2)}
                                for a, g in pert.items() for c, run in g.items()]
    for name, rs in abl.items():
        out[f"ablation_{name}"] = [{"value": r.ablation_value, "agent": r.agent, "success": round(100 * r.mean, 2)}
                                   for r in rs]
    return out


def _write_csv(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, buf.getvalue())


def _copy(src: Path, dst: Path) -> Path:
    with atomic_path(dst, suffix=src.suffix) as tmp:
        shutil.copyfile(src, tmp)
    return dst


def collect_media(runs: list[Run], out_dir: Path) -> dict[str, dict[str, list[str]]]:
    """Copy a few target images and videos of each run under ``out_dir/media``; paths relative to out_dir."""
    media: dict[str, dict[str, list[str]]] = {}
    for k, r in enumerate(runs):
        dest = out_dir / "media" / f"{k:02d}_{r.path.name}"
        images, videos = [], []
        for tdir in list(r.info.get("targets") or [])[:MEDIA_PER_RUN]:
            first = sorted((r.path / tdir).glob("query_*.png"))[:1]
            for img in first:
                images.append(str(_copy(img, dest / f"{Path(tdir).name}_{img.name}").relative_to(out_dir)))
        for vid in list(r.info.get("videos") or [])[:MEDIA_PER_RUN]:
            if (r.path / vid).is_file():
                videos.append(str(_copy(r.path / vid, dest / Path(vid).name).relative_to(out_dir)))
        if images or videos:
            media[r.label] = {"images": images, "videos": videos}
    return media


def target_accuracy(paths: list[str], out_dir: Path) -> list[dict[str, Any]]:
    """Rows of drawn-target accuracy (``genima eval targets``) found at ``paths`` (folders or JSON files)."""
    from genima.fileio import read_json

    rows = []
    for p in map(Path, paths):
        files = [p] if p.is_file() else sorted(p.rglob("target_accuracy.json")) if p.is_dir() else []
        for f in files:
            try:
                acc = read_json(f)
                centre = acc.get("centre_error_px") or {}
                row = {"name": f.parent.name, "backend": acc.get("backend", "?"), "frames": acc.get("frames", 0),
                       "detection_rate": acc.get("detection_rate"),
                       "false_positive_rate": acc.get("false_positive_rate"),
                       "median_px": centre.get("median"), "p90_px": centre.get("p90"),
                       "gripper_accuracy": acc.get("gripper_accuracy"),
                       "per_link_median_px": {k: (v.get("centre_error_px") or {}).get("median")
                                              for k, v in (acc.get("per_link") or {}).items()},
                       "samples": None}
            except (ValueError, AttributeError) as exc:
                log.warning("skipping %s: %s", f, exc)
                continue
            if (f.parent / "samples.png").is_file():
                row["samples"] = str(_copy(f.parent / "samples.png", out_dir / "media" / f"targets_{row['name']}.png")
                                     .relative_to(out_dir))
            rows.append(row)
    return rows


def _fmt(v: Any, pct_: bool = False) -> str:
    if v is None:
        return "–"
    return f"{100 * v:.1f} %" if pct_ else f"{v:.2f}"


def header_lines() -> list[str]:
    import datetime
    import subprocess

    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    when = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    return [f"generated {when}" + (f", genima at git {rev}" if rev else "")]


def markdown(table: Table, figures: dict[str, str], timings: list[dict[str, Any]],
             media: dict[str, dict[str, list[str]]], runs: list[Run], accuracy: list[dict[str, Any]] | None = None,
             title: str = "genima evaluation report", sections: list[Section] | None = None) -> str:
    cols = table.columns
    lines = [f"# {title}", "", *header_lines(), "",
             "Success rates (%) per task, best of each row in bold (paper Table 1 layout); "
             "95 % Wilson intervals in the HTML page and in each run's eval_info.json.", ""]
    if cols:
        lines.append("| Task | " + " | ".join(r.label for r in cols) + " |")
        lines.append("|---|" + "---:|" * len(cols))
        for i, task in enumerate(table.rows):
            star = ["*" if task == "average" and j in table.partial else "" for j in range(len(cols))]
            cells = [(f"**{pct(v)}**" if j in table.best[i] else pct(v)) + star[j]
                     for j, v in enumerate(table.cells[i])]
            name = f"**{task}**" if task == "average" else f"`{task}`"
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        if table.partial:
            lines += ["", "\\* mean over the tasks this agent was evaluated on (not all rows)."]
        lines += ["", "Episodes per task: " + ", ".join(
            f"{r.label} {max((int(v.get('episodes', 0)) for v in r.tasks.values()), default=0)}" for r in cols), ""]
    for title, fig in figures.items():
        lines += [f"## {title}", "", f"![{title}]({fig})", ""]
    for section in sections or []:
        lines += section.markdown()
    if timings:
        keys = sorted({k for t in timings for k in t if k != "label"})
        lines += ["## Seconds per episode", "", "| Run | " + " | ".join(keys) + " |", "|---|" + "---:|" * len(keys)]
        lines += [f"| {t['label']} | " + " | ".join(f"{t.get(k, 0.0):.2f}" for k in keys) + " |" for t in timings]
        lines.append("")
    if accuracy:
        lines += ["## Drawn-target accuracy (held-out frames, `genima eval targets`)", "",
                  "| checkpoint | backend | frames | detected | false pos. | median centre error px | p90 px "
                  "| gripper |",
                  "|---|---|---:|---:|---:|---:|---:|---:|"]
        lines += [f"| {a['name']} | {a['backend']} | {a['frames']} | {_fmt(a['detection_rate'], True)} | "
                  f"{_fmt(a['false_positive_rate'], True)} | {_fmt(a['median_px'])} | {_fmt(a['p90_px'])} | "
                  f"{_fmt(a['gripper_accuracy'], True)} |" for a in accuracy]
        lines += [""] + [f"![target samples]({a['samples']})" for a in accuracy if a["samples"]] + [""]
    if media:
        lines += ["## Drawn targets and rollouts", ""]
        for lab, m in media.items():
            lines.append(f"**{lab}**: " + " ".join(f"![target]({p})" for p in m["images"]) + " " +
                         " ".join(f"[video {i + 1}]({p})" for i, p in enumerate(m["videos"])))
            lines.append("")
    lines += ["## Runs", ""] + [f"- **{r.label}**: `{r.path}` ({r.info.get('protocol', '')})" for r in runs] + [""]
    return "\n".join(lines)


def render_html(table: Table, figures: dict[str, str], timings: list[dict[str, Any]],
                media: dict[str, dict[str, list[str]]], runs: list[Run], accuracy: list[dict[str, Any]] | None = None,
                title: str = "genima evaluation report", sections: list[Section] | None = None) -> str:
    from jinja2 import Environment, PackageLoader, select_autoescape

    env = Environment(loader=PackageLoader("genima.report", "templates"), autoescape=select_autoescape(["html"]))
    rows = []
    for i, task in enumerate(table.rows):
        cells = []
        for j, v in enumerate(table.cells[i]):
            run = table.columns[j]
            ci = (run.mean_ci() if task == "average"
                  else run.tasks.get(task, {}).get("ci95") if v is not None else None)
            cells.append({"value": pct(v) + ("*" if task == "average" and j in table.partial else ""),
                          "best": j in table.best[i],
                          "ci": f"{100 * ci[0]:.0f}–{100 * ci[1]:.0f}" if ci else ""})
        rows.append({"task": task, "cells": cells, "average": task == "average"})
    keys = sorted({k for t in timings for k in t if k != "label"})
    return env.get_template("report.html.j2").render(
        columns=table.columns, rows=rows, figures=figures, timings=timings, timing_keys=keys, media=media,
        runs=runs, accuracy=accuracy or [], fmt=_fmt, partial=bool(table.partial), title=title,
        sections=sections or [],
        header=" · ".join(header_lines()),
        escape=html.escape)


def run(cfg: ReportConfig) -> int:
    out_dir = Path(cfg.out_dir)
    runs = find_runs(cfg.results)
    main = [r for r in runs if r.kind == "main"] or runs
    table = Table.build(main)
    pert = perturbation_groups(runs)
    abl = ablation_groups(runs)
    save_resolved_config(cfg, out_dir)
    figures = {"Success per task": str(plots.success_by_task(table, out_dir / "plots" / "success_by_task.png")
                                       .relative_to(out_dir))}
    if pert:
        figures["Perturbations (paper Fig. 5)"] = str(
            plots.perturbations(pert, out_dir / "plots" / "perturbations.png").relative_to(out_dir))
    spatial = spatial_runs(runs)
    if spatial:
        figures["Spatial generalization (paper Fig. 6)"] = str(
            plots.spatial(spatial, out_dir / "plots" / "spatial.png").relative_to(out_dir))
    for name, rs in abl.items():
        figures[f"Ablation: {name.replace('_', ' ')} (paper Fig. 4)"] = str(
            plots.ablation(name, rs, out_dir / "plots" / f"ablation_{name}.png").relative_to(out_dir))
    sections: list[Section] = []
    drops = perturbation_drops(pert)
    if drops:
        chart = plots.perturbation_drops(drops, out_dir / "plots" / "perturbation_drops.png")
        sections.append(replace(drop_section(drops), figure=str(chart.relative_to(out_dir))))
    pools = seed_pools(abl)
    if pools:
        sections.append(seed_section(pools))
    scaling_runs = find_runs(cfg.scaling, required=False)
    points = error_points(cfg.scaling) + success_points(main + scaling_runs)
    if points:
        oracle = next((r.mean for r in main if r.agent == "oracle"), None)
        chart = plots.scaling(points, out_dir / "plots" / "scaling.png")
        sections.append(replace(scaling_section(points, extrapolate(points, oracle) if oracle is not None else None),
                                figure=str(chart.relative_to(out_dir))))
    hallucination = hallucination_section(main)
    if hallucination is not None:
        sections.append(hallucination)
    for section in sections:
        write_json(out_dir / "plots" / f"{section.stem}.json", section.records)
    for stem, rows in plot_records(table, pert, abl).items():
        if rows:
            write_json(out_dir / "plots" / f"{stem}.json", rows)
            _write_csv(out_dir / "plots" / f"{stem}.csv", rows)
    accuracy = target_accuracy(cfg.target_accuracy, out_dir)
    m = metrics(runs)
    for a in accuracy:  # dvc metrics: drawn-target accuracy next to the success rates
        m[f"targets/{a['name']}"] = {k: a[k] for k in ("detection_rate", "median_px", "gripper_accuracy")
                                     if isinstance(a[k], (int, float))}
    write_json(out_dir / "metrics.json", m)
    if cfg.metrics_file:
        write_json(Path(cfg.metrics_file), m)
    timings = timing_rows(runs)
    media = collect_media(runs, out_dir)
    write_text(out_dir / "report.md", markdown(table, figures, timings, media, runs, accuracy, cfg.title, sections))
    write_text(out_dir / "report.html",
               render_html(table, figures, timings, media, runs, accuracy, cfg.title, sections))
    log.info("report of %d run(s) -> %s", len(runs), out_dir / "report.html")
    return 0
