"""Jobs in parallel worker processes, one pool for every stage (collect, render, eval).

Each worker builds its runner once (``make_runner()``: envs, models, renderers) and then runs the jobs the
parent sends it one at a time over its own pipe, so the parent always knows which job a worker was running:

* an exception inside a job is caught in the worker. With ``errors="record"`` (evaluation: one broken episode
  must not end a 150-episode protocol) ``error_result(job, message, attempts)`` stands in for its result and
  the run goes on; with ``errors="raise"`` (data stages: bad input must stop them) the pool stops its workers
  and raises the job's exception in the parent;
* a worker that dies (segfault, OOM kill, ``os._exit``) is noticed through its process sentinel; its job is
  retried once in a fresh worker, then treated as an error naming the exit code;
* a worker whose parent is gone (the parent was SIGKILLed) exits within a second instead of writing on;
* SIGINT/SIGTERM/SIGHUP to the parent (``timeout``, ``docker stop``, SLURM preemption, DVC's queue) stop
  every worker before the parent exits (:mod:`genima.signals`), also when the signal's exception was swallowed
  where Python ignores exceptions (the pool checks between jobs); finished jobs' outputs are kept, so a rerun
  resumes.

Workers are started with ``spawn`` by default (no forked GL contexts or torch thread pools) and limit torch
to one thread each (on 2 cores small ops get far slower with two threads each under load).
``workers=0`` runs the jobs in the calling process (for debugging; no protection against dying).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, Generic, TypeVar

from genima.errors import GenimaError
from genima.log import get_logger, progress
from genima.signals import raise_if_terminated

log = get_logger("genima.workers")

J = TypeVar("J")
R = TypeVar("R")

#: A dying worker's job is tried this many times in all before it counts as an error.
MAX_ATTEMPTS = 2

Runner = Callable[[Any], Any]
RunnerFactory = Callable[[], Runner]


class ShardError(GenimaError):
    """A ``shard=`` value that is not ``i/n`` with 0 <= i < n."""

    exit_code = 2


def shard_of(jobs: list[J], shard: str, key: str = "shard") -> list[J]:
    """The jobs of one machine's share: every ``n``-th job from the ``i``-th for ``shard="i/n"`` (all for "").

    Machines given ``0/n`` ... ``n-1/n`` (a SLURM array: ``shard=$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT``)
    split the jobs between them and write into one shared output folder; each job's output is its own file,
    so the folder merges by itself, and the stage's resume skips what any machine finished."""
    if not shard:
        return list(jobs)
    i, sep, n = shard.partition("/")
    if not (sep and i.isdigit() and n.isdigit() and 0 <= int(i) < int(n)):
        raise ShardError(f"{key}={shard!r}: expected i/n with 0 <= i < n, e.g. 0/4")
    return list(jobs)[int(i)::int(n)]


class WorkerStartError(GenimaError):
    """A worker could not build its runner (agent, environment, renderer); nothing would run."""


class WorkerDied(GenimaError):
    """A worker process died running a job, on every attempt."""


def _watch_parent(parent_pid: int) -> None:
    """Exit this worker when its parent is gone (re-parented to init or a subreaper)."""
    while True:
        time.sleep(0.5)
        if os.getppid() != parent_pid:
            os._exit(1)


