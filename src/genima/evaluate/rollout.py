"""``genima eval``: closed-loop evaluation of one agent on simulated tasks (paper §3).

Output folder ``out_dir``:

* ``episodes/[<checkpoint>/]<task>/<index>.json`` one record per episode (task, seed, success, steps,
  reason, seconds in diffusion / controller / sim ..., error and traceback of a crashed episode);
* ``eval_info.json`` per-task success rate, 95 % Wilson interval, counts, mean over tasks, config;
* ``metrics.json`` the numbers alone (mean success, interval, episodes, per task), for ``dvc exp show``;
* ``videos/`` mp4 rollouts of the first ``videos`` episodes per task, ``targets/`` their drawn targets;
* ``config.yaml`` (resolved config), ``run.json`` (what identifies the run, checked on resume).

Resumable: episodes whose JSON exists are skipped (``retry_errors=true`` reruns crashed ones). Refused
before any episode runs: a checkpoint that is missing or does not fit the agent, seeds that overlap the
training demos, an out_dir holding another run.
"""

from __future__ import annotations

import functools
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from genima.config import save_resolved_config, to_dict
from genima.errors import GenimaError
from genima.evaluate.checkpoints import CheckpointSet, checkpoint_sets
from genima.evaluate.config import EvalConfig
from genima.evaluate.metrics import aggregate, average_runs
from genima.evaluate.seeds import check_disjoint, episode_seed
from genima.fileio import read_json, write_json
from genima.identity import CODE_KEY, check_same_run, code_identity
from genima.log import get_logger
from genima.workers import run_jobs, shard_of

log = get_logger("genima.eval")

EVAL_INFO = "eval_info.json"
RUN_FILE = "run.json"
#: The run's numbers alone, for ``dvc metrics`` and ``dvc exp show`` (no config, no paths).
METRICS_FILE = "metrics.json"


@dataclass(frozen=True)
class EpisodeJob:
    """One evaluation episode: task, index (its seed follows from it) and checkpoint group."""

    task: str
    index: int
    seed: int
    checkpoint: str = ""  # which checkpoint group this episode belongs to (paper protocol), "" if one
    record_video: bool = False


def error_record(job: EpisodeJob, message: str, attempts: int) -> dict[str, Any]:
    """The record of an episode that raised or whose worker died: a failure, with the error."""
    return {"task": job.task, "index": job.index, "seed": job.seed, "checkpoint": job.checkpoint,
            "success": False, "steps": 0, "queries": 0, "reason": "error", "error": message,
            "attempts": attempts, "time_s": {}}


def perturbations(cfg: EvalConfig) -> list[str]:
    return sorted(set(cfg.perturb) | set(cfg.sim.perturb))


def label(cfg: EvalConfig) -> str:
    """The column name of this run in the report."""
    if cfg.label:
        return cfg.label
    p = perturbations(cfg)
    name = cfg.agent + (f" [{'+'.join(p)}]" if p else "")
    return name + (f" {cfg.ablation}={cfg.ablation_value}" if cfg.ablation else "")


def episode_path(out_dir: Path, job: EpisodeJob) -> Path:
    group = Path(job.checkpoint) if job.checkpoint else Path()
    return out_dir / "episodes" / group / job.task / f"{job.index:04d}.json"


def media_stem(job: EpisodeJob) -> Path:
    group = Path(job.checkpoint) if job.checkpoint else Path()
    return group / f"{job.task}_{job.index:04d}"


