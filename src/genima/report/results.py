"""Reading evaluation folders and arranging them like the paper: Table 1, Fig. 5 perturbations, Fig. 4 ablations.

An evaluation folder is one with an ``eval_info.json`` (written by ``genima eval``). Runs are split into
*main* runs (no perturbation, no ablation: the columns of the success table), *perturbation* runs (compared
with the main run of the same agent, paper Fig. 5) and *ablation* runs (grouped by ``ablation``, Fig. 4). The
ablation bars that retrain one recipe from other seeds are pooled per recipe (:func:`seed_pools`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from genima.errors import GenimaError
from genima.fileio import read_json
from genima.log import get_logger

EVAL_INFO = "eval_info.json"


class ResultsError(GenimaError):
    """Result folders that cannot be reported (none found, unreadable eval_info.json)."""


@dataclass
class Run:
    """One evaluation: its folder, label and per-task results."""

    path: Path
    label: str
    agent: str
    tasks: dict[str, dict[str, Any]]
    mean: float
    perturb: list[str] = field(default_factory=list)
    ablation: str = ""
    ablation_value: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        if self.ablation:
            return "ablation"
        if self.region != "all":
            return "spatial"
        return "perturbation" if self.perturb else "main"

    @property
    def region(self) -> str:
        """Where the run placed the task objects (``sim.region``): all, or a held-out test region."""
        return str(((self.info.get("config") or {}).get("sim") or {}).get("region", "all"))

    def episodes(self) -> list[dict[str, Any]]:
        """Every recorded episode that ran (errored ones left out)."""
        records = (read_json(p) for p in sorted((self.path / "episodes").rglob("*.json")))
        return [r for r in records if r.get("reason") != "error"]

    def newest_checkpoint(self) -> str:
        """The name of the newest checkpoint set the run evaluated ("" for a run of one)."""
        return list(self.info.get("per_checkpoint") or {""})[-1]

    def newest_models(self) -> dict[str, str] | None:
        """Content digests of the models of its newest checkpoint set (``run.json``; None where not recorded)."""
        from genima.evaluate.rollout import RUN_FILE

        path = self.path / RUN_FILE
        sets = (read_json(path).get("checkpoints") or {}) if path.is_file() else {}
        return sets.get(self.newest_checkpoint()) if sets else None

    def placements(self) -> list[tuple[float, float, bool]]:
        """(u, v, success) of every recorded episode (object placement as fractions of the pose range)."""
        return [(float(r["placement"][0]), float(r["placement"][1]), bool(r.get("success")))
                for r in self.episodes() if r.get("placement") is not None]

    def train_placements(self) -> list[tuple[float, float]]:
        """(u, v) of the demonstrations the run's models were trained on (``eval.train_demos``), if at hand."""
        from genima.data.store import EpisodeStore

        demos = (self.info.get("config") or {}).get("train_demos")
        if not demos or not (Path(demos) / "dataset.json").is_file():
            return []
        store = EpisodeStore(demos)
        points = []
        for key in store:
            with store.open(key) as r:
                placement = (r.meta.get("extra") or {}).get("placement")
            if placement is not None:
                points.append((float(placement[0]), float(placement[1])))
        return points

    def rate(self, task: str) -> float | None:
        t = self.tasks.get(task)
        return None if t is None or not t.get("episodes") else float(t["success_rate"])

    def mean_ci(self) -> tuple[float, float]:
        lo, hi = self.info.get("ci95_pooled", [0.0, 1.0])
        return float(lo), float(hi)


def find_runs(paths: list[str | Path], required: bool = True) -> list[Run]:
    """Every evaluation folder at or under ``paths`` (sorted by path), labels made unique. ``required=False``:
    paths that do not exist or hold none give no runs instead of an error."""
    infos: list[Path] = []
    for p in map(Path, paths):
        if (p / EVAL_INFO).is_file():
            infos.append(p / EVAL_INFO)
        elif p.is_dir():
            infos.extend(sorted(p.rglob(EVAL_INFO)))
        elif required:
            raise ResultsError(f"results path {p} does not exist")
    if not infos and not required:
        return []
    if not infos:
        raise ResultsError(f"no {EVAL_INFO} found under {[str(p) for p in paths]}; run `genima eval` first")
    runs = [load_run(i) for i in sorted(set(infos))]
    seen: dict[tuple[str, str], int] = {}
    for r in runs:  # unique within a kind (main table columns, perturbation bars, ablation bars)
        seen[r.kind, r.label] = seen.get((r.kind, r.label), 0) + 1
    for r in runs:  # the run in the folder named like the label keeps it; the others get their folder's name
        if seen[r.kind, r.label] > 1 and r.path.name != r.label:
            r.label = f"{r.label} ({r.path.name})"
    return runs


