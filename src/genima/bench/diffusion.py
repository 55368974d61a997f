"""``genima bench diffusion``: one tiled four-view generation against four single-view generations, sampling
steps, and the tiny VAE decoder, on the real SD-Turbo architecture (ControlNet + UNet + VAE + text encoder
built from SD-Turbo's published config values with random weights: nothing is downloaded; the timing of a
network does not depend on its weights).

Everything runs through :class:`genima.diffusion.backends.controlnet_sd.ControlNetSDBackend` ``sample``, the
agent's own inference path (Euler Ancestral, guidance 0). Baselines in the same run: the tiled image at the
first step count (paper: 512 px tiled 0.2 s vs 4 x 256 px 0.56 s on an A100, 2.8x).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import torch

from genima.bench.common import best_of, print_table, save_results
from genima.bench.config import BenchConfig
from genima.diffusion.config import DiffusionConfig
from genima.log import get_logger

log = get_logger(__name__)

#: SD-Turbo = the SD 2.1 architecture (stabilityai/sd-turbo unet/config.json values).
SD_TURBO_UNET: dict[str, Any] = dict(
    sample_size=64, in_channels=4, out_channels=4, layers_per_block=2, block_out_channels=(320, 640, 1280, 1280),
    down_block_types=("CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "DownBlock2D"),
    up_block_types=("UpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D"),
    attention_head_dim=(5, 10, 20, 20), cross_attention_dim=1024, use_linear_projection=True, norm_num_groups=32)
#: The SD VAE (vae/config.json): 4 blocks, 4 latent channels, factor 8.
SD_VAE: dict[str, Any] = dict(
    in_channels=3, out_channels=3, latent_channels=4, block_out_channels=(128, 256, 512, 512), layers_per_block=2,
    down_block_types=("DownEncoderBlock2D",) * 4, up_block_types=("UpDecoderBlock2D",) * 4, sample_size=512,
    scaling_factor=0.18215)
#: OpenCLIP ViT-H/14 text tower as SD 2.x uses it (23 layers: the penultimate layer's output).
OPENCLIP_H_TEXT: dict[str, Any] = dict(
    vocab_size=49408, hidden_size=1024, intermediate_size=4096, num_hidden_layers=23, num_attention_heads=16,
    max_position_embeddings=77, hidden_act="gelu", bos_token_id=512, eos_token_id=513, pad_token_id=513)


def build_sd_turbo(device: torch.device, dtype: torch.dtype):
    """A ControlNet backend with the real SD-Turbo architecture and random weights."""
    from diffusers import AutoencoderKL, ControlNetModel, StableDiffusionPipeline, UNet2DConditionModel
    from transformers import CLIPTextConfig, CLIPTextModel

    from genima.diffusion.backends.controlnet_sd import ControlNetSDBackend
    from genima.diffusion.tiny import _turbo_scheduler, build_tokenizer

    torch.manual_seed(0)
    unet = UNet2DConditionModel(**SD_TURBO_UNET)
    base = StableDiffusionPipeline(vae=AutoencoderKL(**SD_VAE), text_encoder=CLIPTextModel(CLIPTextConfig(
        **OPENCLIP_H_TEXT)), tokenizer=build_tokenizer(Path(tempfile.mkdtemp(prefix="genima-bench-tok-"))),
        unet=unet, scheduler=_turbo_scheduler(), safety_checker=None, feature_extractor=None,
        requires_safety_checker=False)
    controlnet = ControlNetModel.from_unet(unet)
    pipe = ControlNetSDBackend.controlnet_pipeline(base, controlnet)
    backend = ControlNetSDBackend(pipe, "random SD-Turbo architecture", controlnet, DiffusionConfig(backend="sd-turbo"))
    return backend.to(device, dtype).eval()


def _tiny_vae(backend: Any, device: torch.device, dtype: torch.dtype) -> None:
    from diffusers import AutoencoderTiny

    torch.manual_seed(0)
    backend.decoder = AutoencoderTiny().to(device, dtype).eval()  # the TAESD architecture (default config)


def run(cfg: BenchConfig) -> int:
    device = torch.device("cuda" if cfg.diffusion_device == "auto" and torch.cuda.is_available()
                          else ("cpu" if cfg.diffusion_device == "auto" else cfg.diffusion_device))
    dtype = {"float32": torch.float32, "bfloat16": torch.bfloat16, "float16": torch.float16}[cfg.diffusion_dtype]
    log.info(f"bench diffusion: building the SD-Turbo architecture (random weights) on {device} {dtype}")
    backend = build_sd_turbo(device, dtype)
    size, view = cfg.diffusion_tiled_size, cfg.diffusion_tiled_size // 2
    prompt = ["tiled views of a robot arm, open drawer: open the drawer"]
    tiled = torch.rand(1, 3, size, size, device=device, dtype=dtype) * 2 - 1
    views = [torch.rand(1, 3, view, view, device=device, dtype=dtype) * 2 - 1 for _ in range(4)]

    def tiled_call(steps: int):
        return lambda: backend.sample(tiled, prompt, steps, torch.Generator(device).manual_seed(0))

    def four_calls(steps: int):
        return lambda: [backend.sample(v, prompt, steps, torch.Generator(device).manual_seed(0)) for v in views]

    def sync(fn):
        def timed():
            fn()
            if device.type == "cuda":
                torch.cuda.synchronize()
        return timed

    reps = cfg.diffusion_repeats
    s0 = cfg.diffusion_steps[0]
    results: dict[str, float] = {}

    def measure(name: str, fn) -> None:
        results[name] = best_of(sync(fn), reps)
        log.info(f"bench diffusion: {name}: {results[name]:.3f} s")

    with torch.inference_mode():
        backend.sample(views[0], prompt, 1, torch.Generator(device).manual_seed(0))  # warm-up
        for steps in cfg.diffusion_steps:
            measure(f"tiled_{size}_steps{steps}", tiled_call(steps))
        measure(f"four_{view}_steps{s0}", four_calls(s0))
        _tiny_vae(backend, device, dtype)
        measure(f"tiled_{size}_steps{s0}_tiny_vae", tiled_call(s0))
        measure(f"four_{view}_steps{s0}_tiny_vae", four_calls(s0))
        if cfg.diffusion_compile:
            backend.compile()
            backend.sample(tiled, prompt, s0, torch.Generator(device).manual_seed(0))  # compile
            measure(f"tiled_{size}_steps{s0}_tiny_vae_compiled", tiled_call(s0))

    base = results[f"tiled_{size}_steps{s0}"]
    rows = [(name, f"{t:.3f}", f"{t / base:.2f}", f"{1 / t:.2f}") for name, t in results.items()]
    print_table(f"diffusion: SD-Turbo ControlNet architecture, {device} {cfg.diffusion_dtype}, best of {reps}",
                rows, ("variant", "seconds", f"x tiled {size} @ {s0} step", "Hz"))
    ratios = {
        "four_views_vs_tiled": results[f"four_{view}_steps{s0}"] / base,
        **{f"steps{s}_vs_steps{s0}": results[f"tiled_{size}_steps{s}"] / base for s in cfg.diffusion_steps},
        "full_vae_vs_tiny_vae_tiled": base / results[f"tiled_{size}_steps{s0}_tiny_vae"],
    }
    path = save_results(cfg.out_dir, "diffusion", {"device": str(device), "dtype": cfg.diffusion_dtype,
                                                   "seconds": results, "ratios": ratios,
                                                   "config": {"steps": cfg.diffusion_steps, "tiled_size": size,
                                                              "repeats": reps}})
    log.info(f"bench diffusion: ratios {ratios} -> {path}")
    return 0
