"""Config of `genima bench <what>`: each benchmark reports ratios against a baseline in the same run."""

from __future__ import annotations

from dataclasses import dataclass

from genima.cfg import value


@dataclass
class BenchConfig:
    out_dir: str = "outputs/bench"
    repeats: int = value(3, ge=1)
