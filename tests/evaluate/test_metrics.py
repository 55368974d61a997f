"""Wilson intervals and the aggregation written to eval_info.json."""

from __future__ import annotations

import math

import pytest

from genima.evaluate.metrics import aggregate, average_runs, wilson_interval


def test_wilson_matches_closed_form_values():
    # Reference values computed by hand from the Wilson formula (z = 1.96).
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4)
    assert hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(0.7225, abs=1e-4)


def test_wilson_narrows_with_more_episodes_and_contains_the_rate():
    widths = []
    for n in (10, 50, 150):
        s = int(0.7 * n)
        lo, hi = wilson_interval(s, n)
        assert lo <= s / n <= hi
        widths.append(hi - lo)
    assert widths[0] > widths[1] > widths[2]
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def _rec(task, success, reason=None, steps=10, diffusion=0.5):
    return {"task": task, "success": success, "steps": steps,
            "reason": reason or ("success" if success else "timeout"), "time_s": {"diffusion": diffusion}}


def test_aggregate_counts_errors_as_failures_and_weights_tasks_equally():
    recs = [_rec("a", True), _rec("a", True), _rec("a", False), _rec("a", False, "error"),
            _rec("b", True), _rec("b", False)]
    info = aggregate(recs, tasks=["a", "b", "c"])
    a = info["tasks"]["a"]
    assert (a["episodes"], a["successes"], a["errors"]) == (4, 2, 1)
    assert a["success_rate"] == 0.5
    assert a["reasons"] == {"error": 1, "success": 2, "timeout": 1}
    assert a["time_s"]["diffusion"] == pytest.approx(2.0)
    assert info["tasks"]["c"]["episodes"] == 0
    # Mean over tasks with episodes, equally weighted: (0.5 + 0.5) / 2, not pooled.
    assert info["mean_success_rate"] == 0.5
    assert info["episodes"] == 6 and info["successes"] == 3 and info["errors"] == 1
    lo, hi = info["ci95_pooled"]
    assert lo < 0.5 < hi


def test_average_over_checkpoints_pools_episodes():
    r1 = aggregate([_rec("a", True)] * 3 + [_rec("a", False)], ["a"])
    r2 = aggregate([_rec("a", False)] * 4, ["a"])
    avg = average_runs({"step-1": r1, "step-2": r2}, ["a"])
    t = avg["tasks"]["a"]
    assert t["episodes"] == 8 and t["successes"] == 3
    assert t["per_checkpoint"] == {"step-1": 0.75, "step-2": 0.0}
    assert math.isclose(avg["mean_success_rate"], 3 / 8)
    assert avg["checkpoints"] == ["step-1", "step-2"]