def _worker_main(make_runner: RunnerFactory, conn: Connection, threads: int, parent_pid: int) -> None:
    import signal

    from genima.seeding import limit_threads

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; a terminal's Ctrl-C reaches us too
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    limit_threads(threads)
    try:
        runner = make_runner()
    except BaseException as exc:
        conn.send(("init_error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
        return
    conn.send(("ready", None))
    try:
        while True:
            try:
                job = conn.recv()
            except EOFError:
                return
            if job is None:
                return
            try:
                conn.send(("done", (job, runner(job))))
            except Exception as exc:
                conn.send(("failed", (job, _portable(exc), traceback.format_exc())))
    finally:
        _close(runner)


def _portable(exc: BaseException) -> BaseException:
    """The exception itself when it pickles (its type reaches the parent), else a GenimaError with its text."""
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return GenimaError(f"{type(exc).__name__}: {exc}")


def _close(runner: Any) -> None:
    close = getattr(runner, "close", None)
    if callable(close):
        close()


@dataclass
class _Pending(Generic[J]):
    job: J
    attempt: int = 1


@dataclass
class _Worker:
    proc: mp.process.BaseProcess
    conn: Connection
    pending: _Pending | None = None
    ready: bool = False


def run_jobs(jobs: Iterable[J], make_runner: RunnerFactory, workers: int,
             on_result: Callable[[J, R, int], None], *, desc: str, unit: str = "job",
             errors: str = "raise", error_result: Callable[[J, str, int], R] | None = None,
             weight: Callable[[J, R], int] | None = None, status: Callable[[], str] | None = None,
             total: int | None = None, start_method: str = "spawn", threads_per_worker: int = 1) -> None:
    """Run every job; call ``on_result(job, result, attempts)`` in the parent for each, in completion order.

    ``weight(job, result)``: progress units a job counts for (default 1; ``total`` is then their sum);
    ``status()``: a short text shown beside the progress bar (e.g. successes so far).
    """
    if errors not in ("raise", "record"):
        raise ValueError(f"errors={errors!r}: expected 'raise' or 'record'")
    if errors == "record" and error_result is None:
        raise ValueError("errors='record' needs error_result")
    pending = [_Pending(job) for job in jobs]
    if not pending:
        return
    bar = progress(total=total if total is not None else len(pending), desc=desc, unit=unit)

    def finish(p: _Pending, result: Any) -> None:
        on_result(p.job, result, p.attempt)
        bar.update(weight(p.job, result) if weight is not None else 1)
        if status is not None:
            bar.set_postfix_str(status())

    def fail(p: _Pending, exc: BaseException, tb: str) -> None:
        if errors == "raise":
            raise exc
        assert error_result is not None
        result = error_result(p.job, f"{type(exc).__name__}: {exc}", p.attempt)
        if isinstance(result, dict):
            result["traceback"] = tb
        finish(p, result)

    try:
        if workers <= 0:
            runner = make_runner()
            try:
                for p in pending:
                    raise_if_terminated()
                    try:
                        result = runner(p.job)
                    except Exception as exc:
                        fail(p, exc, traceback.format_exc())
                        continue
                    finish(p, result)
            finally:
                _close(runner)
            return
        _run_in_processes(pending, make_runner, workers, finish, fail, error_result, errors, start_method,
                          threads_per_worker)
    finally:
        bar.close()


def _start(ctx: Any, make_runner: RunnerFactory, threads: int) -> _Worker:
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_worker_main, args=(make_runner, child, threads, os.getpid()), daemon=True)
    proc.start()
    child.close()
    return _Worker(proc, parent)


def _run_in_processes(queue: list[_Pending], make_runner: RunnerFactory, workers: int,
                      finish: Callable[[_Pending, Any], None], fail: Callable[[_Pending, BaseException, str], None],
                      error_result: Callable[[Any, str, int], Any] | None, errors: str, start_method: str,
                      threads: int) -> None:
    ctx = mp.get_context(start_method)
    pool = [_start(ctx, make_runner, threads) for _ in range(min(workers, len(queue)))]
    outstanding = len(queue)
    early_deaths = 0
    try:
        while outstanding:
            for w in pool:
                if w.ready and w.pending is None and queue:
                    w.pending = queue.pop(0)
                    w.conn.send(w.pending.job)
            wait([w.conn for w in pool] + [w.proc.sentinel for w in pool], timeout=5.0)
            raise_if_terminated()
            for w in list(pool):
                outstanding -= _drain(w, finish, fail)
                if not w.proc.is_alive():
                    outstanding -= _drain(w, finish, fail)  # what it sent just before exiting
                    if not w.ready:
                        early_deaths += 1
                        if early_deaths > workers + 1:
                            raise WorkerStartError(f"workers keep dying while starting (last exit code "
                                                   f"{w.proc.exitcode}); run with workers=0 to see the error")
                    outstanding -= _handle_death(w, queue, finish, error_result, errors)
                    pool.remove(w)
                    w.conn.close()
                    if queue and len(pool) < workers:
                        pool.append(_start(ctx, make_runner, threads))
            if not pool and queue:  # every worker died between jobs
                pool.append(_start(ctx, make_runner, threads))
    finally:
        _stop(pool)


def _stop(pool: list[_Worker]) -> None:
    """Ask idle workers to exit, terminate busy ones (an interrupt or an error stops the run), reap all."""
    for w in pool:
        with contextlib.suppress(BrokenPipeError, OSError):
            if w.pending is None:
                w.conn.send(None)
            else:
                w.proc.terminate()
    deadline = time.monotonic() + 5
    for w in pool:
        w.proc.join(timeout=max(0.1, deadline - time.monotonic()))
        if w.proc.is_alive():
            w.proc.kill()
            w.proc.join(timeout=2)


def _drain(w: _Worker, finish: Callable[[_Pending, Any], None],
           fail: Callable[[_Pending, BaseException, str], None]) -> int:
    """Handle every message waiting on a worker's pipe; returns how many jobs finished."""
    finished = 0
    while True:
        try:
            if not w.conn.poll():
                return finished
            kind, payload = w.conn.recv()
        except (EOFError, OSError):
            return finished  # the process sentinel reports the death
        if kind == "init_error":
            raise WorkerStartError(f"a worker could not start: {payload}")
        if kind == "ready":
            w.ready = True
            continue
        p, w.pending = w.pending, None
        assert p is not None
        finished += 1
        if kind == "done":
            finish(p, payload[1])
        else:
            _, exc, tb = payload
            fail(p, exc, tb)


def _handle_death(w: _Worker, queue: list[_Pending], finish: Callable[[_Pending, Any], None],
                  error_result: Callable[[Any, str, int], Any] | None, errors: str) -> int:
    """Retry the dead worker's job once, else record or raise; returns how many jobs finished (0 or 1)."""
    w.proc.join(timeout=1)
    p = w.pending
    if p is None:
        log.warning("worker %s exited (code %s) between jobs", w.proc.pid, w.proc.exitcode)
        return 0
    if p.attempt < MAX_ATTEMPTS:
        log.warning("worker %s died (exit code %s) running %s; retrying it in a new worker", w.proc.pid,
                    w.proc.exitcode, p.job)
        queue.insert(0, _Pending(p.job, p.attempt + 1))
        return 0
    message = f"worker process died (exit code {w.proc.exitcode}) in {p.attempt} attempts"
    if errors == "raise" or error_result is None:
        raise WorkerDied(f"{p.job}: {message}")
    finish(p, error_result(p.job, message, p.attempt))
    return 1
