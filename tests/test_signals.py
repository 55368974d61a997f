"""SIGTERM stops genima's long loops even when Python swallowed the signal's exception (raised inside a
``__del__``, where it is printed and ignored): the worker pools check between jobs."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from genima.signals import Terminated


class _Quick:
    """A job runner: a short pause, then the job itself."""

    def __call__(self, job: int) -> int:
        time.sleep(0.05)
        return job


@pytest.mark.parametrize("workers", [0, 1])
def test_a_swallowed_sigterm_still_stops_the_worker_pool(workers: int) -> None:
    here = str(Path(__file__).parent)
    code = f"""
import os, signal, sys, time
sys.path.insert(0, {here!r})
from test_signals import _Quick
from genima.signals import install_signal_handlers
from genima.workers import run_jobs
install_signal_handlers()

class Swallows:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.2)  # the handler runs in here: its Terminated is printed and ignored

def on_result(job, result, attempts):
    print("done", job, flush=True)
    if job == 2:
        Swallows()

run_jobs(range(40), _Quick, {workers}, on_result, desc="t")
print("went on", flush=True)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "Exception ignored" in proc.stderr and "Terminated" in proc.stderr  # the signal was swallowed
    assert proc.returncode == 143, proc.stderr[-2000:]
    assert "went on" not in proc.stdout
    assert proc.stdout.count("done") < 40


def test_terminated_exits_with_128_plus_the_signal() -> None:
    assert Terminated(15).code == 143 and Terminated(1).code == 129


def test_sigint_stops_a_command_that_inherited_it_as_ignored() -> None:
    """A shell's background job or a pytest-xdist worker starts with SIGINT ignored; Python would then drop it."""
    code = ("from genima.signals import install_signal_handlers; install_signal_handlers(); import time; "
            "print('ready', flush=True); time.sleep(30)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) != 0 and "KeyboardInterrupt" in proc.stderr.read()
