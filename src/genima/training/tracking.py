"""Experiment tracking: wandb (offline unless the user configured online) plus a local CSV or DVCLive log.

Run names carry the DVC experiment name when running under ``dvc exp run`` or ``genima repro``; the resolved
config and the git / DVC revision are logged with every run and written to ``out_dir/run_info.json``. The CSV
log starts a ``logs/version_N`` folder per (re)start; :func:`merge_csv_logs` joins them into ``logs/metrics.csv``,
the file ``dvc plots`` reads, so the plots follow a resumed run.
"""

from __future__ import annotations

import csv
import io
import os
import subprocess
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from genima.fileio import write_json, write_text
from genima.identity import CODE_KEY, STAGE_CODE, code_identity
from genima.log import get_logger
from genima.training.config import TrackingConfig

#: beside a training's outputs: its stage, run name, git revision and code digest
RUN_INFO = "run_info.json"

log = get_logger("genima.train")


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def revision_info() -> dict[str, Any]:
    """Git commit, dirty flag and DVC experiment variables of the current run."""
    return {
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
        "dvc_exp_name": os.environ.get("DVC_EXP_NAME", ""),
        "dvc_exp_baseline_rev": os.environ.get("DVC_EXP_BASELINE_REV", ""),
    }


def run_name(cfg: TrackingConfig, stage: str, now: datetime | None = None) -> str:
    """``cfg.run_name``, else ``<DVC experiment>-<stage>-<UTC time>`` (the experiment only under ``dvc exp run``,
    which sets ``DVC_EXP_NAME``): runs of one stage stay apart in the tracker, and sort by when they started."""
    if cfg.run_name:
        return cfg.run_name
    stamp = (now or datetime.now(timezone.utc)).astimezone(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return "-".join(part for part in (os.environ.get("DVC_EXP_NAME", ""), stage, stamp) if part)


def stage_code(stage: str) -> str | None:
    """The code digest of training ``stage`` (``diffusion``, ``controller``; :data:`genima.identity.STAGE_CODE`),
    recorded in :data:`RUN_INFO`; None for another stage name (a test's)."""
    command = f"train {stage}"
    return code_identity(command) if command in STAGE_CODE else None


def build_loggers(cfg: TrackingConfig, out_dir: str | Path, stage: str, run_config: dict[str, Any]) -> list[Any]:
    """Lightning loggers for one training stage, and ``run_info.json`` beside the outputs."""
    out_dir = Path(out_dir)
    code = stage_code(stage)
    info = {"stage": stage, "run_name": run_name(cfg, stage), **revision_info(), **({CODE_KEY: code} if code else {})}
    write_json(out_dir / RUN_INFO, info)
    loggers: list[Any] = []
    if cfg.local == "csv":
        from lightning.pytorch.loggers import CSVLogger

        loggers.append(CSVLogger(save_dir=str(out_dir), name="logs"))  # logs/version_N per (re)start
    elif cfg.local == "dvclive":
        from dvclive.lightning import DVCLiveLogger

        loggers.append(DVCLiveLogger(dir=str(out_dir / "dvclive"), save_dvc_exp=False, dvcyaml=None))
    if cfg.wandb != "disabled":
        import wandb
        from lightning.pytorch.loggers import WandbLogger

        mode = cfg.wandb
        if mode == "online" and not (os.environ.get("WANDB_API_KEY") or _has_netrc_key()):
            mode = "offline"
        # wandb prints a three-line banner for offline runs whatever WANDB_QUIET says; only `silent` stops it
        # (docs/decisions.md, "Training"), and one line of ours says where the run is
        extra = {"settings": wandb.Settings(silent=True)} if mode == "offline" else {}
        # an absolute folder: a wandb service shared with a parent process (WANDB_SERVICE) resolves a relative
        # one against its own working directory, and the run would land outside the stage's outputs
        wandb_logger = WandbLogger(project=cfg.project, name=info["run_name"], save_dir=str(out_dir.resolve()),
                                   mode=mode, config={**run_config, "revision": info}, log_model=False, **extra)
        if mode == "offline":
            log.info(f"{stage}: wandb run {info['run_name']} kept offline under {out_dir / 'wandb'} "
                     "(`wandb sync` uploads it)")
        # Lightning passes wandb's deprecated `anonymous` setting even when unset, and wandb warns about it
        wandb_logger._wandb_init.pop("anonymous", None)
        loggers.append(wandb_logger)
    for logger in loggers[:1] if cfg.local != "none" else []:
        logger.log_hyperparams({"config": run_config, "revision": info})
    return loggers


def _has_netrc_key() -> bool:
    netrc = Path.home() / ".netrc"
    return netrc.is_file() and "api.wandb.ai" in netrc.read_text(errors="ignore")


def finish_runs(loggers: list[Any]) -> None:
    """End the wandb runs a training stage started. Lightning leaves them open, and a later stage in the same
    process (a sweep run from Python, the test suite) would then log into the old run instead of its own."""
    from lightning.pytorch.loggers import WandbLogger

    for logger in loggers:
        if isinstance(logger, WandbLogger) and logger._experiment is not None:
            logger._experiment.finish()


def merge_csv_logs(out_dir: str | Path) -> Path | None:
    """Join the CSV logs of every (re)start (``logs/version_N/metrics.csv``, oldest first) into
    ``logs/metrics.csv``: a resumed run logs again the steps after its checkpoint, and the newest sitting's rows
    replace the older ones from its first logged step on. None when there is no CSV log."""
    logs = Path(out_dir) / "logs"
    versions = sorted(logs.glob("version_*/metrics.csv"), key=lambda p: int(p.parent.name.removeprefix("version_")))
    if not versions:
        return None
    rows: list[dict[str, str]] = []
    fields: list[str] = []
    for path in versions:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            new = list(reader)
            fields += [k for k in reader.fieldnames or [] if k not in fields]
        steps = [int(r["step"]) for r in new if r.get("step", "").isdigit()]
        if steps:
            rows = [r for r in rows if int(r.get("step") or 0) < min(steps)]
        rows += new
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=fields)
    writer.writeheader()
    writer.writerows(rows)
    return write_text(logs / "metrics.csv", out.getvalue())