@dataclass
class EpisodeRunner:
    """Runs episodes in one process; builds each task's env and each checkpoint's agent once."""

    cfg: EvalConfig
    sets: dict[str, CheckpointSet]
    out_dir: str
    envs: dict[str, Any] = field(default_factory=dict)
    agents: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from genima.gl import setup_gl

        setup_gl()

    def env(self, task: str) -> Any:
        if task not in self.envs:
            from genima.evaluate.env import make_eval_env

            self.envs[task] = make_eval_env(task, self.cfg.sim, perturbations(self.cfg))
        return self.envs[task]

    def agent(self, group: str) -> Any:
        if group not in self.agents:
            if self.cfg.via_server:  # the simulator as a client of the agent served on loopback
                from genima.serve.loopback import LoopbackAgent

                self.agents[group] = LoopbackAgent(self.cfg, self.sets[group], self.cfg.sim.image_size)
            else:
                from genima.agents import build_agent

                self.agents[group] = build_agent(self.cfg, self.sets[group], self.cfg.trust_checkpoint)
        return self.agents[group]

    def close(self) -> None:
        """Stop the agents' servers (``via_server``)."""
        for agent in self.agents.values():
            close = getattr(agent, "close", None)
            if callable(close):
                close()
        self.agents.clear()

    def __call__(self, job: EpisodeJob) -> dict[str, Any]:
        from genima.evaluate.episode import run_episode
        from genima.evaluate.video import VideoWriter, save_targets

        out = Path(self.out_dir)
        env, agent = self.env(job.task), self.agent(job.checkpoint)
        stem = media_stem(job)
        frames = VideoWriter(out / "videos" / stem.with_suffix(".mp4"), fps=env.fps,
                             label=f"{label(self.cfg)} {job.task} #{job.index}") if job.record_video else None
        outcome = run_episode(env, agent, job.seed, env.max_steps, self.cfg.execution_horizon,
                              frames=frames, keep_targets=job.record_video)
        record: dict[str, Any] = {"task": job.task, "index": job.index, "seed": job.seed,
                                  "checkpoint": job.checkpoint, **outcome.to_record(), "pid": os.getpid(),
                                  "placement": [round(float(x), 4) for x in env.env.placement]}
        if frames is not None:
            video = frames.close(outcome.reason)
            record["video"] = str(video.relative_to(out)) if video else None
        if outcome.targets:
            tdir = out / "targets" / stem
            save_targets(tdir, outcome.targets)
            record["targets"] = str(tdir.relative_to(out))
        return record


def _identity(cfg: EvalConfig, sets: list[CheckpointSet]) -> dict[str, Any]:
    """What must match for results in one out_dir to belong to one run (tasks and episodes may grow)."""
    identity = {"agent": cfg.agent, "seed": cfg.seed, "execution_horizon": cfg.execution_horizon,
                "sim": to_dict(cfg.sim), "perturb": perturbations(cfg), "diffusion_steps": cfg.diffusion_steps,
                "checkpoints": {s.name: s.identity() for s in sets}, "precision": cfg.precision,
                CODE_KEY: code_identity("eval")}
    if cfg.temporal_ensemble:
        identity["temporal_ensemble"] = {"m": cfg.ensemble_m}
    return identity


def _check_run(out_dir: Path, identity: dict[str, Any]) -> None:
    """Refuse (or, with ``--on-stale replace``, clear) an out_dir holding results of another evaluation."""
    path = out_dir / RUN_FILE
    recorded = read_json(path) if path.is_file() else None
    if recorded is not None and not check_same_run(out_dir, recorded, identity, "results"):
        out_dir.mkdir(parents=True)
    write_json(path, identity)


def plan_jobs(cfg: EvalConfig, sets: list[CheckpointSet]) -> list[EpisodeJob]:
    return [EpisodeJob(task=t, index=i, seed=episode_seed(cfg.seed, i), checkpoint=s.name,
                       record_video=i < cfg.videos)
            for s in sets for t in cfg.tasks for i in range(cfg.episodes)]


def _todo(out_dir: Path, jobs: list[EpisodeJob], retry_errors: bool) -> list[EpisodeJob]:
    todo = []
    for job in jobs:
        path = episode_path(out_dir, job)
        if path.is_file():
            try:
                rec = read_json(path)
            except ValueError:
                rec = {"reason": "error"}  # unreadable: run again
            if not (retry_errors and rec.get("reason") == "error"):
                continue
        todo.append(job)
    return todo


