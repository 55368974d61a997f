"""The CLI: help on every level, unknown commands refused."""

from __future__ import annotations

import subprocess
import sys

import pytest

from genima.cli import COMMANDS, main


def test_top_level_help_lists_commands(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for cmd in COMMANDS:
        assert " ".join(cmd.words) in out


@pytest.mark.parametrize("words", [c.words for c in COMMANDS])
def test_every_command_has_help(words: tuple[str, ...]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*words, "--help"])
    assert exc.value.code == 0


def test_every_handler_exists() -> None:
    import importlib

    for cmd in COMMANDS:
        module, _, func = cmd.target.partition(":")
        assert callable(getattr(importlib.import_module(module), func)), cmd.target


def test_group_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--help"]) == 0
    assert "bench store" in capsys.readouterr().out


def test_unknown_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["colect"]) == 2
    assert "unknown command 'colect'" in capsys.readouterr().err


def test_console_script_runs() -> None:
    proc = subprocess.run([sys.executable, "-m", "genima", "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip()


def test_command_help_shows_each_keys_help_and_allowed_values(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    lines = capsys.readouterr().out.splitlines()
    agent = next(line for line in lines if line.startswith("agent: genima"))
    assert "the agent evaluated" in agent and "one of: genima, oracle, expert" in agent
    image_size = next(line for line in lines if line.strip().startswith("image_size: 128"))
    assert "square camera images" in image_size and ">= 16" in image_size
    assert any(line.strip().startswith("perturb: []") and "any of: object_color" in line for line in lines)


def test_dashed_override_is_a_key_value_override(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", "train", "controller", "--trainer.max_steps=5", "--config=params.yaml",
                 "trainer.batch_size=3"]) == 0
    out = capsys.readouterr().out
    assert "max_steps: 5" in out and "batch_size: 3" in out


def test_unknown_option_gets_a_one_line_hint(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["collect", "--episodes_per_task", "3"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "episodes_per_task=VALUE" in err and "--help" in err


def test_cli_filters_library_noise_and_keeps_real_warnings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("WANDB_QUIET", raising=False)
    monkeypatch.delenv("WANDB_SILENT", raising=False)
    monkeypatch.delenv("PYTHONWARNINGS", raising=False)
    code = ("import logging, warnings, sys\n"
            "from genima.cli import main\n"
            "main(['--version'])\n"
            "from lightning.pytorch.utilities.rank_zero import rank_zero_info\n"
            "logging.basicConfig(level=logging.INFO)\n"
            "rank_zero_info('Tip: For seamless cloud logging, try installing [litlogger](https://pypi.org/project/"
            "litlogger/)')\n"
            "rank_zero_info('a real Lightning message')\n"
            "rank_zero_info('GPU available: False, used: False')\n"
            "rank_zero_info('TPU available: False, using: 0 TPU cores')\n"
            "rank_zero_info('GPU available: True (cuda), used: True')\n"
            "warnings.warn('`isinstance(treespec, LeafSpec)` is deprecated, use TreeSpec', FutureWarning)\n"
            "warnings.warn('an unrelated FutureWarning', FutureWarning)\n"
            "d = logging.getLogger('diffusers.models.modeling_utils')\n"
            "for _ in range(3): d.warning('There are modules in UNet that should be kept in float32: [x]')\n"
            "import os; print('WANDB_QUIET=' + os.environ.get('WANDB_QUIET', ''))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "litlogger" not in proc.stderr and "a real Lightning message" in proc.stderr
    assert "available: False" not in proc.stderr and "GPU available: True (cuda), used: True" in proc.stderr
    assert "LeafSpec" not in proc.stderr and "an unrelated FutureWarning" in proc.stderr
    assert proc.stderr.count("kept in float32") == 1
    assert "WANDB_QUIET=true" in proc.stdout


def test_worker_processes_inherit_the_warning_filters(monkeypatch: pytest.MonkeyPatch) -> None:
    from genima.log import filter_library_noise

    monkeypatch.setenv("PYTHONWARNINGS", "default")
    filter_library_noise()
    filter_library_noise()  # twice adds nothing
    code = ("import warnings\n"
            "warnings.warn('`isinstance(treespec, LeafSpec)` is deprecated, use TreeSpec', FutureWarning)\n"
            "warnings.warn('kept', UserWarning)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "LeafSpec" not in proc.stderr and "kept" in proc.stderr
    import os

    assert os.environ["PYTHONWARNINGS"].count("treespec") == 1 and os.environ["PYTHONWARNINGS"].startswith("default")
