"""``genima repro``: a DVC pipeline's stages, several at a time, then recorded in ``dvc.lock`` (as one named
experiment when a name is given).

DVC runs the stages of ``dvc repro`` and ``dvc exp run`` one after another. On a machine of few cores that wastes
most of it: the one-thread trainings of the results pipeline leave a core idle, and Genima's, the oracle's and the
baselines' evaluations wait for trainings they do not need. This runs the stages that are out of date (and those
downstream of them) as their dependencies allow, ``jobs`` at a time, with the commands DVC would run, in the
order the targets are given, then records the result as experiment ``NAME``: ``dvc exp save -n NAME STAGES``
stores the stages' outputs in DVC's cache and their hashes in ``dvc.lock``, and saves the workspace as that
experiment (``dvc exp show`` lists it with its params and metrics, ``dvc exp apply NAME`` brings it back).
Without a name the stages are recorded as ``dvc repro`` records them: ``dvc commit`` caches their outputs and
writes their ``dvc.lock`` entries, and no experiment is saved.

Why not ``dvc exp run``: besides running one stage at a time, it first checks out the outputs ``dvc.lock``
records and deletes those it has no record of, so a stage interrupted under it starts over (docs/decisions.md).

A stage with worker processes (collect, render, draw, eval) gets ``workers=1`` while another stage runs beside it,
and all ``jobs`` when it is the only one that can run (one left alone on fewer cores, with nothing else ready, is
restarted on all of them: it resumes); every other stage counts as one core, and each stage's torch
and BLAS start with as many threads as its cores (``OMP_NUM_THREADS``), so two trainings side by side do not
each spread over every core. Results do not depend on the worker count: episodes are seeded
one by one. Each stage's output goes to ``<logs>/<stage>.log``; progress lines go to the terminal or log.
An interrupted run resumes when run again, inside the stage it stopped in: every genima command resumes its own
outputs (finished stages are recorded only at the end, so their commands run again and find their work done).
SIGINT and SIGTERM stop the running stages (their process groups) before exiting.
"""

from __future__ import annotations

import contextlib
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from genima.errors import GenimaError
from genima.log import get_logger

log = get_logger(__name__)

#: genima commands whose ``workers`` key sets their process count (``genima eval targets|actions`` and ``genima render
#: preview`` have none)
_WORKER_COMMANDS = re.compile(r"^genima (collect|render|draw|eval)(?! (targets|actions|preview)\b)\b")


class ReproError(GenimaError):
    """A stage that is not in the pipeline, or one whose command failed; the message names it."""


@dataclass
class ReproConfig:
    """``genima repro``: out-of-date stages of a DVC pipeline, ``jobs`` at a time, recorded as an experiment."""

    pipeline: str = "dvc.yaml"
    targets: list[str] = field(default_factory=list)  # stage names, most wanted first; empty: every stage
    jobs: int = 2
    name: str = ""  # the experiment's name (`dvc exp run -n`); empty: record the stages in dvc.lock only
    logs: str = "outputs/repro_logs"
    dry_run: bool = False  # print the schedule's stages and commands, run nothing


@dataclass(frozen=True)
class Stage:
    """One stage to run: its DVC address, the command DVC would run and where, and what it waits for."""

    name: str
    cmd: str
    wdir: Path
    needs: frozenset[str]


