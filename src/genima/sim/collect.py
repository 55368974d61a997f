"""``genima collect``: scripted-expert demonstrations into a ``demos`` episode store.

Episode ``i`` of a task tries seeds ``derive_seed(seed, split, task, i, attempt)`` for ``attempt = 0, 1, ...``
until the expert succeeds (at most ``max_attempts_factor`` attempts); failed demos are discarded and counted
(paper appendix: demos are checked with the success metric). Everything about an episode depends only on
(seed, split, task, i), so the data are identical whatever the number of workers, and a rerun after a kill
skips the episodes whose record exists and redoes the rest.

Outputs in ``out_dir``: the store (``dataset.json``, ``episodes/<task>/<i>.h5``), ``records/<task>/<i>.json``
(the attempts of each finished episode: seeds, success, failure reasons), ``summary.json`` and
``config.yaml``.
"""

from __future__ import annotations

import functools
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from genima.config import save_resolved_config, to_dict
from genima.constants import CONTROL_HZ, LINK_NAMES, VIEW_ORDER
from genima.data.schema import DatasetInfo, Episode, EpisodeKey
from genima.data.store import EpisodeStore, remove_leftovers
from genima.fileio import read_json, write_json
from genima.identity import CODE_KEY, check_same_run, code_identity
from genima.log import get_logger
from genima.seeding import derive_seed
from genima.sim.config import CollectConfig, SimConfig
from genima.sim.placement import grid_placement
from genima.workers import run_jobs, shard_of

log = get_logger("genima.collect")
RECORDS_DIR = "records"


def attempt_seed(seed: int, split: str, task: str, index: int, attempt: int) -> int:
    return derive_seed(seed, "collect", split, task, index, attempt) % (2**31)


def run_expert_episode(env, seed: int, stop_at_success: bool = True,
                       placement: tuple[float, float] | None = None) -> tuple[Episode | None, str | None]:
    """Reset with ``seed``, execute the expert's plan while recording; (episode, failure reason or None).

    Steps recorded: the observation before each action, plus the final observation (its action repeats the
    last target, i.e. "hold"), so ``link_poses[-1]`` is where the expert ended. With ``stop_at_success`` the
    recording ends with the waypoint during which the task first succeeds (:class:`~genima.sim.expert.DemoEnd`),
    as RLBench's demonstrations end at the waypoint that achieves the task; the expert's release and retreat
    after it are left out. Evaluation stops at success too, and the retreat is ambiguous from images alone
    (hovering over a button before pressing it and after look the same, but their targets K steps ahead
    differ), which a diffusion model drawing targets from one frame can only average.
    """
    from genima.sim.expert import DemoEnd, PlanningFailed

    obs, info = env.reset(seed=seed, options={"placement": placement} if placement is not None else None)
    try:
        plan = env.expert_plan()
    except PlanningFailed as exc:
        return None, f"planning failed: {exc}"
    actions = plan.actions()
    if len(actions) + 1 > env.max_steps:
        return None, f"expert plan has {len(actions)} steps, more than max_steps={env.max_steps}"
    steps: dict[str, list[np.ndarray]] = {k: [] for k in ("rgb", "joint_positions", "gripper_open", "actions",
                                                          "link_poses", "camera_extrinsics")}

    def record(o: dict[str, Any], action: np.ndarray) -> None:
        steps["rgb"].append(o["rgb"])
        steps["joint_positions"].append(o["joint_positions"])
        steps["gripper_open"].append(np.uint8(o["gripper_open"]))
        steps["actions"].append(action)
        steps["link_poses"].append(o["link_poses"])
        steps["camera_extrinsics"].append(np.stack([c.T_world_from_camera for c in o["cameras"]]))

    end = DemoEnd(plan)  # success at any step counts (as in RLBench and in evaluation, which stops there)
    for action in actions:
        record(obs, action)
        obs, _, _, _, info = env.step(action)
        if info["failure_reason"]:
            return None, info["failure_reason"]
        if end.after_action(info["success"]) and stop_at_success:
            break
    record(obs, action)
    if not end.succeeded:
        return None, "expert did not reach the success condition"
    intrinsics = np.stack([c.K for c in obs["cameras"]])
    episode = Episode(task=env.task.name, variation=env.task.variation, goal=env.goal, seed=seed, success=True,
                      fps=CONTROL_HZ, camera_intrinsics=intrinsics,
                      extra={"perturbation": env.perturbation, "stopped_at_success": stop_at_success,
                             "placement": list(env.placement)},
                      **{k: np.stack(v) for k, v in steps.items()})
    return episode, None


