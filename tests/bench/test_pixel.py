"""`genima bench pixel`: each variant of the pixel model's drawing timed against eager in one run, with how far
its drawing is from eager's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from genima.cli import main


def _profile(tmp_path: Path, backend: str = "pixel") -> Path:
    path = tmp_path / "profile.yaml"
    path.write_text(yaml.safe_dump({
        "render": {"view_size": 16, "tiled": True},
        "train_diffusion": {"diffusion": {"backend": backend, "pixel": {"channels": [32, 32], "unshuffle": 2}}}}))
    return path


def test_bench_pixel_times_each_variant_against_eager_and_checks_its_drawing(tmp_path: Path) -> None:
    profile = _profile(tmp_path)
    assert main(["bench", "pixel", f"out_dir={tmp_path}", f"pixel_profiles=[{profile}]", "pixel_iters=2",
                 "pixel_variants=[channels_last]"]) == 0
    out = json.loads((tmp_path / "bench_pixel.json").read_text())
    run = out["profiles"][str(profile)]
    assert run["tiled_size"] == 32 and run["steps"] == 1
    variants = run["variants"]
    assert list(variants) == ["eager", "channels_last"]  # eager, the baseline, always first
    assert variants["eager"]["speedup_vs_eager"] == 1.0 and variants["eager"]["max_diff_levels"] == 0.0
    r = variants["channels_last"]
    assert 0 < r["best_s"] <= r["median_s"] and r["speedup_vs_eager"] > 0
    assert r["max_diff_levels"] < 1.0  # the same drawing up to float rounding
    assert r["startup_s"] > 0 and variants["eager"]["break_even_queries"] is None


def test_break_even_counts_the_queries_that_pay_back_a_variants_start_up() -> None:
    from genima.bench.pixel import break_even

    eager = {"median_s": 0.030, "startup_s": 1.0}
    assert break_even({"median_s": 0.020, "startup_s": 31.0}, eager) == pytest.approx(3000)  # 30 s / 10 ms
    assert break_even({"median_s": 0.035, "startup_s": 31.0}, eager) is None  # slower: never
    assert break_even({"median_s": 0.020, "startup_s": 0.5}, eager) == 0.0  # nothing to pay back
    assert break_even(eager, eager) is None


def test_bench_pixel_refuses_a_profile_of_another_backend(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    profile = _profile(tmp_path, backend="sd-turbo")
    assert main(["bench", "pixel", f"out_dir={tmp_path}", f"pixel_profiles=[{profile}]"]) != 0
    err = capsys.readouterr().err
    assert "profile.yaml" in err and "pixel backend" in err
