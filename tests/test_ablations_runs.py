"""Ablations run as named DVC experiments, one after another from the committed base, and an interrupted run
resumes where it stopped (a real DVC repository with a two-stage stand-in of the results pipeline)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from genima import ablations
from genima.ablations import Ablation, AblationError, experiment_revision, run_all

PIPELINE = Path("pipelines/results/dvc.yaml")
PROFILE = Path("pipelines/results/params.yaml")

#: "make" stands for the upstream stages (it logs each run), "eval@genima" for Genima's evaluation and "eval@act"
#: for another agent's; an evaluation fails once when the profile says so, as a killed run would.
STAGES = {
    "stages": {
        "make": {"wdir": "../..", "cmd": f"{sys.executable} make.py", "deps": ["make.py"],
                 "params": [{str(PROFILE): ["a"]}], "outs": [{"outputs/results/a.txt": {"persist": True}}]},
        "eval": {"foreach": ["genima", "act"], "do": {
            "wdir": "../..", "cmd": f"{sys.executable} evaluate.py ${{item}}",
            "deps": ["outputs/results/a.txt", "evaluate.py"], "params": [{str(PROFILE): ["eval"]}],
            "outs": [{"outputs/results/eval/${item}": {"persist": True}}]}},
        # a stage Genima's evaluation does not need, never recorded (as one still running would be)
        "other": {"wdir": "../..", "cmd": "echo done > outputs/results/other.txt",
                  "outs": [{"outputs/results/other.txt": {"persist": True}}]},
    },
}
#: Like a genima stage, "make" resumes: run again over its finished output, it does nothing.
MAKE = """import yaml, pathlib
p = yaml.safe_load(open("pipelines/results/params.yaml"))
out = pathlib.Path("outputs/results/a.txt")
out.parent.mkdir(parents=True, exist_ok=True)
if not (out.exists() and out.read_text() == str(p["a"]["x"])):
    out.write_text(str(p["a"]["x"]))
    with open("make.log", "a") as f: f.write(str(p["a"]["x"]) + "\\n")
"""
EVALUATE = """import json, os, pathlib, sys, yaml
p = yaml.safe_load(open("pipelines/results/params.yaml"))
if p["a"].get("fail_once") and not os.path.exists("failed_once"):
    open("failed_once", "w").close(); sys.exit(1)
agent = sys.argv[1]
out = pathlib.Path("outputs/results/eval") / agent; out.mkdir(parents=True, exist_ok=True)
x = pathlib.Path("outputs/results/a.txt").read_text()
(out / "metrics.json").write_text(json.dumps({"x": x, "ablation": p["eval"]["ablation"]}))
(out / "eval_info.json").write_text(json.dumps({"agent": agent, "x": x, "ablation": p["eval"]["ablation"],
                                                "ablation_value": str(p["eval"]["ablation_value"])}))