# --- workers -------------------------------------------------------------------------------------------
class Collector:
    """Collects episodes in one process (a worker of :func:`genima.workers.run_jobs`); one env per task."""

    def __init__(self, cfg: dict[str, Any]):
        from genima.config import from_dict
        from genima.gl import setup_gl
        from genima.seeding import limit_threads

        setup_gl()
        limit_threads(1)
        self.cfg, self.sim = cfg, from_dict(SimConfig, cfg["sim"])
        self.envs: dict[str, Any] = {}
        self.store = EpisodeStore(cfg["out_dir"])

    def env(self, task: str) -> Any:
        if task not in self.envs:
            from genima.sim.env import PandaEnv

            self.envs[task] = PandaEnv(task, self.sim)
        return self.envs[task]

    def __call__(self, job: tuple[str, int]) -> dict[str, Any]:
        """Collect episode ``index`` of ``task``; returns its record (also written to disk)."""
        task, index = job
        cfg, env = self.cfg, self.env(task)
        attempts = []
        success = False
        for attempt in range(cfg["max_attempts_factor"]):
            seed = attempt_seed(cfg["seed"], cfg["split"], task, index, attempt)
            start = time.perf_counter()
            placement = grid_placement(index, cfg["episodes_per_task"]) if cfg["pose_sampling"] == "grid" else None
            episode, reason = run_expert_episode(env, seed, cfg["stop_at_success"], placement)
            attempts.append({"seed": seed, "success": episode is not None, "reason": reason,
                             "seconds": round(time.perf_counter() - start, 3)})
            if episode is not None:
                episode.extra["attempt"] = attempt
                self.store.write_episode(EpisodeKey(task, index), episode)
                success = True
                break
        record = {"task": task, "index": index, "success": success, "attempts": attempts}
        write_json(_record_path(Path(cfg["out_dir"]), task, index), record)
        return record

    def close(self) -> None:
        for env in self.envs.values():
            env.close()


def collect_identity(cfg: CollectConfig) -> dict[str, Any]:
    """What every episode of a store depends on (seeds, split, simulator, expert settings); a resume into the
    store with other values would mix two datasets. Tasks, counts, workers and paths may change."""
    return {"seed": cfg.seed, "split": cfg.split, "stop_at_success": cfg.stop_at_success,
            "pose_sampling": cfg.pose_sampling,
            # a grid's points depend on how many there are: more episodes would move the earlier ones
            **({"grid_points": cfg.episodes_per_task} if cfg.pose_sampling == "grid" else {}),
            "max_attempts_factor": cfg.max_attempts_factor, "sim": to_dict(cfg.sim), CODE_KEY: code_identity("collect")}


def finished(store: EpisodeStore, out: Path, task: str, index: int) -> bool:
    """Episode ``index`` of ``task`` is done: its record exists, and, when the expert succeeded, so does its
    episode file (a deleted or lost file is collected again)."""
    path = _record_path(out, task, index)
    if not path.is_file():
        return False
    try:
        record = read_json(path)
    except ValueError:
        return False
    return not record.get("success") or EpisodeKey(task, index) in store


def _record_path(out: Path, task: str, index: int) -> Path:
    return out / RECORDS_DIR / task / f"{index:06d}.json"


# --- main process ---------------------------------------------------------------------------------------
def nominal_cameras(task: str, sim: SimConfig) -> list[dict[str, Any]]:
    """Camera contracts at the start pose (the wrist camera moves; its per-step pose is in each episode)."""
    from genima.sim.env import PandaEnv

    env = PandaEnv(task, sim, render=False)
    env.physics.reset_robot()
    env.physics.forward()
    return [c.to_dict() for c in env.cameras()]


