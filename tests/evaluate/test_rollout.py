"""`genima eval` end to end with the scripted expert; resume; refusals before any episode runs."""

from __future__ import annotations

import json

import imageio.v2 as imageio
import pytest

import genima.evaluate.rollout
from genima.evaluate.checkpoints import MissingCheckpoint
from genima.evaluate.config import EvalConfig
from genima.evaluate.rollout import _identity
from genima.evaluate.rollout import run as evaluate
from genima.identity import StaleOutputs
from genima.sim.config import SimConfig


def _cfg(out, **kw):
    base = dict(agent="expert", tasks=["open_drawer"], episodes=1, workers=0, out_dir=str(out), train_demos="",
                videos=1, sim=SimConfig(image_size=32))
    return EvalConfig(**{**base, **kw})


@pytest.mark.slow
def test_expert_episode_video_eval_info_and_resume(tmp_path, monkeypatch):
    out = tmp_path / "eval"
    assert evaluate(_cfg(out)) == 0
    rec = json.loads((out / "episodes" / "open_drawer" / "0000.json").read_text())
    assert rec["success"] and rec["reason"] == "success", rec.get("error")
    assert rec["seed"] == 1_000_000 and 0 < rec["steps"] < 200 and rec["queries"] >= rec["steps"] / 20
    assert {"sim", "obs_render", "expert", "total"} <= set(rec["time_s"])
    reader = imageio.get_reader(out / rec["video"])
    frames = [f for f in reader]
    reader.close()
    assert len(frames) >= rec["steps"] + 1 and frames[0].shape[-1] == 3
    info = json.loads((out / "eval_info.json").read_text())
    numbers = json.loads((out / "metrics.json").read_text())  # what `dvc exp show` lists
    assert numbers["success"] == round(info["mean_success_rate"], 4) and numbers["episodes"] == info["episodes"]
    assert info["tasks"]["open_drawer"]["success_rate"] == 1.0 and info["mean_success_rate"] == 1.0
    assert info["tasks"]["open_drawer"]["ci95"][0] < 1.0 and info["config"]["agent"] == "expert"
    assert info["episodes_run_last"] == 1 and info["videos"] == [rec["video"]]

    # Resume: one more episode runs, the recorded one is kept as it is.
    before = (out / "episodes" / "open_drawer" / "0000.json").stat().st_mtime_ns
    assert evaluate(_cfg(out, episodes=2, videos=0)) == 0
    info = json.loads((out / "eval_info.json").read_text())
    assert info["episodes_run_last"] == 1 and info["tasks"]["open_drawer"]["episodes"] == 2
    assert (out / "episodes" / "open_drawer" / "0000.json").stat().st_mtime_ns == before

    # Results of another setting never mix with these.
    with pytest.raises(StaleOutputs, match="execution_horizon"):
        evaluate(_cfg(out, execution_horizon=5))
    # Inference-time choices of the agent count too, either way round.
    with pytest.raises(StaleOutputs, match="temporal_ensemble"):
        evaluate(_cfg(out, temporal_ensemble=True))
    ensembled = tmp_path / "ensembled"
    assert evaluate(_cfg(ensembled, temporal_ensemble=True, videos=0)) == 0
    with pytest.raises(StaleOutputs, match="temporal_ensemble"):
        evaluate(_cfg(ensembled, videos=0))
    assert "temporal_ensemble" not in _identity(_cfg(out), [])
    # Results of other evaluation code never mix with these either.
    with monkeypatch.context() as patched:
        patched.setattr(genima.evaluate.rollout, "code_identity", lambda command: "another-version")
        with pytest.raises(StaleOutputs, match=r"code was '[0-9a-f]{16}', now 'another-version'"):
            evaluate(_cfg(out, episodes=2, videos=0))
    # ... unless a pipeline asks for stale results to be replaced (`--on-stale replace`).
    monkeypatch.setenv("GENIMA_ON_STALE", "replace")
    assert evaluate(_cfg(out, execution_horizon=5, videos=0)) == 0
    info = json.loads((out / "eval_info.json").read_text())
    assert info["episodes_run_last"] == 1 and info["tasks"]["open_drawer"]["episodes"] == 1
    assert json.loads((out / "run.json").read_text())["execution_horizon"] == 5


def test_missing_checkpoint_is_refused_before_any_episode(tmp_path):
    out = tmp_path / "eval"
    missing = tmp_path / "no_such_controller"
    with pytest.raises(MissingCheckpoint, match=str(missing)):
        evaluate(_cfg(out, agent="oracle", controller_checkpoint=str(missing)))
    assert not (out / "episodes").exists()


def test_results_belong_to_the_weights_not_to_their_path(tmp_path):
    from genima.control.policy import CONFIG_FILE, WEIGHTS_FILE
    from genima.evaluate.checkpoints import CheckpointSet

    folder = tmp_path / "ckpt" / "step-000001"
    folder.mkdir(parents=True)
    (folder / CONFIG_FILE).write_text("{}")
    (folder / WEIGHTS_FILE).write_bytes(b"weights one")
    first = CheckpointSet("", controller=str(folder)).identity()
    moved = tmp_path / "elsewhere" / "step-000001"
    moved.parent.mkdir()
    folder.rename(moved)
    assert CheckpointSet("", controller=str(moved)).identity() == first  # a move is the same run
    (moved / WEIGHTS_FILE).write_bytes(b"weights two")  # new weights at the same path are not
    assert CheckpointSet("", controller=str(moved)).identity() != first


def test_an_evaluation_in_which_every_episode_errors_fails(tmp_path, monkeypatch):
    from genima.errors import GenimaError
    from genima.evaluate import episode

    def broken(*args, **kwargs):
        raise RuntimeError("the simulator broke")

    monkeypatch.setattr(episode, "run_episode", broken)
    with pytest.raises(GenimaError, match=r"every one of the 2 episodes ended in an error.*the simulator broke"):
        evaluate(_cfg(tmp_path / "out", episodes=2, videos=0))
    assert (tmp_path / "out" / "eval_info.json").is_file()  # the records are kept, for a look


def test_an_empty_task_list_is_refused_by_name(tmp_path, capsys):
    from genima.cli import main

    assert main(["eval", "agent=expert", "tasks=[]", f"out_dir={tmp_path / 'e'}"]) == 2
    assert "config key 'eval.tasks' is empty" in capsys.readouterr().err


def test_two_shards_into_one_folder_then_the_summary(tmp_path):
    out = tmp_path / "out"
    for i in range(2):
        assert evaluate(_cfg(out, episodes=3, videos=0, shard=f"{i}/2")) == 0
    records = sorted(p.name for p in (out / "episodes" / "open_drawer").iterdir())
    assert records == ["0000.json", "0001.json", "0002.json"]  # shard 0: 0 and 2, shard 1: 1
    assert evaluate(_cfg(out, episodes=3, videos=0)) == 0  # runs nothing, writes the whole summary
    info = json.loads((out / "eval_info.json").read_text())
    assert info["episodes_run_last"] == 0 and info["tasks"]["open_drawer"]["episodes"] == 3
