"""Evaluation folders read back: the paired perturbation drops of Fig. 5."""

from __future__ import annotations

from pathlib import Path

import pytest

from genima.evaluate.metrics import aggregate
from genima.fileio import write_json
from genima.report.results import find_runs, perturbation_drops, perturbation_groups, timing_rows


def _run(root: Path, name: str, agent: str, outcomes: dict[str, list[bool]], perturb: tuple[str, ...] = (),
         checkpoints: tuple[str, ...] = ("",)) -> None:
    """An eval folder with per-episode records: episode i of a task has seed 1000 + i; with several checkpoint
    sets, the older ones fail everything (so a drop computed against them would show)."""
    out = root / name
    records = []
    for c, checkpoint in enumerate(checkpoints):
        newest = c == len(checkpoints) - 1
        for task, oks in outcomes.items():
            for i, ok in enumerate(oks):
                rec = {"task": task, "index": i, "seed": 1000 + i, "checkpoint": checkpoint, "success": ok and newest,
                       "steps": 10, "reason": "success" if ok and newest else "timeout"}
                write_json(out / "episodes" / (checkpoint or ".") / task / f"{i:04d}.json", rec)
                records.append(rec)
    info = {"label": agent + (f" [{'+'.join(perturb)}]" if perturb else ""), "agent": agent,
            "perturb": list(perturb), **aggregate(records, list(outcomes))}
    if len(checkpoints) > 1:
        info["per_checkpoint"] = {c: {} for c in checkpoints}
    write_json(out / "eval_info.json", info)


def test_drops_pair_each_perturbed_episode_with_the_same_seed_unperturbed_at_the_newest_checkpoint(
        tmp_path: Path) -> None:
    # unperturbed: 20 episodes per task over three checkpoints; the newest succeeds on 0-9 of a, 0-4 of b
    _run(tmp_path, "g", "genima", {"a": [True] * 10 + [False] * 10, "b": [True] * 5 + [False] * 15},
         checkpoints=("step-1", "step-2", "step-3"))
    # perturbed: the first 10 seeds per task at the newest checkpoint
    _run(tmp_path, "g_light", "genima", {"a": [True] * 8 + [False] * 2, "b": [True] * 5 + [False] * 5},
         perturb=("lighting",))
    [drop] = perturbation_drops(perturbation_groups(find_runs([tmp_path])))
    assert drop.agent == "genima" and drop.perturbation == "lighting" and drop.episodes == 20
    assert drop.unperturbed == pytest.approx((10 / 10 + 5 / 10) / 2)  # the same seeds, not all 20 or 60 episodes
    assert drop.perturbed == pytest.approx((8 / 10 + 5 / 10) / 2)
    assert drop.drop == pytest.approx(0.1)


def test_a_perturbed_run_of_other_models_than_the_unperturbed_one_is_left_out(tmp_path: Path) -> None:
    _run(tmp_path, "g", "genima", {"a": [True] * 4}, checkpoints=("step-1", "step-2"))
    _run(tmp_path, "g_light", "genima", {"a": [True, False]}, perturb=("lighting",))
    _run(tmp_path, "g_dark", "genima", {"a": [False, False]}, perturb=("background",))
    write_json(tmp_path / "g" / "run.json", {"checkpoints": {"step-1": {"controller": "old"},
                                                             "step-2": {"controller": "new"}}})
    write_json(tmp_path / "g_light" / "run.json", {"checkpoints": {"": {"controller": "old"}}})
    write_json(tmp_path / "g_dark" / "run.json", {"checkpoints": {"": {"controller": "new"}}})
    groups = perturbation_groups(find_runs([tmp_path]))
    assert set(groups["genima"]) == {"none", "background"}
    [drop] = perturbation_drops(groups)
    assert drop.perturbation == "background" and drop.drop == pytest.approx(1.0)


def test_a_perturbed_run_without_unperturbed_episodes_gives_no_drop(tmp_path: Path) -> None:
    _run(tmp_path, "a_light", "act", {"a": [True, False]}, perturb=("lighting",))
    assert perturbation_drops(perturbation_groups(find_runs([tmp_path]))) == []


def test_seconds_per_episode_pool_the_checkpoint_sets_of_a_run(tmp_path: Path) -> None:
    def summary(n: int, sim: float) -> dict:
        return {"episodes": n, "successes": 0, "success_rate": 0.0, "time_s": {"sim": sim, "controller": 1.0}}

    per = {"step-1": {"tasks": {"a": summary(2, 4.0)}}, "step-2": {"tasks": {"a": summary(2, 8.0)}}}
    write_json(tmp_path / "three" / "eval_info.json", {
        "label": "three", "agent": "genima", "mean_success_rate": 0.0, "episodes": 4, "per_checkpoint": per,
        "tasks": {"a": {"episodes": 4, "successes": 0, "success_rate": 0.0}}})  # pooled: no times of its own
    write_json(tmp_path / "one" / "eval_info.json", {
        "label": "one", "agent": "act", "mean_success_rate": 0.0, "episodes": 2, "tasks": {"a": summary(2, 2.0)}})
    rows = {r["label"]: r for r in timing_rows(find_runs([tmp_path]))}
    assert rows["three"] == {"label": "three", "controller": 0.5, "sim": 3.0}
    assert rows["one"] == {"label": "one", "controller": 0.5, "sim": 1.0}


def test_runs_of_one_agent_are_told_apart_by_their_folders(tmp_path: Path) -> None:
    _run(tmp_path, "genima", "genima", {"a": [True]})
    _run(tmp_path, "genima-rendered", "genima", {"a": [False]})
    _run(tmp_path, "other", "act", {"a": [True]})
    _run(tmp_path, "act-again", "act", {"a": [True]})
    assert sorted(r.label for r in find_runs([tmp_path])) == ["act (act-again)", "act (other)", "genima",
                                                             "genima (genima-rendered)"]


@pytest.mark.parametrize("group,value,expected", [
    ("controller_steps", "6000-seed-2", ("6000", 2)), ("controller_steps", "6000", ("6000", 0)),
    ("controller_seed", "1", ("profile", 1)), ("act_seed", "0", ("profile", 0)),
    ("demos", "25", ("25", 0)), ("execution_horizon", "seed-x", ("seed-x", 0))])
def test_an_ablation_bar_names_its_setting_and_training_seed(group: str, value: str,
                                                             expected: tuple[str, int]) -> None:
    from genima.report.results import seed_of

    assert seed_of(group, value) == expected