def plan(pipeline: Path, targets: list[str]) -> list[Stage]:
    """The stages ``targets`` need that are out of date, or downstream of one that is, most wanted first."""
    from dvc.repo import Repo

    repo = Repo(str(pipeline.parent.resolve()))
    graph = repo.index.graph
    mine = {s.addressing.rpartition(":")[2]: s for s in graph.nodes
            if Path(s.path).resolve() == pipeline.resolve() and getattr(s, "cmd", None)}
    unknown = [t for t in targets if t not in mine]
    if unknown:
        raise ReproError(f"{pipeline}: no stage {unknown[0]!r}; stages: {sorted(mine)}")
    order: list[str] = []

    def visit(name: str) -> None:  # dependencies first, then the stage, in the targets' order
        if name in order:
            return
        for dep in sorted(graph.successors(mine[name]), key=lambda s: s.addressing):
            dep_name = dep.addressing.rpartition(":")[2]
            if dep_name in mine:
                visit(dep_name)
        order.append(name)

    for target in targets or sorted(mine):
        visit(target)
    needs = {n: frozenset(d.addressing.rpartition(":")[2] for d in graph.successors(mine[n])) & set(order)
             for n in order}
    changed = {key.rpartition(":")[2] for key in repo.status(targets=[mine[n].addressing for n in order])}
    stale: set[str] = set()
    for n in order:  # dependencies come first, so one pass carries staleness downstream
        if n in changed or needs[n] & stale:
            stale.add(n)
    return [Stage(n, mine[n].cmd, Path(mine[n].wdir), needs[n] & stale) for n in order if n in stale]


def _with_workers(cmd: str, workers: int) -> str:
    return f"{cmd} workers={workers}" if _WORKER_COMMANDS.match(cmd) else cmd


def _takes_workers(stage: Stage) -> bool:
    return bool(_WORKER_COMMANDS.match(stage.cmd))


def run_stages(stages: list[Stage], jobs: int, logs: Path, experiment: str = "") -> None:
    """Run ``stages`` as their dependencies allow, ``jobs`` cores' worth at a time (see the module docstring).

    When a stage fails nothing more starts; the stages running beside it finish (their work is kept), then the
    failure is raised, naming the stage and its log. ``experiment`` names the runs' trackers as ``dvc exp run``
    does (``DVC_EXP_NAME``). The commands find ``genima`` (and ``dvc``) of this interpreter's environment first.
    """
    # the stages' `genima` is the installation running this one, activated or not
    path = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    env = {**os.environ, "PATH": path, **({"DVC_EXP_NAME": experiment} if experiment else {})}
    logs.mkdir(parents=True, exist_ok=True)
    waiting = list(stages)
    running: dict[str, tuple[subprocess.Popen, int, float, Stage]] = {}
    done: set[str] = set()
    started = time.monotonic()

    def launch(stage: Stage, cores: int, since: float | None = None) -> None:
        cmd = _with_workers(stage.cmd, cores)
        with open(logs / f"{_file_name(stage.name)}.log", "ab") as out:
            proc = subprocess.Popen(cmd, shell=True, cwd=stage.wdir, stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True, env={**env, **_threads(cores)})
        running[stage.name] = (proc, cores, time.monotonic() if since is None else since, stage)
        log.info(f"[{_clock(started)}] {'started' if since is None else 'restarted'} {stage.name} ({cores} "
                 f"core{'s' * (cores > 1)}): {cmd}")

    def stop(signum: int, _frame: Any) -> None:
        for proc, *_ in running.values():
            _kill(proc, signal.SIGTERM)
        for proc, *_ in running.values():
            proc.wait()
        raise SystemExit(128 + signum)

    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    failed: list[str] = []
    try:
        while waiting or running:
            ready = [s for s in waiting if s.needs <= done] if not failed else []
            free = jobs - sum(cores for _, cores, _, _ in running.values())
            while ready and free > 0:
                stage = ready.pop(0)
                alone = not running and not ready
                cores = jobs if alone and _takes_workers(stage) else 1
                launch(stage, cores)
                waiting.remove(stage)
                free -= cores
            time.sleep(1.0)
            for name, (proc, _, t0, _) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[name]
                if proc.returncode != 0:  # start nothing more; what runs beside it finishes
                    failed.append(f"stage {name} failed (exit {proc.returncode}); its output: "
                                  f"{logs / _file_name(name)}.log")
                    log.error(f"[{_clock(started)}] {failed[-1]}; waiting for {sorted(running) or 'nothing'}")
                    waiting.clear()
                    continue
                done.add(name)
                log.info(f"[{_clock(started)}] finished {name} in {time.monotonic() - t0:.0f} s "
                         f"({len(done)}/{len(stages)})")
            spread = _to_spread(running, waiting, done, jobs) if not failed else None
            if spread is not None:  # nothing else can start before it ends: it gets every core, and resumes
                proc, _, t0, stage = running.pop(spread)
                _kill(proc, signal.SIGTERM)
                proc.wait()
                launch(stage, jobs, since=t0)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if failed:
        raise ReproError("; ".join(failed) + "; rerun to resume")


