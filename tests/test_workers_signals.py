"""SIGINT, SIGTERM and SIGHUP to a multi-worker command stop its workers within seconds; the command exits
128 + signal, leaves its store valid, and a rerun resumes (collect, render and eval, each with two workers)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ENV = {**os.environ, "WANDB_MODE": "offline", "OMP_NUM_THREADS": "1", "GENIMA_PROGRESS": "0"}


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _interrupt(args: list[str], started: callable, sig: signal.Signals) -> tuple[int, list[int]]:
    """Run ``genima ARGS``, wait until ``started()`` and it has two workers, send ``sig``; (exit code, workers)."""
    proc = subprocess.Popen([sys.executable, "-m", "genima", *args], env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    workers: list[int] = []
    while time.monotonic() < deadline and proc.poll() is None:
        workers = _children(proc.pid)
        if len(workers) >= 2 and started():
            break
        time.sleep(0.2)
    assert proc.poll() is None and len(workers) >= 2, "the command finished or never started two workers"
    proc.send_signal(sig)
    code = proc.wait(timeout=60)
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(w) for w in workers), f"workers outlived the command ({proc.stderr.read()[-500:]})"
    assert "rerun the same command to resume" in proc.stderr.read()
    return code, workers


def _run(args: list[str]) -> None:
    out = subprocess.run([sys.executable, "-m", "genima", *args], env=ENV, capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]


@pytest.mark.slow
def test_collect_stops_its_workers_on_sigterm_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "demos"
    args = ["collect", "tasks=[push_button]", "episodes_per_task=8", "workers=2", "sim.image_size=16",
            f"out_dir={out}"]
    records = out / "records" / "push_button"
    code, _ = _interrupt(args, lambda: records.is_dir() and any(records.iterdir()), signal.SIGTERM)
    assert code == 128 + signal.SIGTERM
    _run(["data", "validate", str(out)])
    _run(args)
    assert len(list(records.iterdir())) == 8


@pytest.mark.slow
def test_render_stops_its_workers_on_sigint_and_resumes(tmp_path: Path) -> None:
    from genima.targets.synthetic import write_synthetic_demos

    # enough episodes that a fast machine is still rendering when the signal comes (6 took 12 s in all)
    demos = write_synthetic_demos(tmp_path / "demos", episodes=20, num_steps=40, image_size=48)
    out = tmp_path / "targets"
    args = ["render", f"demos={demos.root}", f"out_dir={out}", "workers=2",
            "renderer=pyrender", "variants=[diffusion]", "view_size=32"]  # spawned, slow enough to stop
    # once an episode is written the workers are rendering and the command's handlers are installed
    code, _ = _interrupt(args, lambda: any((out / "diffusion" / "episodes").rglob("*.h5")), signal.SIGINT)
    assert code == 130
    _run(args)
    _run(["data", "validate", str(out / "diffusion")])


@pytest.mark.slow
def test_eval_stops_its_workers_on_sighup_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    args = ["eval", "agent=expert", "tasks=[push_button]", "episodes=6", "workers=2", "videos=0", "train_demos=''",
            "sim.image_size=16", f"out_dir={out}"]
    code, _ = _interrupt(args, lambda: (out / "run.json").is_file(), signal.SIGHUP)
    assert code == 128 + signal.SIGHUP
    _run(args)
    assert json.loads((out / "eval_info.json").read_text())["tasks"]["push_button"]["episodes"] == 6
