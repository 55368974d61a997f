"""``genima repro`` on a real DVC pipeline of shell stages in a fresh git repository."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from genima.repro import ReproConfig, ReproError, plan, run, run_stages

# A stage resumes like genima's: it skips work whose output exists. It records when it ran.
STEP = """
import json, pathlib, sys, time
out, seconds = pathlib.Path(sys.argv[1]), float(sys.argv[2])
if not out.exists():
    t0 = time.time()
    time.sleep(seconds)
    out.write_text(json.dumps([t0, time.time()] + [pathlib.Path(d).read_text() for d in sys.argv[3:]]))
"""
# two slow independent stages (a, b), one after both (c), one that fails after a (while b still runs)
PIPELINE = """
stages:
  a:
    cmd: {py} step.py a.json 1.5 src.txt
    deps: [src.txt]
    outs: [{{a.json: {{persist: true}}}}]
  b:
    cmd: {py} step.py b.json 3
    outs: [{{b.json: {{persist: true}}}}]
  c:
    cmd: {py} step.py c.json 0 a.json b.json && {py} -c "{exp}"
    deps: [a.json, b.json]
    outs: [{{c.json: {{persist: true}}}}]
  broken:
    cmd: {py} -c "raise SystemExit(3)"
    deps: [a.json]
    outs: [never.txt]
"""


def _ran(path: Path) -> tuple[float, float]:
    t0, t1, *_ = json.loads(path.read_text())
    return t0, t1


@pytest.fixture
def project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    def sh(*args: str) -> None:
        subprocess.run(args, cwd=tmp_path, check=True, capture_output=True)

    sh("git", "init", "-q")
    sh("git", "config", "user.email", "t@example.com")
    sh("git", "config", "user.name", "t")
    sh(sys.executable, "-m", "dvc", "init", "-q")
    exp = "import os; open('exp.txt', 'w').write(os.environ.get('DVC_EXP_NAME', ''))"
    (tmp_path / "dvc.yaml").write_text(PIPELINE.format(py=sys.executable, exp=exp))
    (tmp_path / "src.txt").write_text("one")
    (tmp_path / "step.py").write_text(STEP)
    sh("git", "add", "-A")
    sh("git", "commit", "-qm", "pipeline")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_plan_puts_dependencies_first_in_the_targets_order(project: Path) -> None:
    stages = plan(project / "dvc.yaml", ["c"])
    assert [s.name for s in stages] == ["a", "b", "c"]
    assert stages[2].needs == {"a", "b"} and not stages[0].needs and not stages[1].needs


def test_independent_stages_run_side_by_side_and_record_an_experiment(project: Path) -> None:
    run(ReproConfig(pipeline="dvc.yaml", targets=["c"], jobs=2, name="both", logs="logs"))
    (a0, a1), (b0, b1) = _ran(project / "a.json"), _ran(project / "b.json")
    assert a0 < b1 and b0 < a1, "a and b did not overlap with two jobs"
    assert json.loads((project / "c.json").read_text())[2:] == [(project / "a.json").read_text(),
                                                                (project / "b.json").read_text()]
    refs = subprocess.run(["git", "for-each-ref", "refs/exps"], capture_output=True, text=True, check=True).stdout
    assert refs.strip(), "no experiment recorded"
    assert (project / "exp.txt").read_text() == "both"  # the stages' trackers see the experiment's name
    assert plan(project / "dvc.yaml", ["c"]) == []  # everything up to date now
    (project / "src.txt").write_text("two")  # a's dependency changes: a and what follows it are stale, b is not
    assert [s.name for s in plan(project / "dvc.yaml", ["c"])] == ["a", "c"]


def test_without_a_name_the_stages_are_recorded_in_the_lock_and_no_experiment(project: Path) -> None:
    run(ReproConfig(pipeline="dvc.yaml", targets=["c"], jobs=2, logs="logs"))
    lock = (project / "dvc.lock").read_text()
    assert all(f"  {s}:" in lock for s in "abc"), lock
    refs = subprocess.run(["git", "for-each-ref", "refs/exps"], capture_output=True, text=True, check=True).stdout
    assert not refs.strip(), "an experiment was saved without a name"
    assert plan(project / "dvc.yaml", ["c"]) == []  # recorded: nothing is out of date


def test_one_job_runs_stages_one_after_another(project: Path) -> None:
    run_stages(plan(project / "dvc.yaml", ["a", "b"]), 1, project / "logs")
    (a0, a1), (b0, b1) = _ran(project / "a.json"), _ran(project / "b.json")
    assert a1 <= b0 or b1 <= a0


def test_a_failed_stage_is_named_and_what_runs_beside_it_finishes(project: Path) -> None:
    with pytest.raises(ReproError, match=r"stage broken failed \(exit 3\).*broken\.log"):
        run_stages(plan(project / "dvc.yaml", ["broken", "b", "c"]), 2, project / "logs")
    assert (project / "a.json").exists() and (project / "b.json").exists()  # b ran beside it and finished
    assert not (project / "c.json").exists()  # nothing starts after a failure


def test_an_unknown_stage_is_refused_before_anything_runs(project: Path) -> None:
    with pytest.raises(ReproError, match="no stage 'nope'"):
        run(ReproConfig(pipeline="dvc.yaml", targets=["a", "nope"]))
    assert not (project / "a.json").exists()


def test_worker_count_reaches_genima_commands_only() -> None:
    from genima.repro import _with_workers

    assert _with_workers("genima eval --config p.yaml", 1) == "genima eval --config p.yaml workers=1"
    assert _with_workers("genima collect --section collect_val", 2).endswith("workers=2")
    assert _with_workers("genima eval targets --config p.yaml", 1) == "genima eval targets --config p.yaml"
    assert _with_workers("genima eval actions checkpoint=c", 1) == "genima eval actions checkpoint=c"
    assert _with_workers("genima train controller", 1) == "genima train controller"


def test_every_command_with_a_workers_key_gets_the_worker_count() -> None:
    """A worker stage the regex misses keeps its profile's worker count beside another stage (oversubscribed)."""
    import dataclasses
    import typing

    from genima.cli import COMMANDS
    from genima.repro import _WORKER_COMMANDS
    from genima.sections import GenimaConfig

    sections = typing.get_type_hints(GenimaConfig)
    for cmd in COMMANDS:
        schema = sections.get(cmd.section or "")
        has_workers = dataclasses.is_dataclass(schema) and "workers" in {f.name for f in dataclasses.fields(schema)}
        text = "genima " + " ".join(cmd.words)
        assert bool(_WORKER_COMMANDS.match(text)) == has_workers, text


