"""``genima bench pixel``: the pixel backend's tiled generation alone, the drawing of one Genima query.

Each profile's pixel model is built with random weights (a network's timing does not depend on its weights) at
the profile's tiled size, and one observation is drawn with the profile's sampling steps through
:meth:`genima.diffusion.backends.pixel.PixelBackend.sample`, the agent's own path. Variants of that path, each a
ratio against today's (eager, fp32, contiguous) in the same run: ``channels_last`` memory format,
``torch.compile`` of the UNet, both, and both with inductor's freezing (weights folded in as constants and
prepacked for oneDNN, inference only). Beside each timing is the largest difference of its drawing from the
eager one in uint8 levels: only a variant that draws the same image is a candidate for the agent's default.
And its start-up, the first two drawings (compilation happens there), with the queries it takes to earn that
back against eager: a variant pays its start-up in every process that loads a model, so it only wins a
process that draws more than that many times.
"""

from __future__ import annotations

import copy
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

from genima.bench.common import print_table, profile_path, profile_section, save_results
from genima.bench.config import BenchConfig
from genima.config import ConfigError
from genima.diffusion.backends import build_backend
from genima.diffusion.config import TrainDiffusionConfig, resolve_defaults
from genima.log import get_logger
from genima.targets.config import RenderConfig

log = get_logger(__name__)

#: Today's path first: the baseline of every ratio.
VARIANTS = ("eager", "channels_last", "compile", "compile_channels_last", "compile_frozen_channels_last")


def profile_backend(profile: str | Path) -> tuple[Any, int, int]:
    """(a random-weight pixel backend, the tiled image size, the sampling steps) of a profile's
    ``train_diffusion`` and ``render`` sections."""
    path = profile_path(profile)
    cfg = resolve_defaults(profile_section(TrainDiffusionConfig, path, "train_diffusion"))
    render = profile_section(RenderConfig, path, "render")
    if cfg.diffusion.backend != "pixel":
        raise ConfigError(f"{path}: train_diffusion.diffusion.backend is '{cfg.diffusion.backend}', "
                          "`genima bench pixel` times the pixel backend")
    size = 2 * render.view_size if render.tiled else render.view_size
    with tempfile.TemporaryDirectory() as work:
        backend = build_backend(cfg.diffusion, size, ["a prompt"], Path(work))
    return backend.eval(), size, int(cfg.diffusion.steps)


def variant(backend: Any, name: str) -> Any:
    """A copy of ``backend`` prepared as variant ``name`` (:data:`VARIANTS`)."""
    if name not in VARIANTS:
        raise ConfigError(f"bench pixel: unknown variant '{name}'; known: {list(VARIANTS)}")
    out = copy.deepcopy(backend)
    if "channels_last" in name:
        out.channels_last()
    if name.startswith("compile"):
        out.compile(freezing="frozen" in name)
    return out


def draw(backend: Any, image: torch.Tensor, steps: int) -> torch.Tensor:
    with torch.inference_mode():
        return backend.sample(image, ["a prompt"], steps, torch.Generator().manual_seed(0))


def time_variants(backend: Any, size: int, steps: int, names: list[str], iters: int,
                  warmup: int = 2) -> dict[str, dict[str, float]]:
    """Per variant: best and median seconds of ``iters`` drawings after ``warmup`` (compilation happens there),
    the warm-up's seconds, and the largest difference from the first variant's drawing in uint8 levels."""
    image = torch.rand(1, 3, size, size, generator=torch.Generator().manual_seed(1)) * 2 - 1
    results: dict[str, dict[str, float]] = {}
    reference: torch.Tensor | None = None
    for name in names:
        t0 = time.perf_counter()
        timed = variant(backend, name)
        for _ in range(warmup):
            out = draw(timed, image, steps)
        startup = time.perf_counter() - t0
        seconds = []
        for _ in range(iters):
            t0 = time.perf_counter()
            out = draw(timed, image, steps)
            seconds.append(time.perf_counter() - t0)
        reference = out if reference is None else reference
        levels = float(((out - reference).abs().max() * 127.5).item())
        results[name] = {"best_s": min(seconds), "median_s": statistics.median(seconds), "max_diff_levels": levels,
                         "startup_s": startup}
        log.info(f"bench pixel: {name}: best {min(seconds) * 1e3:.1f} ms, median "
                 f"{statistics.median(seconds) * 1e3:.1f} ms, drawing differs by {levels:.2f} levels at most")
    return results


def break_even(r: dict[str, float], eager: dict[str, float]) -> float | None:
    """Drawings after which a variant's extra start-up is paid back by its faster median; None: never (it is
    not faster) or nothing to pay back (the baseline)."""
    saved = eager["median_s"] - r["median_s"]
    if r is eager or saved <= 0:
        return None
    return max(0.0, r["startup_s"] - eager["startup_s"]) / saved


def run(cfg: BenchConfig) -> int:
    torch.set_num_threads(cfg.pixel_threads)
    names = ["eager", *(n for n in cfg.pixel_variants if n != "eager")]  # the baseline first, once
    report: dict[str, Any] = {}
    rows = []
    for profile in cfg.pixel_profiles:
        backend, size, steps = profile_backend(profile)
        log.info(f"bench pixel: {profile}: {size}-px tiles, {steps} step(s), {cfg.pixel_threads} thread(s)")
        results = time_variants(backend, size, steps, names, cfg.pixel_iters)
        eager = results["eager"]
        for name, r in results.items():
            r["speedup_vs_eager"] = eager["median_s"] / r["median_s"]
            r["break_even_queries"] = break_even(r, eager)
            rows.append((str(profile), name, f"{r['best_s'] * 1e3:.1f}", f"{r['median_s'] * 1e3:.1f}",
                         f"{r['speedup_vs_eager']:.2f}", f"{r['max_diff_levels']:.2f}", f"{r['startup_s']:.1f}",
                         "-" if r["break_even_queries"] is None else f"{r['break_even_queries']:.0f}"))
        report[str(profile)] = {"tiled_size": size, "steps": steps, "variants": results}
    print_table(f"pixel backend, one tiled drawing, {cfg.pixel_threads} thread(s), {cfg.pixel_iters} timed each",
                rows, ("profile", "variant", "best ms", "median ms", "x eager (median)", "max diff (levels)",
                       "start-up s", "break-even queries"))
    path = save_results(cfg.out_dir, "pixel", {"threads": cfg.pixel_threads, "iters": cfg.pixel_iters,
                                               "profiles": report})
    log.info(f"bench pixel: -> {path}")
    return 0
