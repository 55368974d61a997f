"""``genima quickstart``: run the DVC pipeline of the repository (tiny profile) and say where the report is.

The pipeline is defined once, in ``dvc.yaml``; quickstart is ``dvc repro`` plus the checks a newcomer needs.
DVC skips stages whose dependencies did not change, and every stage resumes its own half-finished outputs,
so a second run reuses what is done.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from genima.config import QuickstartConfig
from genima.errors import GenimaError
from genima.log import get_logger

log = get_logger(__name__)


def find_pipeline_root(start: Path | None = None) -> Path:
    """The folder holding ``dvc.yaml``: the working directory or one above it, else this source checkout."""
    here = (start or Path.cwd()).resolve()
    for folder in (here, *here.parents, Path(__file__).resolve().parents[2]):
        if (folder / "dvc.yaml").is_file() and (folder / "params.yaml").is_file():
            return folder
    raise GenimaError("no dvc.yaml found: run `genima quickstart` inside a clone of the genima repository")


def run(cfg: QuickstartConfig) -> int:
    root = find_pipeline_root()
    env = {"WANDB_MODE": "offline", "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", **os.environ,
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    dvc = [sys.executable, "-m", "dvc"]
    if not (root / ".dvc").is_dir():
        subprocess.run([*dvc, "init", "-q", *([] if (root / ".git").exists() else ["--no-scm"])], cwd=root,
                       check=True, env=env)
    cmd = [*dvc, "repro", *(["--force"] if cfg.force else []), *cfg.stages]
    log.info(f"running the tiny pipeline in {root}: {' '.join(cmd[2:])}")
    t0 = time.time()
    proc = subprocess.run(cmd, cwd=root, env=env)
    if proc.returncode != 0:
        raise GenimaError(f"`dvc repro` failed (exit {proc.returncode}); the message above names the stage. "
                          "Fix it and rerun: finished stages are reused")
    report = root / cfg.report
    print(f"\ngenima quickstart finished in {time.time() - t0:.0f} s")
    if report.is_file():
        print(f"report: {report}")
        md = report.with_suffix(".md")
        if md.is_file():
            print("\n" + md.read_text().split("\n\n## ")[0][:3000])
    return 0