def test_stage_commands_find_this_environments_tools_without_activation(project: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    (project / "dvc.yaml").write_text("stages:\n  where:\n    cmd: python -c \"import sys; print(sys.prefix)\" > "
                                      "prefix.txt\n    outs: [prefix.txt]\n")
    monkeypatch.setenv("PATH", "/usr/bin:/bin")  # the environment not activated
    run_stages(plan(project / "dvc.yaml", ["where"]), 1, project / "logs")
    assert (project / "prefix.txt").read_text().strip() == sys.prefix


def test_stages_side_by_side_get_one_thread_each(project: Path) -> None:
    threads = "import os, sys, time; time.sleep(1); open(sys.argv[1], 'w').write(os.environ['OMP_NUM_THREADS'])"
    (project / "threads.py").write_text(threads)
    (project / "dvc.yaml").write_text("stages:\n" + "".join(
        f"  {n}:\n    cmd: {sys.executable} threads.py {n}.txt\n    outs: [{n}.txt]\n" for n in ("x", "y")))
    run_stages(plan(project / "dvc.yaml", ["x", "y"]), 2, project / "logs")
    assert (project / "x.txt").read_text() == (project / "y.txt").read_text() == "1"


# A worker command that resumes like genima's: its progress survives a restart (written atomically, as genima's
# workers write); it logs each start's workers.
WORKER = """
import pathlib, sys, time
from genima.fileio import write_text
out, seconds, workers = pathlib.Path(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
runs, progress = out.with_suffix(".runs"), out.with_suffix(".progress")
runs.write_text((runs.read_text() if runs.exists() else "") + workers + "\\n")
done = float(progress.read_text()) if progress.exists() else 0.0
while done < seconds:
    time.sleep(0.1)
    done += 0.1
    write_text(progress, str(done))  # a stop between truncate and write must not lose the progress
out.write_text("ok")
"""


def test_a_worker_stage_left_alone_is_restarted_on_every_core(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import re

    import genima.repro

    (project / "worker.py").write_text(WORKER)
    monkeypatch.setattr(genima.repro, "_WORKER_COMMANDS", re.compile(rf"^{re.escape(sys.executable)} worker\.py"))
    (project / "dvc.yaml").write_text(f"stages:\n  long:\n    cmd: {sys.executable} worker.py long.txt 4\n"
                                      f"    outs: [long.txt]\n  short:\n    cmd: {sys.executable} step.py s.json 0.5\n"
                                      "    outs: [s.json]\n")
    run_stages(plan(project / "dvc.yaml", ["long", "short"]), 2, project / "logs")
    assert (project / "long.runs").read_text().split() == ["workers=1", "workers=2"]  # beside short, then alone
    assert (project / "long.txt").read_text() == "ok"


def test_the_projects_plots_let_an_experiment_be_recorded_without_their_outputs(project: Path) -> None:
    """A fresh clone: ``dvc.lock`` records the directory holding a plot, but neither workspace nor cache has it."""
    import shutil

    import yaml

    root = Path(__file__).resolve().parents[1]
    plots = yaml.safe_load((root / "dvc.yaml").read_text())["plots"]
    pipeline = yaml.safe_load((project / "dvc.yaml").read_text())
    make = "import pathlib; p = pathlib.Path('outputs/report/plots'); p.mkdir(parents=True); " \
           "(p / 'success_by_task.json').write_text('[]')"
    pipeline["stages"]["report"] = {"cmd": f'{sys.executable} -c "{make}"', "outs": ["outputs/report"]}
    pipeline["plots"] = plots
    (project / "dvc.yaml").write_text(yaml.safe_dump(pipeline))
    subprocess.run([sys.executable, "-m", "dvc", "repro", "-q", "report"], check=True, capture_output=True)
    shutil.rmtree(project / "outputs")
    shutil.rmtree(project / ".dvc" / "cache")
    run(ReproConfig(pipeline="dvc.yaml", targets=["b"], jobs=1, name="fresh", logs="logs"))
    refs = subprocess.run(["git", "for-each-ref", "refs/exps"], capture_output=True, text=True, check=True).stdout
    assert refs.strip(), "no experiment recorded"
