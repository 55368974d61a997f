"""``genima bench eval`` times ``genima eval`` itself: fresh runs per worker count, the paper's three
checkpoints in one pool when asked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from genima.bench.config import BenchConfig
from genima.bench.eval import _eval_cfg, run


def test_the_checkpoints_asked_for_reach_the_agents_that_load_them(tmp_path: Path) -> None:
    from genima.evaluate.checkpoints import checkpoint_sets

    cfg = BenchConfig(eval_checkpoints=3)
    assert _eval_cfg(cfg, "genima", 2, tmp_path).checkpoints == 3
    assert _eval_cfg(cfg, "genima", 2, tmp_path).workers == 2
    assert len(checkpoint_sets(None, None, _eval_cfg(cfg, "expert", 2, tmp_path).checkpoints)) == 1  # loads none


@pytest.mark.slow
def test_a_run_reports_wall_clock_and_steady_rates_per_worker_count(tmp_path: Path) -> None:
    cfg = BenchConfig(out_dir=str(tmp_path), eval_agents=["expert"], eval_episodes=1, eval_workers=[0, 1],
                      eval_image_size=32)
    assert run(cfg) == 0
    results = json.loads((tmp_path / "bench_eval.json").read_text())["results"]
    assert [(r["agent"], r["workers"], r["episodes"]) for r in results] == [("expert", 0, 1), ("expert", 1, 1)]
    for r in results:
        assert r["wall_s"] >= r["busy_s"] > 0 and r["success_rate"] == 1.0
        assert r["time_s"]["obs_render"] > 0 and r["time_s"]["sim"] > 0 and r["steps"] > 0  # the time split
    assert results[0]["speedup"] == 1.0
