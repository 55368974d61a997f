"""Config of `genima bench <what>`: each benchmark reports ratios against a baseline in the same run."""

from __future__ import annotations

from dataclasses import dataclass

from genima.cfg import value


@dataclass
class BenchConfig:
    out_dir: str = "outputs/bench"
    repeats: int = value(3, ge=1)
    # store
    store_data: str = ""  # a demos dataset to take frames from; empty: synthetic render-like frames
    store_episodes: int = value(4, ge=1)
    store_steps: int = value(50, ge=1)
    store_image_size: int = value(256, ge=16)
    store_reads: int = value(300, ge=1)