def load_run(info_path: Path) -> Run:
    try:
        info = read_json(info_path)
        return Run(path=info_path.parent, label=str(info.get("label") or info["agent"]), agent=str(info["agent"]),
                   tasks=dict(info["tasks"]), mean=float(info["mean_success_rate"]),
                   perturb=list(info.get("perturb") or []), ablation=str(info.get("ablation") or ""),
                   ablation_value=str(info.get("ablation_value") or ""), info=info)
    except (KeyError, TypeError, ValueError) as exc:
        raise ResultsError(f"{info_path}: not a genima eval_info.json ({exc})") from None


def task_order(runs: list[Run]) -> list[str]:
    order: list[str] = []
    for r in runs:
        order += [t for t in r.tasks if t not in order]
    return order


@dataclass
class Table:
    """The success table: rows are tasks (+ average), columns runs; ``best[row]`` = column indices in bold."""

    columns: list[Run]
    rows: list[str]
    cells: list[list[float | None]]  # rows x columns, fractions
    best: list[set[int]]
    partial: set[int] = field(default_factory=set)  # columns whose average covers only some of the rows' tasks

    @classmethod
    def build(cls, runs: list[Run]) -> Table:
        rows = task_order(runs)
        cells = [[r.rate(t) for r in runs] for t in rows]
        cells.append([r.mean for r in runs])
        best = []
        for row in cells:
            vals = [v for v in row if v is not None]
            top = max(vals) if vals else None
            best.append({i for i, v in enumerate(row) if v is not None and top is not None and abs(v - top) < 1e-12
                         and len(runs) > 1})
        partial = {j for j, r in enumerate(runs) if any(r.rate(t) is None for t in rows)}
        return cls(columns=runs, rows=[*rows, "average"], cells=cells, best=best, partial=partial)


def perturbation_groups(runs: list[Run]) -> dict[str, dict[str, Run]]:
    """agent label -> {"none" | perturbation: run}, for agents with at least one perturbation run (Fig. 5). A
    perturbed run of other models than the main run's newest checkpoint (its ``run.json`` digests) is left out
    with a warning: it measured an agent that is no longer the one beside it."""
    base = {r.agent: r for r in runs if r.kind == "main"}
    base_models = {agent: main.newest_models() for agent, main in base.items()}
    groups: dict[str, dict[str, Run]] = {}
    for r in runs:
        if r.kind != "perturbation":
            continue
        main = base.get(r.agent)
        ours, theirs = r.newest_models(), base_models.get(r.agent)
        if ours is not None and theirs is not None and ours != theirs:
            get_logger(__name__).warning(f"{r.path}: perturbed with other models than {main.path} evaluated at "
                                         f"its newest checkpoint; left out of the perturbation results")
            continue
        g = groups.setdefault(r.agent, {})
        if main is not None:
            g.setdefault("none", main)
        g["+".join(r.perturb)] = r
    return groups


@dataclass(frozen=True)
class PerturbationDrop:
    """One bar of Fig. 5's drop: an agent's success under a perturbation against the same agent, checkpoint and
    episodes (seeds) without it."""

    agent: str
    perturbation: str
    unperturbed: float
    perturbed: float
    episodes: int

    @property
    def drop(self) -> float:
        return self.unperturbed - self.perturbed


def perturbation_drops(groups: dict[str, dict[str, Run]]) -> list[PerturbationDrop]:
    """Paired drops: each perturbed run (one checkpoint, the first episodes of the evaluation seeds) against the
    unperturbed run's episodes with the same task and seed at its newest checkpoint; per-task rates averaged
    over tasks like the main table. A category whose seeds the unperturbed run lacks is left out."""
    drops = []
    for agent, group in groups.items():
        base = group.get("none")
        if base is None:
            continue
        newest = base.newest_checkpoint()
        outcome = {(r["task"], r["seed"]): bool(r["success"]) for r in base.episodes()
                   if r.get("checkpoint", "") == newest}
        for cat, run in group.items():
            if cat == "none":
                continue
            pairs = [(outcome[r["task"], r["seed"]], bool(r["success"]), r["task"]) for r in run.episodes()
                     if (r["task"], r["seed"]) in outcome]
            if pairs:
                drops.append(PerturbationDrop(agent, cat, _task_mean(pairs, 0), _task_mean(pairs, 1), len(pairs)))
    return drops