"""


def _sh(repo: Path, *cmd: str) -> str:
    return subprocess.run(list(cmd), cwd=repo, check=True, capture_output=True, text=True).stdout


@pytest.fixture
def repo(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    root = tmp_path / "repo"
    (root / "pipelines" / "results").mkdir(parents=True)
    (root / PIPELINE).write_text(yaml.safe_dump(STAGES))
    (root / PROFILE).write_text(yaml.safe_dump({"a": {"x": 1, "fail_once": False},
                                                "eval": {"ablation": "", "ablation_value": ""}}))
    (root / "make.py").write_text(MAKE)
    (root / "evaluate.py").write_text(EVALUATE)
    (root / ".gitignore").write_text("make.log\nfailed_once\n")
    dvc = [sys.executable, "-m", "dvc"]
    for cmd in (["git", "init", "-q"], ["git", "config", "user.email", "t@t"], ["git", "config", "user.name", "t"],
                [*dvc, "init", "-q"], [*dvc, "config", "core.analytics", "false"]):
        _sh(root, *cmd)
    monkeypatch.chdir(root)
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    _sh(root, *dvc, "repro", f"{PIPELINE}:eval@genima", f"{PIPELINE}:eval@act")  # the base (table1), committed
    _sh(root, "git", "add", "-A")
    _sh(root, "git", "commit", "-qm", "base")
    (root / "make.log").write_text("")
    return root


def test_ablations_run_one_after_another_from_the_base_and_resume(repo: Path, monkeypatch: pytest.MonkeyPatch):
    chosen = (Ablation("x", "2", ("a.x=2",)), Ablation("x", "3", ("a.x=3", "a.fail_once=true")))
    monkeypatch.setattr(ablations, "ABLATIONS", chosen)
    edited = (repo / PROFILE).read_text()
    (repo / PROFILE).write_text(edited.replace("x: 1", "x: 7"))  # a change of the user's, no ablation's
    with pytest.raises(AblationError, match="uncommitted changes that are no ablation's"):
        run_all([], PIPELINE, PROFILE, checked=False)
    assert "x: 7" in (repo / PROFILE).read_text()  # left as it was
    (repo / PROFILE).write_text(edited)
    (repo / "outputs/results/other.txt").write_text("partial")  # another stage's output, in progress
    with pytest.raises(AblationError, match="rerun to resume"):
        run_all([], PIPELINE, PROFILE, checked=False)
    assert experiment_revision("x-2") is not None and experiment_revision("x-3") is None
    assert ablations.holds(chosen[1], PROFILE)  # the workspace still holds the interrupted ablation
    assert run_all([], PIPELINE, PROFILE, checked=False) == ["x-3"]  # x-2 is not run again
    # each ablation's upstream stage ran once: the interrupted one resumed without redoing it
    assert (repo / "make.log").read_text().split() == ["2", "3"]
    assert _sh(repo, "git", "status", "--porcelain", str(PROFILE)) == ""  # the base is back
    assert json.loads((repo / "outputs/results/eval/genima/metrics.json").read_text())["x"] == "1"
    assert (repo / "outputs/results/other.txt").read_text() == "partial"  # untouched by the restores
    shown = _sh(repo, sys.executable, "-m", "dvc", "exp", "show", "--json")
    assert "x-2" in shown and "x-3" in shown

    # collected for the report: each experiment's evaluation, and the base's labelled as the group's base value
    monkeypatch.setattr(ablations, "BASE_VALUES", {"x": "1"})
    fetched = ablations.collect([])
    assert sorted(p.name for p in fetched) == ["x-1", "x-2", "x-3"]
    infos = {p.name: json.loads((p / "eval_info.json").read_text()) for p in fetched}
    assert {n: (i["x"], i["ablation"], i["ablation_value"]) for n, i in infos.items()} == {
        "x-1": ("1", "x", "1"), "x-2": ("2", "x", "2"), "x-3": ("3", "x", "3")}


def test_ablations_of_two_evaluations_each_run_theirs_from_the_base_of_both(repo: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """An ablation of another agent (ACT on RGB, ``eval@act``) reruns that agent's evaluation; the next ablation
    starts from the base of every evaluation, and ``collect`` fetches each from its own folder."""
    chosen = (Ablation("x", "2", ("a.x=2",)), Ablation("y", "5", ("a.x=5",), "eval@act"))
    monkeypatch.setattr(ablations, "ABLATIONS", chosen)
    assert chosen[1].evaluation == Path("outputs/results/eval/act")
    assert run_all([], PIPELINE, PROFILE, checked=False) == ["x-2", "y-5"]
    for agent in ("genima", "act"):  # both back at the base
        assert json.loads((repo / f"outputs/results/eval/{agent}/metrics.json").read_text())["x"] == "1"
    assert f"{PIPELINE}:eval@act" in ablations.queue_command(chosen[1])
    monkeypatch.setattr(ablations, "BASE_VALUES", {"x": "1", "y": "1"})
    (repo / "outputs/results/ablations/y-5").mkdir(parents=True)  # a collection of an older y-5, replaced
    (repo / "outputs/results/ablations/y-5/eval_info.json").write_text(json.dumps({"agent": "act", "x": "old"}))
    infos = {p.name: json.loads((p / "eval_info.json").read_text()) for p in ablations.collect([])}
    assert {n: (i["agent"], i["x"], i["ablation"]) for n, i in infos.items()} == {
        "x-1": ("genima", "1", "x"), "x-2": ("genima", "2", "x"), "y-1": ("act", "1", "y"), "y-5": ("act", "5", "y")}
    assert not (repo / "outputs/results/ablations/y-5/act").exists()  # replaced, not fetched inside the old one


def test_dvc_queues_an_ablation_whose_keys_the_profile_leaves_at_their_defaults(repo: Path) -> None:
    (repo / PROFILE).write_text(yaml.safe_dump({"a": {"x": 1, "fail_once": False}}))  # no eval.ablation keys
    _sh(repo, "git", "commit", "-qam", "profile without the labels")
    cmd = ablations.queue_command(Ablation("a", "2", ("a.x=2",)))
    subprocess.run(cmd, cwd=repo, check=True, capture_output=True, text=True)
    assert "a-2" in _sh(repo, sys.executable, "-m", "dvc", "queue", "status")


def test_an_ablation_on_a_machine_without_the_cache_makes_again_what_it_lacks(repo: Path,
                                                                               monkeypatch: pytest.MonkeyPatch):
    """A new clone has the committed dvc.lock but neither DVC's cache nor the outputs: the ablation still runs,
    rebuilding the upstream output from its stage."""
    import shutil

    shutil.rmtree(repo / ".dvc" / "cache")
    shutil.rmtree(repo / "outputs")
    monkeypatch.setattr(ablations, "ABLATIONS", (Ablation("x", "2", ("a.x=2",)),))
    assert run_all([], PIPELINE, PROFILE, checked=False) == ["x-2"]
    assert (repo / "make.log").read_text().split() == ["2"]
    shown = json.loads(_sh(repo, sys.executable, "-m", "dvc", "exp", "show", "--json"))
    assert "x-2" in json.dumps(shown)
    assert _sh(repo, "git", "status", "--porcelain", str(PROFILE)) == ""


def test_restoring_the_base_keeps_an_output_whose_recorded_version_the_cache_lacks(repo: Path) -> None:
    out = repo / "outputs/results/a.txt"
    out.write_text("made again")  # an edited output: DVC's cache holds the recorded version
    ablations.restore_base(PIPELINE, PROFILE, ("eval@genima",))
    assert out.read_text() == "1"
    import shutil

    shutil.rmtree(repo / ".dvc" / "cache")
    out.write_text("made again on a new machine")  # the recorded version is nowhere: checkout would delete it
    ablations.restore_base(PIPELINE, PROFILE, ("eval@genima",))
    assert out.read_text() == "made again on a new machine"


def test_restoring_the_base_drops_links_an_ablation_left_in_its_outputs(repo: Path) -> None:
    """A tracker's ``latest-run`` link (wandb) inside an output, pointing at the ablation's run: DVC keeps no
    links, so the checkout removes the run and would leave the link dangling, which DVC cannot hash."""
    from genima.repro import plan

    out = repo / "outputs/results/eval/genima"
    (out / "run-ablation").mkdir()
    (out / "run-ablation" / "log.txt").write_text("the ablation's run")
    (out / "latest-run").symlink_to("run-ablation")
    ablations.restore_base(PIPELINE, PROFILE, ("eval@genima",))
    assert not (out / "latest-run").is_symlink() and not (out / "run-ablation").exists()
    assert json.loads((out / "metrics.json").read_text())["x"] == "1"
    assert plan(PIPELINE, ["eval@genima"]) == []  # DVC reads the restored outputs as the recorded base
