"""``genima quickstart`` times each DVC stage from DVC's own output lines."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from genima.quickstart import run_timed, stage_table

FAKE_DVC = r"""
import sys, time
print("Stage 'collect_train' didn't change, skipping")
print("Running stage 'render':\n> genima render", flush=True)
sys.stdout.write("progress 50%\r"); sys.stdout.flush()
time.sleep(0.3)
print("Running stage 'train_controller':", flush=True)
time.sleep(0.1)
sys.exit(int(sys.argv[1]))
"""


def test_stages_are_timed_from_dvc_lines_and_output_passes_through(tmp_path: Path, capfd) -> None:
    script = tmp_path / "fake_dvc.py"
    script.write_text(FAKE_DVC)
    code, stages = run_timed([sys.executable, str(script), "0"], tmp_path, dict(os.environ))
    assert code == 0
    assert [(s["stage"], s["status"]) for s in stages] == [("collect_train", "reused"), ("render", "ran"),
                                                           ("train_controller", "ran")]
    assert stages[1]["seconds"] >= 0.3 and 0.1 <= stages[2]["seconds"] < stages[1]["seconds"]
    assert "progress 50%\r" in capfd.readouterr().out  # progress bars are not swallowed
    table = stage_table(stages, 1.0)
    assert "| render | ran |" in table and "| total |" in table


def test_a_failing_stage_is_marked_failed(tmp_path: Path) -> None:
    script = tmp_path / "fake_dvc.py"
    script.write_text(FAKE_DVC)
    code, stages = run_timed([sys.executable, str(script), "3"], tmp_path, dict(os.environ))
    assert code == 3 and stages[-1]["status"] == "failed"
