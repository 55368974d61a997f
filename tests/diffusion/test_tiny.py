"""Offline tiny base models load with the real diffusers pipeline classes; the tokenizer is CLIP's BPE."""

from __future__ import annotations

from pathlib import Path

import pytest
from diffusers import (
    AutoencoderTiny,
    StableDiffusionInstructPix2PixPipeline,
    StableDiffusionPipeline,
    StableDiffusionXLPipeline,
)

from genima.diffusion.tiny import build_tiny, build_tokenizer


@pytest.mark.parametrize("backend,cls", [("sd-turbo", StableDiffusionPipeline),
                                         ("sdxl-turbo", StableDiffusionXLPipeline),
                                         ("instruct-pix2pix", StableDiffusionInstructPix2PixPipeline)])
def test_tiny_folders_load_as_their_pipelines(backend, cls, tiny_models: Path) -> None:
    pipe = cls.from_pretrained(tiny_models / backend)
    assert pipe.vae.config.latent_channels == 4
    assert 2 ** (len(pipe.vae.config.block_out_channels) - 1) == 8  # SD's VAE factor
    assert pipe.unet.config.in_channels == (8 if backend == "instruct-pix2pix" else 4)
    assert pipe.scheduler.config.timestep_spacing == "trailing"  # SD-Turbo's scheduler settings


def test_tiny_taesd_and_rebuild_is_a_no_op(tiny_models: Path) -> None:
    vae = AutoencoderTiny.from_pretrained(tiny_models / "taesd")
    assert vae.config.latent_channels == 4
    stamp = (tiny_models / "taesd" / "config.json").stat().st_mtime_ns
    build_tiny("taesd", tiny_models / "taesd")
    assert (tiny_models / "taesd" / "config.json").stat().st_mtime_ns == stamp


def test_offline_tokenizer_round_trips_text(tmp_path: Path) -> None:
    tok = build_tokenizer(tmp_path)
    ids = tok("Open the drawer!").input_ids
    assert ids[0] == tok.bos_token_id and ids[-1] == tok.eos_token_id
    assert tok.decode(ids, skip_special_tokens=True).replace(" ", "") == "openthedrawer!"
    assert len(tok("x", padding="max_length", max_length=77).input_ids) == 77