def summarize(out: Path, tasks: list[str], episodes_per_task: int) -> dict[str, Any]:
    per_task: dict[str, Any] = {}
    for task in tasks:
        attempts = successes = episodes = 0
        reasons: Counter[str] = Counter()
        for index in range(episodes_per_task):
            path = _record_path(out, task, index)
            if not path.is_file():
                continue
            rec = read_json(path)
            attempts += len(rec["attempts"])
            successes += sum(a["success"] for a in rec["attempts"])
            episodes += int(rec["success"])
            reasons.update(a["reason"].split(":")[0] for a in rec["attempts"] if a["reason"])
        per_task[task] = {"attempts": attempts, "successes": successes, "episodes": episodes,
                          "expert_success_rate": round(successes / attempts, 4) if attempts else None,
                          "failure_reasons": dict(reasons)}
    total = {k: sum(v[k] for v in per_task.values()) for k in ("attempts", "successes", "episodes")}
    return {"tasks": per_task, "total": total}


def run(cfg: CollectConfig) -> int:
    from genima.sim.tasks import get_task

    for task in cfg.tasks:
        get_task(task)  # unknown names fail here, listing the valid ones
    out = Path(cfg.out_dir)
    start = time.perf_counter()
    info = DatasetInfo(kind="demos", fps=CONTROL_HZ, view_order=list(VIEW_ORDER), image_size=cfg.sim.image_size,
                       cameras=nominal_cameras(cfg.tasks[0], cfg.sim), link_names=list(LINK_NAMES),
                       extra={"split": cfg.split, "seed": cfg.seed, "perturb": list(cfg.sim.perturb)},
                       compression_level=cfg.compression_level)
    store = EpisodeStore.create(out, info)
    identity = collect_identity(cfg)
    if not check_same_run(out, store.info.extra.get("collect"), identity, "demonstrations") and not out.exists():
        store = EpisodeStore.create(out, info)  # the other run's store was replaced (--on-stale replace)
    store.update_extra(collect=identity, tasks=sorted(set(store.info.extra.get("tasks", [])) | set(cfg.tasks)))
    removed = remove_leftovers(out)
    if removed:
        log.info(f"removed {removed} temporary files of an interrupted run")
    save_resolved_config(cfg, out)
    mine = shard_of([(t, i) for t in cfg.tasks for i in range(cfg.episodes_per_task)], cfg.shard, "collect.shard")
    jobs = [job for job in mine if not finished(store, out, *job)]
    done = len(mine) - len(jobs)
    if done:
        log.info(f"resuming: {done} episodes already finished, {len(jobs)} to go")
    cfg_dict = {"out_dir": str(out), "seed": cfg.seed, "split": cfg.split, "pose_sampling": cfg.pose_sampling,
                "episodes_per_task": cfg.episodes_per_task,
                "max_attempts_factor": cfg.max_attempts_factor, "stop_at_success": cfg.stop_at_success,
                "sim": to_dict(cfg.sim)}
    workers = cfg.workers if cfg.workers > 1 and len(jobs) > 1 else 0
    run_jobs(jobs, functools.partial(Collector, cfg_dict), workers, lambda job, record, attempts: None,
             desc="collect", unit="ep")
    summary = summarize(out, cfg.tasks, cfg.episodes_per_task)
    summary.update({"split": cfg.split, "seed": cfg.seed, "workers": cfg.workers,
                    "episodes_per_task": cfg.episodes_per_task, "image_size": cfg.sim.image_size,
                    "perturb": list(cfg.sim.perturb), "wall_time_s": round(time.perf_counter() - start, 2)})
    write_json(out / "summary.json", summary)
    t = summary["total"]
    log.info(f"{t['episodes']} episodes in {out} ({t['successes']}/{t['attempts']} expert attempts succeeded, "
             f"{summary['wall_time_s']:.0f} s)")
    missing = [task for task, v in summary["tasks"].items() if v["episodes"] < cfg.episodes_per_task]
    if missing:
        log.warning(f"tasks with fewer than {cfg.episodes_per_task} episodes (expert failed every attempt): {missing}")
    return 0
