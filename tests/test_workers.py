"""One worker pool for every stage: every job gets a result, crashes are recorded or raised, a dying worker's
job is retried once, and workers never outlive their parent."""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from genima.workers import WorkerDied, WorkerStartError, run_jobs


class _Runner:
    """A runner with scripted faults: job 1 raises, job 2 kills its worker on the first attempt (a marker file
    remembers it), job 3 kills it on every attempt. Other jobs succeed when they are even."""

    def __init__(self, marker_dir: str):
        self.marker_dir = Path(marker_dir)

    def __call__(self, job: int) -> dict:
        if job == 1:
            raise RuntimeError("simulated crash in job 1")
        first_try = self.marker_dir / f"tried_{job}"
        if job == 3 or (job == 2 and not first_try.exists()):
            first_try.touch()
            os._exit(3)
        return {"job": job, "success": job % 2 == 0, "pid": os.getpid()}


def failing_factory() -> _Runner:
    raise RuntimeError("cannot load the agent")


def _error(job: int, message: str, attempts: int) -> dict:
    return {"job": job, "success": False, "error": message}


@pytest.mark.parametrize("workers", [0, 2])
def test_every_job_gets_a_result_and_crashes_are_recorded(tmp_path, workers):
    results, attempts = {}, {}

    def on_result(job, result, n):
        results[job], attempts[job] = result, n

    jobs = [j for j in range(6) if workers > 0 or j not in (2, 3)]  # in-process cannot survive os._exit
    run_jobs(jobs, functools.partial(_Runner, str(tmp_path)), workers, on_result, desc="test", errors="record",
             error_result=_error)
    assert sorted(results) == jobs
    assert "simulated crash in job 1" in results[1]["error"] and "Traceback" in results[1]["traceback"]
    assert results[0]["success"] and results[4]["success"] and not results[5]["success"]
    if workers:
        assert attempts[2] == 2 and results[2]["success"]  # retried once, then fine
        assert "worker process died (exit code 3) in 2 attempts" in results[3]["error"] and attempts[3] == 2
        assert os.getpid() not in {r["pid"] for r in results.values() if "pid" in r}


@pytest.mark.parametrize("workers", [0, 2])
def test_data_stages_stop_at_the_first_error_with_its_own_exception(tmp_path, workers):
    with pytest.raises(RuntimeError, match="simulated crash in job 1"):
        run_jobs([0, 1, 4], functools.partial(_Runner, str(tmp_path)), workers, lambda *a: None, desc="test")
    if workers:
        with pytest.raises(WorkerDied, match="exit code 3"):
            run_jobs([3], functools.partial(_Runner, str(tmp_path)), workers, lambda *a: None, desc="test")


def test_worker_that_cannot_start_stops_the_run():
    with pytest.raises(WorkerStartError, match="cannot load the agent"):
        run_jobs([0, 1], failing_factory, 1, lambda *a: None, desc="test")


class _Sleeper:
    def __init__(self, pid_dir: str):
        self.pid_dir = Path(pid_dir)

    def __call__(self, job: int) -> None:
        (self.pid_dir / str(os.getpid())).touch()
        time.sleep(60)


def _pool_in_a_child(pid_dir: Path) -> subprocess.Popen:
    here = str(Path(__file__).parent)
    code = (f"import functools, sys; sys.path.insert(0, {here!r}); from test_workers import _Sleeper; "
            "from genima.workers import run_jobs; from genima.signals import install_signal_handlers; "
            "install_signal_handlers(); "
            f"run_jobs([0, 1], functools.partial(_Sleeper, {str(pid_dir)!r}), 2, lambda *a: None, desc='t')")
    proc = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.monotonic() + 60
    while len(list(pid_dir.iterdir())) < 2:
        assert time.monotonic() < deadline, "workers did not start"
        time.sleep(0.2)
    return proc


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie is gone for our purposes
        return fh.read().split()[2] != "Z"


def _gone_within(pids: list[int], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_workers_stop_with_their_parent(tmp_path, sig):
    proc = _pool_in_a_child(tmp_path)
    workers = [int(p.name) for p in tmp_path.iterdir()]
    proc.send_signal(sig)
    code = proc.wait(timeout=30)
    assert code == (143 if sig == signal.SIGTERM else -signal.SIGKILL)
    assert _gone_within(workers, 10), "workers outlived their parent"


def test_shards_split_the_jobs_between_machines():
    from genima.workers import ShardError, shard_of

    jobs = list(range(10))
    shares = [shard_of(jobs, f"{i}/3") for i in range(3)]
    assert sorted(j for share in shares for j in share) == jobs and shares[1] == [1, 4, 7]
    assert shard_of(jobs, "") == jobs
    for bad in ("3/3", "1", "a/b", "-1/2"):
        with pytest.raises(ShardError, match="expected i/n"):
            shard_of(jobs, bad, "eval.shard")