def _to_spread(running: dict[str, tuple[subprocess.Popen, int, float, Stage]], waiting: list[Stage],
               done: set[str], jobs: int) -> str | None:
    """The running stage to restart on every core: the only one running, a stage with workers started beside
    another on fewer cores, while no waiting stage is ready (none can become ready before it finishes). Its
    command resumes where it was stopped (every worker command skips finished episodes), so a core that would
    idle until it ends costs only the episodes in flight."""
    if len(running) != 1 or any(s.needs <= done for s in waiting):
        return None
    name, (proc, cores, _, stage) = next(iter(running.items()))
    return name if cores < jobs and _takes_workers(stage) and proc.poll() is None else None


def _threads(cores: int) -> dict[str, str]:
    """A stage's thread budget: torch and BLAS in its processes start with as many threads as its cores, so two
    stages side by side do not each take every core (a training's ``trainer.cpu_threads`` still wins)."""
    return {var: str(cores) for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}


def _kill(proc: subprocess.Popen, signum: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signum)


def _file_name(stage: str) -> str:
    return stage.replace("@", "-").replace("/", "-")


def _clock(started: float) -> str:
    minutes, seconds = divmod(int(time.monotonic() - started), 60)
    return f"{minutes // 60:d}:{minutes % 60:02d}:{seconds:02d}"


def record_command(pipeline: Path, stages: list[str], name: str) -> list[str]:
    """``dvc exp save``, which caches ``stages``' outputs, writes their ``dvc.lock`` entries and saves the workspace
    as experiment ``name`` (replacing an earlier one of that name); without ``name``, ``dvc commit``, which does
    the first two only."""
    addresses = [f"{pipeline}:{s}" for s in stages]
    if not name:
        return [sys.executable, "-m", "dvc", "commit", "--force", *addresses]
    return [sys.executable, "-m", "dvc", "exp", "save", "--force", "-n", name, *addresses]


def run(cfg: ReproConfig) -> int:
    pipeline = Path(cfg.pipeline)
    if not pipeline.is_file():
        raise ReproError(f"pipeline: no file {pipeline}")
    if cfg.jobs < 1:
        raise ReproError(f"jobs: must be at least 1, got {cfg.jobs}")
    stages = plan(pipeline, cfg.targets)
    if cfg.dry_run:
        for s in stages:
            print(f"{s.name:<36} after {sorted(s.needs) or '-'}: {s.cmd}")
        return 0
    log.info(f"{len(stages)} stage(s) to run, {cfg.jobs} at a time; outputs in {cfg.logs}/")
    run_stages(stages, cfg.jobs, Path(cfg.logs), cfg.name)
    if not stages and not cfg.name:
        log.info("every stage is up to date; nothing to record")
        return 0
    cmd = record_command(pipeline, [s.name for s in stages] or cfg.targets, cfg.name)
    log.info(f"recording: {shlex.join(cmd[2:])}")
    what = f"experiment {cfg.name!r}" if cfg.name else f"the stages in {pipeline.with_suffix('.lock')}"
    if subprocess.run(cmd).returncode != 0:
        raise ReproError(f"recording {what} failed: {shlex.join(cmd[2:])}")
    log.info(f"recorded {what}" + (": `dvc exp show` lists it" if cfg.name else ""))
    return 0