def _task_mean(pairs: list[tuple[bool, bool, str]], i: int) -> float:
    """The success rate of column ``i`` of (unperturbed, perturbed, task) pairs, averaged over the tasks."""
    tasks = sorted({t for _, _, t in pairs})
    return sum(sum(p[i] for p in pairs if p[2] == t) / sum(p[2] == t for p in pairs) for t in tasks) / len(tasks)


def spatial_runs(runs: list[Run]) -> list[Run]:
    """The runs evaluated on a held-out region of object placements (paper Fig. 6)."""
    return [r for r in runs if r.kind == "spatial"]


def ablation_groups(runs: list[Run]) -> dict[str, list[Run]]:
    """ablation name -> its runs, in the order of their values (numbers numerically)."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        if r.kind == "ablation":
            groups.setdefault(r.ablation, []).append(r)

    def key(r: Run) -> tuple[int, float, str]:
        try:
            return 0, float(r.ablation_value), ""
        except ValueError:
            return 1, 0.0, r.ablation_value

    return {g: sorted(rs, key=key) for g, rs in sorted(groups.items())}


_SEEDED = re.compile(r"^(?P<setting>.+)-seed-(?P<seed>\d+)$")


def seed_of(group: str, value: str) -> tuple[str, int]:
    """(setting, training seed) of an ablation bar: ``6000-seed-1`` is seed 1 of the setting 6000; in a group of
    seeds (``controller_seed``) the value is the seed of the results profile's own setting ("profile"); any other
    value is seed 0 of itself (the profile trains from seed 0)."""
    seeded = _SEEDED.match(value)
    if seeded:
        return seeded["setting"], int(seeded["seed"])
    if group.endswith("_seed") and value.isdigit():
        return "profile", int(value)
    return value, 0


@dataclass(frozen=True)
class SeedPool:
    """One recipe (ablation ``group`` at ``setting``) trained from several ``seeds``, one evaluation each."""

    group: str
    setting: str
    seeds: list[int]
    runs: list[Run]

    def pooled(self) -> dict[str, Any]:
        """Every seed's episodes pooled per task, like the checkpoints of one evaluation (tasks weighted
        equally, the Wilson interval over all episodes); ``per_checkpoint`` holds each seed's rate."""
        from genima.evaluate.metrics import average_runs

        return average_runs({str(s): {"tasks": r.tasks} for s, r in zip(self.seeds, self.runs, strict=True)},
                            task_order(self.runs))


def seed_pools(groups: dict[str, list[Run]]) -> list[SeedPool]:
    """The recipes of :func:`ablation_groups` evaluated from at least two training seeds (:func:`seed_of`)."""
    pools = []
    for group, runs in groups.items():
        by_setting: dict[str, dict[int, Run]] = {}
        for r in runs:
            setting, seed = seed_of(group, r.ablation_value)
            by_setting.setdefault(setting, {})[seed] = r
        for setting, seeded in by_setting.items():
            if len(seeded) > 1:
                seeds = sorted(seeded)
                pools.append(SeedPool(group, setting, seeds, [seeded[x] for x in seeds]))
    return pools


def timing_rows(runs: list[Run]) -> list[dict[str, Any]]:
    """Mean seconds per episode spent in each part (diffusion, controller, sim ...), per run; a run over several
    checkpoints keeps its times per checkpoint set, and they are pooled."""
    out = []
    for r in runs:
        per = r.info.get("per_checkpoint") or {}
        summaries = [t for c in per.values() for t in (c.get("tasks") or {}).values()] or list(r.tasks.values())
        n = sum(int(t.get("episodes", 0)) for t in summaries)
        parts: dict[str, float] = {}
        for t in summaries:
            for k, v in (t.get("time_s") or {}).items():
                parts[k] = parts.get(k, 0.0) + float(v)
        if n and parts:
            out.append({"label": r.label, **{k: v / n for k, v in sorted(parts.items())}})
    return out
