"""Config of `genima report`."""

from __future__ import annotations

from dataclasses import dataclass

from genima.config import value


@dataclass
class ReportConfig:
    """``genima report``: Markdown/HTML pages, dvc metrics and plots files from evaluation folders."""

    results: list[str] = value(["outputs/eval"], help="eval folders, or folders searched for eval_info.json")
    out_dir: str = "outputs/report"
    target_accuracy: list[str] = value(["outputs/eval_targets"],
                                       help="`genima eval targets` outputs (target_accuracy.json) shown if present")
    title: str = "genima evaluation report"
    metrics_file: str = value("", help="also write metrics.json here: a git-tracked `dvc metrics` file (cache: "
                                       "false), so `dvc metrics diff` compares a run with the committed one")
    scaling: list[str] = value([], help="folders of the scaling measurements: `genima eval targets` and Genima "
                                        "evaluations of single diffusion checkpoints (the compute axis)")
