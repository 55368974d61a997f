"""Config loading: typos and wrong types refused with the full key path, profiles and overrides merge."""

from __future__ import annotations

from pathlib import Path

import pytest

from genima.cli import main
from genima.config import ConfigError, save_resolved_config
from genima.sections import load_config


def test_defaults_are_the_tiny_profile() -> None:
    cfg = load_config("render")
    assert cfg.K == 20 and cfg.view_size == 64


def test_override_is_relative_to_the_section() -> None:
    cfg = load_config("train_controller", overrides=["controller.backend=diffusion-policy", "trainer.max_steps=7"])
    assert cfg.controller.backend == "diffusion-policy" and cfg.trainer.max_steps == 7


def test_unknown_key_names_full_path() -> None:
    with pytest.raises(ConfigError, match=r"unknown config key 'train_controller\.trainer\.max_stepz'"):
        load_config("train_controller", overrides=["trainer.max_stepz=3"])


def test_wrong_type_names_full_path() -> None:
    with pytest.raises(ConfigError, match=r"'render\.K'.*could not be converted"):
        load_config("render", overrides=["K=twenty"])


def test_an_empty_value_for_a_string_key_says_how_to_write_an_empty_string() -> None:
    with pytest.raises(ConfigError, match=r"'eval.label'.*empty value means null.*key=\"''\""):
        load_config("eval", [], ["label="])
    assert load_config("eval", [], ["label=''"]).label == ""


def test_value_outside_choices_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"'train_diffusion\.diffusion\.backend' = 'sd-trubo' is not one of"):
        load_config("train_diffusion", overrides=["diffusion.backend=sd-trubo"])


def test_bound_is_checked() -> None:
    with pytest.raises(ConfigError, match=r"'render\.K' = 0 must be ge 1"):
        load_config("render", overrides=["K=0"])


def test_typo_in_yaml_file_names_file_and_key(tmp_path: Path) -> None:
    f = tmp_path / "profile.yaml"
    f.write_text("render:\n  view_sise: 128\n")
    with pytest.raises(ConfigError, match=r"profile\.yaml: unknown config key 'render\.view_sise'"):
        load_config("render", [f])


def test_files_merge_in_order_then_overrides(tmp_path: Path) -> None:
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("render:\n  K: 10\n  view_size: 32\n")
    b.write_text("render:\n  K: 30\n")
    cfg = load_config("render", [a, b], ["seed=4"])
    assert (cfg.K, cfg.view_size, cfg.seed) == (30, 32, 4)


def test_profiles_load() -> None:
    root = Path(__file__).resolve().parents[1] / "configs"
    for profile in ("tiny.yaml", "paper.yaml"):
        for section in ("collect", "collect_val", "render", "render_val", "train_diffusion", "train_controller",
                        "eval", "eval_targets", "report"):
            load_config(section, [root / profile])
    assert load_config("render", [root / "paper.yaml"]).view_size == 256
    assert load_config("render", [root / "tiny.yaml"]).view_size == 64
    # the paper merged over the tiny profile undoes the tiny profile's deviations
    merged = load_config("train_controller", [root / "tiny.yaml", root / "paper.yaml"]).controller
    assert merged.views == ["wrist", "front", "right_shoulder", "left_shoulder"] and not merged.act.keypoint_tokens
    assert load_config("train_controller", [root / "tiny.yaml"]).controller.views == ["front", "right_shoulder",
                                                                                       "left_shoulder"]


def test_saved_config_reloads_identically(tmp_path: Path) -> None:
    cfg = load_config("render", overrides=["K=12"])
    path = save_resolved_config(cfg, tmp_path)
    assert load_config("render", [_wrap(path, "render", tmp_path)]) == cfg


def _wrap(path: Path, section: str, tmp: Path) -> Path:
    out = tmp / "wrapped.yaml"
    out.write_text(f"{section}:\n" + "".join(f"  {line}\n" for line in path.read_text().splitlines()))
    return out


def test_cli_exits_2_and_names_key(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", "render", "Kk=3"]) == 2
    assert "render.Kk" in capsys.readouterr().err


def test_cli_config_show_prints_resolved(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", "train", "controller", "trainer.max_steps=9"]) == 0
    assert "max_steps: 9" in capsys.readouterr().out


def test_annotated_yaml_is_the_resolved_yaml_with_comments() -> None:
    import yaml

    from genima.config import annotated_yaml, resolved_yaml

    cfg = load_config("collect")
    text = annotated_yaml(cfg)
    assert yaml.safe_load(text) == yaml.safe_load(resolved_yaml(cfg))  # the comments change nothing
    assert "compression_level: 9" in text and ">= 1, <= 22" in text
