"""The shared training loop: exact resume, atomic checkpoints, non-finite guard, metrics and tracking files."""

from __future__ import annotations

import json
import logging
import os
import pickle
from pathlib import Path

import lightning as L
import pytest
import torch
from torch.utils.data import TensorDataset

from genima.training import NonFiniteLossError, TrainerConfig, fit, guard_loss, list_checkpoints
from genima.training.checkpoint_files import last_checkpoint, unsafe_globals
from genima.training.checkpointing import AtomicCheckpointIO
from genima.training.config import TrackingConfig
from genima.training.sampling import Draw, StepSampler, draw_randomness


class TinyRegressor(L.LightningModule):
    """Dropout makes the run depend on the RNG state, so exact resume must restore it. ``noisy_validation``:
    validation draws random numbers too (as a Diffusion Policy loss does)."""

    def __init__(self, poison_after: int | None = None, noisy_validation: bool = False):
        super().__init__()
        self.net = torch.nn.Sequential(torch.nn.Linear(4, 16), torch.nn.Dropout(0.3), torch.nn.Linear(16, 1))
        self.poison_after = poison_after
        self.noisy_validation = noisy_validation

    def training_step(self, batch, batch_idx):
        x, y = batch
        loss = torch.nn.functional.mse_loss(self.net(x), y)
        if self.poison_after is not None and self.global_step >= self.poison_after:
            loss = loss * float("nan")
        self.log("train/loss", loss)
        return guard_loss(self, loss)

    def validation_step(self, batch, batch_idx):
        x, y = batch
        if self.noisy_validation:
            x = x + torch.randn_like(x)
        self.log("val/loss", torch.nn.functional.mse_loss(self.net(x), y))

    def configure_optimizers(self):
        return torch.optim.AdamW(self.parameters(), lr=1e-2)

    def save_artifacts(self, directory: Path) -> None:
        torch.save(self.net.state_dict(), directory / "net.pt")


def _data(n: int = 64) -> TensorDataset:
    g = torch.Generator().manual_seed(0)
    x = torch.randn(n, 4, generator=g)
    return TensorDataset(x, x.sum(1, keepdim=True))


def _cfg(max_steps: int, **kw) -> TrainerConfig:
    return TrainerConfig(accelerator="cpu", devices="1", max_steps=max_steps, batch_size=8, val_every_n_steps=5,
                         checkpoint_every_n_steps=5, keep_last_checkpoints=2, log_every_n_steps=1,
                         tracking=TrackingConfig(wandb="disabled", local="csv"), **kw)


def _weights(module: L.LightningModule) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def test_resume_is_bit_exact(tmp_path: Path) -> None:
    torch.manual_seed(1)
    straight = TinyRegressor()
    init = {k: v.clone() for k, v in straight.state_dict().items()}
    fit(straight, _data(), _data(16), _cfg(20), tmp_path / "straight", "test", {"a": 1})

    first = TinyRegressor()
    first.load_state_dict(init)
    fit(first, _data(), _data(16), _cfg(10), tmp_path / "resumed", "test", {"a": 1})
    second = TinyRegressor()  # fresh process state: a new module, weights come from last.ckpt
    result = fit(second, _data(), _data(16), _cfg(20), tmp_path / "resumed", "test", {"a": 1})

    assert result.global_step == 20
    for a, b in zip(_weights(straight), _weights(second), strict=True):
        assert torch.equal(a, b)


def test_outputs_checkpoints_and_artifacts(tmp_path: Path) -> None:
    result = fit(TinyRegressor(), _data(), _data(16), _cfg(12), tmp_path, "test", {"lr": 0.01})
    names = [p.name for p in list_checkpoints(tmp_path)]
    assert names == ["step-000010.ckpt", "step-000012.ckpt"]  # keep_last=2, final step always saved
    ck = tmp_path / "checkpoints"
    assert os.readlink(ck / "last.ckpt") == "step-000012.ckpt" and os.readlink(ck / "last") == "step-000012"
    assert (ck / "last" / "net.pt").is_file()  # links, not copies: the newest step is stored once
    assert (tmp_path / "checkpoints" / "step-000012" / "net.pt").is_file()
    assert not (tmp_path / "checkpoints" / "step-000005").exists()  # pruned with its checkpoint
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["step"] == 12 and "val/loss" in metrics
    assert (tmp_path / "config.yaml").read_text().strip() == "lr: 0.01"
    assert json.loads((tmp_path / "run_info.json").read_text())["stage"] == "test"
    assert (tmp_path / "logs" / "version_0" / "metrics.csv").is_file() and (tmp_path / "logs" / "metrics.csv").is_file()
    assert result.last_checkpoint == (ck / "step-000012.ckpt").resolve()


