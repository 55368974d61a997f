"""One out-dir identity check for every stage: what differs is named; the on-stale policy decides."""

from __future__ import annotations

from pathlib import Path

import pytest

from genima.identity import StaleOutputs, changes, check_same_run, describe, flatten


def test_changes_are_flattened_keys_except_free_ones_and_new_defaults() -> None:
    recorded = {"K": 20, "spheres": {"stripes": True, "radius": [1, 2]}, "workers": 2}
    assert flatten(recorded) == {"K": 20, "spheres.stripes": True, "spheres.radius": [1, 2], "workers": 2}
    assert changes(recorded, {**recorded, "workers": 4}, free=("workers",)) == []
    assert changes(recorded, {**recorded, "spheres": {"stripes": False, "radius": [1, 2]}}) == ["spheres.stripes"]
    # an option the recorded run did not have: unchanged at its default, a change otherwise
    assert changes(recorded, {**recorded, "seed": 0}, defaults={"seed": 0}) == []
    assert changes(recorded, {**recorded, "seed": 3}, defaults={"seed": 0}) == ["seed"]
    assert changes({**recorded, "gone": 1}, recorded) == ["gone"]  # both ways round
    assert describe(["K"], recorded, {**recorded, "K": 10}) == "K was 20, now 10"


def test_each_policy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    assert check_same_run(out, None, {"K": 1}, "things") is False  # nothing recorded: nothing to check
    assert check_same_run(out, {"K": 1}, {"K": 1}, "things") is True
    with pytest.raises(StaleOutputs, match=r"holds things of another run \(K was 1, now 2\)"):
        check_same_run(out, {"K": 1}, {"K": 2}, "things")
    assert (out / "a.txt").is_file()
    assert check_same_run(out, {"K": 1}, {"K": 2}, "things", policy="keep") is False
    assert not out.exists() and (tmp_path / "out.stale-0" / "a.txt").read_text() == "old"
    out.mkdir()
    monkeypatch.setenv("GENIMA_ON_STALE", "replace")
    assert check_same_run(out, {"K": 1}, {"K": 2}, "things") is False and not out.exists()
    monkeypatch.setenv("GENIMA_ON_STALE", "sometimes")
    with pytest.raises(StaleOutputs, match="GENIMA_ON_STALE='sometimes'"):
        check_same_run(tmp_path, {"K": 1}, {"K": 2}, "things")


def test_source_digest_follows_every_file_of_a_package_but_not_its_caches(tmp_path: Path,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from genima.identity import source_digest

    pkg = tmp_path / "digest_pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "model.xml").write_text("<mujoco/>")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = source_digest("digest_pkg")
    source_digest.cache_clear()
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "x.pyc").write_bytes(b"compiled")
    assert source_digest("digest_pkg") == first
    source_digest.cache_clear()
    (pkg / "sub" / "model.xml").write_text("<mujoco model='changed'/>")
    assert source_digest("digest_pkg") != first
    source_digest.cache_clear()
    with pytest.raises(ValueError, match="not a package"):
        source_digest("digest_pkg.nothing_here")


@pytest.mark.parametrize("pipeline", ["dvc.yaml", "pipelines/results/dvc.yaml"])
def test_every_resuming_stage_checks_the_code_its_dvc_stage_depends_on(pipeline: str) -> None:
    """A persistent output outlives a change of its stage's code deps under DVC; the command must see the change
    (it may check more code than DVC does: a stage DVC does not rerun is not affected)."""
    from dvc.repo import Repo

    from genima.identity import STAGE_CODE

    root = Path(__file__).resolve().parents[1]
    checked = 0
    for stage in Repo(str(root)).index.stages:
        if Path(stage.path) != root / pipeline or not any(out.persist for out in stage.outs):
            continue
        words = stage.cmd.split()
        assert words[0] == "genima", stage.addressing
        command = " ".join(w for w in words[1:3] if not w.startswith("-") and "=" not in w)
        assert command in STAGE_CODE, f"{stage.addressing}: `genima {command}` resumes without a code digest"
        code = {"genima." + Path(d.def_path).name for d in stage.deps if str(d.def_path).startswith("src/genima/")}
        assert code and code <= set(STAGE_CODE[command]), f"{stage.addressing}: {sorted(code)}"
        checked += 1
    assert checked >= 4