def summarize(cfg: EvalConfig, sets: list[CheckpointSet], out_dir: Path, agent_info: dict[str, Any],
              extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Aggregate the episode JSONs of this run into ``eval_info.json`` (and return it)."""
    jobs = plan_jobs(cfg, sets)
    records = [read_json(episode_path(out_dir, j)) for j in jobs if episode_path(out_dir, j).is_file()]
    per_group = {s.name: aggregate([r for r in records if r.get("checkpoint", "") == s.name], cfg.tasks)
                 for s in sets}
    result = per_group[sets[0].name] if len(sets) == 1 else average_runs(per_group, cfg.tasks)
    info = {
        "label": label(cfg), "agent": cfg.agent, "agent_info": agent_info,
        "perturb": perturbations(cfg), "ablation": cfg.ablation, "ablation_value": cfg.ablation_value,
        "protocol": f"mean over the newest {len(sets)} checkpoints" if len(sets) > 1 else "one checkpoint",
        **result,
        "per_checkpoint": per_group if len(sets) > 1 else None,
        "missing_episodes": len(jobs) - len(records),
        "videos": sorted(r["video"] for r in records if r.get("video")),
        "targets": sorted(r["targets"] for r in records if r.get("targets")),
        "seeds": {"base": cfg.seed, "rule": "episode i uses env seed base + i", "first": episode_seed(cfg.seed, 0),
                  "last": episode_seed(cfg.seed, cfg.episodes - 1)},
        "config": to_dict(cfg),
        **(extra or {}),
    }
    write_json(out_dir / EVAL_INFO, info)
    write_json(out_dir / METRICS_FILE, {
        "success": round(float(info["mean_success_rate"]), 4),
        "ci95": [round(float(x), 4) for x in info["ci95_pooled"]],
        "episodes": info["episodes"], "errors": info["errors"],
        "tasks": {t: round(float(v["success_rate"]), 4) for t, v in info["tasks"].items()}})
    return info


def prepare(cfg: EvalConfig) -> tuple[list[CheckpointSet], dict[str, Any]]:
    """Everything refused before any episode runs: checkpoints, fit of checkpoint and agent, seeds."""
    from genima.agents import agent_needs, agent_spec, build_agent
    from genima.sim.tasks import task_names

    if cfg.via_server and agent_spec(cfg.agent).privileged:
        raise GenimaError(f"eval.via_server: agent '{cfg.agent}' reads the simulator's internals and cannot be "
                          "served; evaluate it in process (via_server=false)")

    unknown = [t for t in cfg.tasks if t not in task_names()]
    if unknown:
        raise GenimaError(f"eval.tasks: unknown task(s) {unknown}; known: {task_names()}")
    needs = agent_needs(cfg.agent)
    sets = checkpoint_sets(cfg.diffusion_checkpoint if "diffusion" in needs else None,
                           cfg.controller_checkpoint if "controller" in needs else None, cfg.checkpoints)
    checked = check_disjoint(cfg.train_demos, cfg.tasks, cfg.seed, cfg.episodes)
    if not checked and cfg.train_demos:
        log.warning("no training demos at %s: cannot check that evaluation seeds differ from training seeds",
                    cfg.train_demos)
    info: dict[str, Any] = {}
    for s in sets:  # builds (and so validates) every checkpoint once; workers build their own
        agent = build_agent(cfg, s, cfg.trust_checkpoint)
        info[s.name or "default"] = agent.describe()
        del agent
    return sets, info


def run(cfg: EvalConfig) -> int:
    out_dir = Path(cfg.out_dir)
    sets, agent_info = prepare(cfg)
    out_dir.mkdir(parents=True, exist_ok=True)
    _check_run(out_dir, _identity(cfg, sets))
    save_resolved_config(cfg, out_dir)
    jobs = plan_jobs(cfg, sets)
    mine = shard_of(jobs, cfg.shard, "eval.shard")
    todo = _todo(out_dir, mine, cfg.retry_errors)
    if len(todo) < len(mine):
        log.info("resuming %s: %d of %d episodes already recorded", out_dir, len(mine) - len(todo), len(mine))
    start = time.perf_counter()

    counts = {"done": 0, "ok": 0}

    def on_result(job: EpisodeJob, record: dict[str, Any], attempts: int) -> None:
        record["attempts"] = attempts
        write_json(episode_path(out_dir, job), record)
        counts["done"] += 1
        counts["ok"] += int(bool(record.get("success")))
        if record.get("reason") == "error":
            log.warning("episode %s/%d (seed %d) failed: %s", job.task, job.index, job.seed,
                        str(record.get("error", "")).splitlines()[0] if record.get("error") else "?")

    by_name = {s.name: s for s in sets}
    run_jobs(todo, functools.partial(EpisodeRunner, cfg, by_name, str(out_dir)), cfg.workers, on_result,
             desc=f"eval {label(cfg)}", unit="ep", errors="record", error_result=error_record,
             status=lambda: f"success={counts['ok']}/{counts['done']}")
    wall = time.perf_counter() - start
    info = summarize(cfg, sets, out_dir, agent_info,
                     extra={"wall_s_last_run": round(wall, 2), "episodes_run_last": len(todo)})
    rows = ", ".join(f"{t} {v['success_rate']:.0%} ({v['successes']}/{v['episodes']})"
                     for t, v in info["tasks"].items())
    log.info("%s: %s; mean %.1f%% -> %s", label(cfg), rows, 100 * info["mean_success_rate"], out_dir / EVAL_INFO)
    if info["episodes"] and info["errors"] == info["episodes"]:
        raise GenimaError(f"{out_dir}: every one of the {info['episodes']} episodes ended in an error (the first: "
                          f"{first_error(out_dir)}); the results are not a measurement")
    return 0


def first_error(out_dir: Path) -> str:
    """The error message of the first errored episode record under ``out_dir``."""
    for path in sorted((out_dir / "episodes").rglob("*.json")):
        error = read_json(path).get("error")
        if error:
            return str(error).splitlines()[0]
    return "?"