def test_crash_while_saving_keeps_previous_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "last.ckpt"
    io = AtomicCheckpointIO()
    io.save_checkpoint({"v": 1}, path)

    def exploding_save(obj, f, *a, **k):
        Path(f).write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", exploding_save)
    with pytest.raises(OSError):
        io.save_checkpoint({"v": 2}, path)
    monkeypatch.undo()
    assert torch.load(path)["v"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.ckpt"]


def test_nonfinite_losses_are_skipped_then_stop(tmp_path: Path) -> None:
    with pytest.raises(NonFiniteLossError, match="3 non-finite losses in a row"):
        fit(TinyRegressor(poison_after=4), _data(), None, _cfg(50, max_nonfinite_in_a_row=3), tmp_path, "t", {})


def test_each_stage_writes_its_own_wandb_run_without_the_deprecated_setting_warning(
        tmp_path: Path, capfd, monkeypatch: pytest.MonkeyPatch) -> None:
    import wandb

    monkeypatch.delenv("WANDB_SILENT", raising=False)
    monkeypatch.delenv("WANDB_QUIET", raising=False)
    cfg = _cfg(3)
    cfg.tracking = TrackingConfig(wandb="offline", local="csv", run_name="unit")
    for stage in ("first", "second"):  # two stages in one process, as in a sweep
        fit(TinyRegressor(), _data(), None, cfg, tmp_path / stage, stage, {"x": 1})
        assert wandb.run is None  # the stage's run is ended, not left for the next stage to log into
        runs = list((tmp_path / stage / "wandb").glob("offline-run-*"))
        assert len(runs) == 1, f"{stage}: {runs}"
    assert "anonymous setting" not in capfd.readouterr().err


def test_changed_config_starts_fresh_instead_of_resuming(tmp_path: Path) -> None:
    fit(TinyRegressor(), _data(), None, _cfg(4), tmp_path, "test", {"trainer": {"max_steps": 4}, "lr": 0.01})
    # training longer with the same settings resumes ...
    result = fit(TinyRegressor(), _data(), None, _cfg(6), tmp_path, "test", {"trainer": {"max_steps": 6}, "lr": 0.01})
    assert result.global_step == 6 and not list(tmp_path.glob("checkpoints.stale-*"))
    # ... a changed setting does not silently continue the old run
    result = fit(TinyRegressor(), _data(), None, _cfg(3), tmp_path, "test", {"trainer": {"max_steps": 3}, "lr": 0.1})
    assert result.global_step == 3
    assert (tmp_path / "checkpoints.stale-0" / "last.ckpt").is_file()


def test_other_training_code_starts_fresh_and_a_run_recorded_without_a_digest_resumes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import genima.training.loop
    import genima.training.tracking
    from genima.fileio import read_json, write_json
    from genima.identity import code_identity

    run_config = {"trainer": {"max_steps": 4}, "lr": 0.01}
    fit(TinyRegressor(), _data(), None, _cfg(4), tmp_path, "controller", run_config)
    info = read_json(tmp_path / "run_info.json")
    assert info["code"] == code_identity("train controller")
    del info["code"]  # a run recorded before code digests were: taken as this code's
    write_json(tmp_path / "run_info.json", info)
    result = fit(TinyRegressor(), _data(), None, _cfg(6), tmp_path, "controller", {**run_config, "trainer": {
        "max_steps": 6}})
    assert result.global_step == 6 and not list(tmp_path.glob("checkpoints.stale-*"))
    for module in (genima.training.loop, genima.training.tracking):  # the controller's code changes
        monkeypatch.setattr(module, "stage_code", lambda stage: "another-version")
    result = fit(TinyRegressor(), _data(), None, _cfg(3), tmp_path, "controller", {**run_config, "trainer": {
        "max_steps": 3}})
    assert result.global_step == 3 and (tmp_path / "checkpoints.stale-0" / "last.ckpt").is_file()
    assert read_json(tmp_path / "run_info.json")["code"] == "another-version"


def test_a_longer_run_resumes_under_a_constant_rate_and_starts_afresh_under_cosine_decay(tmp_path: Path) -> None:
    """Under cosine decay the rate at every step follows ``max_steps``: 6 steps are not 4 steps continued."""
    for schedule, resumed in (("constant", True), ("cosine", False)):
        out = tmp_path / schedule
        config = {"optim": {"lr_schedule": schedule}, "trainer": {"max_steps": 4}}
        fit(TinyRegressor(), _data(), None, _cfg(4), out, "test", config)
        result = fit(TinyRegressor(), _data(), None, _cfg(6), out, "test", {**config, "trainer": {"max_steps": 6}})
        assert result.global_step == 6
        assert bool(list(out.glob("checkpoints.stale-*"))) is not resumed, schedule


def test_resume_ignores_settings_that_do_not_change_what_is_learned() -> None:
    from genima.identity import changes
    from genima.training.loop import RESUMABLE_CHANGES

    saved = {"lr": 0.01, "trainer": {"max_steps": 4, "checkpoint_every_n_steps": 2}}
    # threads, save cadence and a longer run are resumable; a key the old config lacks counts only if learned
    current = {"lr": 0.01, "trainer": {"max_steps": 9, "checkpoint_every_n_steps": 5, "cpu_threads": 1}}
    assert changes(saved, current, RESUMABLE_CHANGES) == []
    assert changes(saved, {**current, "lr": 0.1}, RESUMABLE_CHANGES) == ["lr"]
    assert changes(saved, {**current, "out_dir": "moved/elsewhere"}, RESUMABLE_CHANGES) == []


def test_without_a_terminal_training_prints_progress_lines(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    import logging

    monkeypatch.delenv("GENIMA_PROGRESS", raising=False)
    monkeypatch.setenv("GENIMA_PROGRESS_INTERVAL", "0")  # a line after every step
    with caplog.at_level(logging.INFO, logger="genima.train"):
        fit(TinyRegressor(), _data(), None, _cfg(3), tmp_path, "tiny", {})
    lines = [r.getMessage() for r in caplog.records if r.name == "genima.train"]
    assert any(line.startswith("tiny: step 3/3, train/loss ") for line in lines), lines


def test_training_state_loads_with_weights_only_and_needs_no_allowlisted_type(tmp_path: Path) -> None:
    fit(TinyRegressor(), _data(), _data(16), _cfg(5), tmp_path, "test", {})
    ckpt = tmp_path / "checkpoints" / "step-000005.ckpt"
    assert unsafe_globals(ckpt) == []  # RNG states (numpy's too) are tensors and plain values
    state = torch.load(ckpt, weights_only=True)
    assert state["global_step"] == 5 and "RNGStateCallback" in state["callbacks"]


def test_a_pickled_training_state_is_refused_unless_trusted(tmp_path: Path) -> None:
    import numpy as np

    from genima.training.checkpoint_files import UntrustedCheckpointError

    def run(steps: int, trust: bool = False):
        cfg = _cfg(steps, trust_checkpoint=trust)
        return fit(TinyRegressor(), _data(), None, cfg, tmp_path, "test", {"trainer": {"trust_checkpoint": trust}})

    run(5)
    ckpt = tmp_path / "checkpoints" / "step-000005.ckpt"
    state = torch.load(ckpt, weights_only=True)
    state["callbacks"]["RNGStateCallback"]["numpy"] = np.random.get_state()  # what an older genima stored
    torch.save(state, ckpt)
    with pytest.raises(UntrustedCheckpointError, match=r"genima checkpoint convert .*trust_checkpoint=true"):
        run(8)
    result = run(8, trust=True)
    assert result.global_step == 8 and (tmp_path / "checkpoints" / "step-000005.ckpt").is_file()
    assert not list(tmp_path.glob("checkpoints.stale-*"))  # resumed: granting trust is not a changed experiment
    assert unsafe_globals(result.last_checkpoint) == []  # and the checkpoints written since are safe
    assert "trust_checkpoint" not in (tmp_path / "config.yaml").read_text()


def test_same_seed_builds_the_same_weights_when_fit_builds_the_module(tmp_path: Path) -> None:
    runs = [fit(TinyRegressor, _data(), None, _cfg(3), tmp_path / f"run{i}", "test", {}) for i in range(2)]
    a, b = (torch.load(r.last_checkpoint, weights_only=True)["state_dict"] for r in runs)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_validation_takes_nothing_from_the_training_randomness(tmp_path: Path) -> None:
    """Validation that draws random numbers, every 5 steps or never: the same training, step for step."""
    weights = []
    for name, val in (("with_val", _data(16)), ("without_val", None)):
        torch.manual_seed(1)
        module = TinyRegressor(noisy_validation=True)
        fit(module, _data(), val, _cfg(12), tmp_path / name, "test", {})
        weights.append(_weights(module))
    assert all(torch.equal(a, b) for a, b in zip(*weights, strict=True))


def test_a_corrupt_last_checkpoint_falls_back_to_the_newest_intact_step(tmp_path: Path, caplog) -> None:
    fit(TinyRegressor(), _data(), None, _cfg(10), tmp_path, "test", {})
    ck = tmp_path / "checkpoints"
    newest = ck / "step-000010.ckpt"
    newest.write_bytes(newest.read_bytes()[:1000])  # a save cut short by a full disk
    with caplog.at_level(logging.WARNING, logger="genima"):
        assert last_checkpoint(tmp_path) == (ck / "step-000005.ckpt").resolve()
    assert "step-000010.ckpt" in caplog.text and "newest intact" in caplog.text
    result = fit(TinyRegressor(), _data(), None, _cfg(12), tmp_path, "test", {})
    assert result.global_step == 12  # resumed from step 5, not from a broken file, not from scratch
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["step"] == 12
    (ck / "last.ckpt").unlink()
    os.symlink("step-000099.ckpt", ck / "last.ckpt")  # a link to nothing
    assert last_checkpoint(tmp_path) == (ck / "step-000012.ckpt").resolve()


def test_leftovers_of_a_killed_save_are_removed_on_the_next_run(tmp_path: Path) -> None:
    fit(TinyRegressor(), _data(), None, _cfg(5), tmp_path, "test", {})
    ck = tmp_path / "checkpoints"
    (ck / ".last.ckpt.tmp-123-abcd").write_bytes(b"partial")
    (ck / ".step-000010.tmp-123-efgh").mkdir()
    (ck / ".step-000010.tmp-123-efgh" / "net.pt").write_bytes(b"partial")
    (ck / "step-000010.ckpt").write_bytes(b"")  # renamed but never flushed before the machine went down
    assert last_checkpoint(tmp_path) == (ck / "step-000005.ckpt").resolve()
    fit(TinyRegressor(), _data(), None, _cfg(7), tmp_path, "test", {})
    assert sorted(p.name for p in ck.iterdir()) == ["last", "last.ckpt", "step-000005", "step-000005.ckpt",
                                                     "step-000007", "step-000007.ckpt"]


def test_each_draw_seeds_its_own_augmentation_and_leaves_the_global_rng_alone() -> None:
    sampler = StepSampler(10, seed=3, samples_per_step=4, start_step=lambda: 2)
    first = next(iter(sampler))
    assert isinstance(first, Draw) and first == StepSampler(10, 3, 4).index_at(8)
    assert pickle.loads(pickle.dumps(first)).seed == first.seed  # travels to loader workers
    torch.manual_seed(0)
    before = torch.get_rng_state()
    with draw_randomness(first) as index:
        a = torch.rand(3)
    assert index == int(first) and torch.equal(torch.get_rng_state(), before)
    with draw_randomness(Draw(int(first), first.seed)):
        assert torch.equal(torch.rand(3), a)


def test_cpu_time_per_checkpoint_adds_up_over_a_resume(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import itertools

    import genima.training.callbacks as callbacks

    clock = itertools.count(0.0, 0.5)  # CPU seconds of a process: 0.5 s more at each look
    monkeypatch.setattr(callbacks.time, "process_time", lambda: next(clock))
    fit(TinyRegressor(), _data(), _data(16), _cfg(10), tmp_path, "test", {"a": 1})
    first = json.loads((tmp_path / "cpu_time.json").read_text())
    assert list(first) == ["5", "10"] and 0 < first["5"] < first["10"]

    clock = itertools.count(1.0, 0.5)  # a new process: its own clock starts again
    fit(TinyRegressor(), _data(), _data(16), _cfg(20), tmp_path, "test", {"a": 1})
    steps = json.loads((tmp_path / "cpu_time.json").read_text())
    assert list(steps) == ["5", "10", "15", "20"] and steps["10"] == first["10"]
    assert first["10"] < steps["15"] < steps["20"], "the resumed sitting did not add to the first one's CPU time"
