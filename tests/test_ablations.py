"""The Fig. 4 ablations: every override is a real key of the results profile that reaches a stage upstream of
Genima's evaluation, checked before anything is queued; the results pipeline's stages are valid commands."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from genima.ablations import (
    ABLATIONS,
    BASE_VALUES,
    PIPELINE,
    PROFILE,
    Ablation,
    AblationError,
    check,
    find,
    queue_command,
    tracked_by_target,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tracked_by(request) -> dict[str, set[str]]:
    import os

    here = os.getcwd()
    os.chdir(ROOT)
    try:
        return tracked_by_target(list(ABLATIONS))
    finally:
        os.chdir(here)


@pytest.fixture(scope="module")
def evaluation_outputs() -> dict[str, list[str]]:
    """Each stage of the results pipeline (``eval@genima``, ...) -> the outputs it declares."""
    from dvc.repo import Repo

    stages = [s for s in Repo(str(ROOT)).index.stages if s.path_in_repo == str(PIPELINE)]
    return {s.addressing.rpartition(":")[2]: [str(o.def_path) for o in s.outs] for s in stages}


@pytest.fixture(scope="module")
def tracked(tracked_by: dict[str, set[str]]) -> set[str]:
    return tracked_by["eval@genima"]


@pytest.mark.parametrize("ablation", ABLATIONS, ids=lambda a: a.name)
def test_each_ablation_reaches_a_stage_upstream_of_its_evaluation(ablation: Ablation,
                                                                   tracked_by: dict[str, set[str]],
                                                                   evaluation_outputs: dict[str, list[str]],
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    check(ablation, tracked_by[ablation.target])
    cmd = queue_command(ablation)
    assert cmd[cmd.index("--name") + 1] == ablation.name and f"{PIPELINE}:{ablation.target}" in cmd
    assert str(ablation.evaluation) in evaluation_outputs[ablation.target]  # where collect fetches it from
    assert f"{PROFILE}:++eval.ablation={ablation.group}" in cmd  # the report groups the bars by it


def test_overrides_that_cannot_run_are_refused_by_name(tracked: set[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    with pytest.raises(AblationError, match=r"ablation 'k-x'.*render\.nope"):
        check(Ablation("k", "x", ("render.nope=1",)), tracked)
    with pytest.raises(AblationError, match=r"ablation 'k-x'.*render\.K=zero"):
        check(Ablation("k", "x", ("render.K=zero",)), tracked)
    with pytest.raises(AblationError, match="reaches no stage upstream of eval@genima"):
        check(Ablation("k", "x", ("eval_targets.max_frames=3",)), tracked)
    with pytest.raises(AblationError, match="unknown ablation"):
        find(["chunk-k-11"])


def test_the_former_broken_ablations_are_real_now() -> None:
    names = {a.name for a in ABLATIONS}
    assert {"demos-5", "demos-10", "demos-25", "demos-50", "tiling-untiled"} <= names
    assert all(not o.startswith("render.episodes_per_task") for a in ABLATIONS for o in a.overrides)


def test_the_views_ablation_trains_genimas_controller_on_every_view_with_the_seed_it_names(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from genima.constants import VIEW_ORDER
    from genima.sections import load_config

    monkeypatch.chdir(ROOT)
    base = load_config("train_controller", [PROFILE], [])
    assert "wrist" not in base.controller.views  # the profile's controller: the static views
    for name, seed in (("controller-views-all", 0), ("controller-views-all-seed-2", 2)):
        (ablation,) = find([name])
        overrides = [o.partition(".")[2] for o in ablation.overrides]
        cfg = load_config("train_controller", [PROFILE], overrides)
        assert list(cfg.controller.views) == list(VIEW_ORDER) and cfg.trainer.seed == seed
        assert ablation.target == "eval@genima"


def test_every_group_has_its_base_value_and_no_ablation_repeats_it() -> None:
    assert set(BASE_VALUES) == {a.group for a in ABLATIONS}
    assert all(a.value != BASE_VALUES[a.group] for a in ABLATIONS)


def _stage_commands() -> list[tuple[str, str]]:
    from dvc.repo import Repo

    repo = Repo(str(ROOT))
    return [(s.addressing, s.cmd) for s in repo.index.stages if s.path_in_repo in (str(PIPELINE), "dvc.yaml")]


@pytest.mark.parametrize("stage,cmd", _stage_commands())
def test_every_pipeline_stage_is_a_valid_genima_command(stage: str, cmd: str, monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    """``genima config show`` parses each stage's command line exactly as the stage would run it."""
    from genima.cli import main

    monkeypatch.chdir(ROOT)
    words = shlex.split(cmd)
    assert words[0] == "genima", stage
    code = main(["config", "show", *words[1:]])
    assert code == 0, f"{stage}: {capsys.readouterr().err[-800:]}"
