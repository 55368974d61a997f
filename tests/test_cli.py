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
