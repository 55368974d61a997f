"""Offline ``tiny`` base models: the real diffusers architectures at toy sizes, random weights, saved as
diffusers folders, so tests, CI and the CPU quickstart exercise the same loading and training code as
``stabilityai/sd-turbo`` and friends (nothing can be downloaded here).

``build_tiny(backend, out_dir)`` writes a folder that ``<Pipeline>.from_pretrained`` loads like the hub model:
``sd-turbo`` -> a Stable Diffusion folder (UNet, VAE, CLIP text encoder + tokenizer, SD-Turbo's scheduler
settings), ``sdxl-turbo`` -> an SDXL folder (two text encoders, text-time conditioning), ``instruct-pix2pix``
-> an InstructPix2Pix folder (8 UNet input channels), ``taesd`` -> a TAESD-architecture ``AutoencoderTiny``.
The CLIP tokenizer is a byte-level BPE with no merges (every byte is a token), built from a vocabulary written
here, so no tokenizer file is downloaded either. Weights are seeded: the same call writes the same folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from genima.fileio import atomic_path

TINY_BACKENDS = ("sd-turbo", "sdxl-turbo", "instruct-pix2pix", "taesd")
_HIDDEN = 32


def _bytes_to_unicode() -> list[str]:
    """CLIP's reversible byte -> printable-unicode table (the BPE alphabet)."""
    bs = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + list(range(ord("®"), ord("ÿ") + 1))
    cs = bs[:]
    n = 0
    for b in range(256):
        if b not in bs:
            bs.append(b)
            cs.append(256 + n)
            n += 1
    return [chr(c) for c in cs]


def build_tokenizer(out_dir: Path):
    """A CLIPTokenizer with a 514-token byte vocabulary (bos 512, eos/pad 513), saved to ``out_dir``."""
    from transformers import CLIPTokenizer

    chars = _bytes_to_unicode()
    vocab = {c: i for i, c in enumerate(chars)}
    vocab.update({c + "</w>": len(chars) + i for i, c in enumerate(chars)})
    vocab["<|startoftext|>"] = len(vocab)
    vocab["<|endoftext|>"] = len(vocab)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "vocab.json").write_text(json.dumps(vocab))
    (out_dir / "merges.txt").write_text("#version: 0.2\n")
    tok = CLIPTokenizer(str(out_dir / "vocab.json"), str(out_dir / "merges.txt"), model_max_length=77)
    for f in ("vocab.json", "merges.txt"):
        (out_dir / f).unlink()
    return tok


def _text_encoder(projection: bool = False):
    from transformers import CLIPTextConfig, CLIPTextModel, CLIPTextModelWithProjection

    config = CLIPTextConfig(vocab_size=514, hidden_size=_HIDDEN, intermediate_size=64, num_hidden_layers=2,
                            num_attention_heads=4, max_position_embeddings=77, projection_dim=_HIDDEN,
                            bos_token_id=512, eos_token_id=513, pad_token_id=513)
    return CLIPTextModelWithProjection(config) if projection else CLIPTextModel(config)


def _vae():
    from diffusers import AutoencoderKL

    # Four blocks: the real SD downsampling factor of 8, so ControlNet's conditioning embedding fits as is.
    return AutoencoderKL(in_channels=3, out_channels=3, latent_channels=4, block_out_channels=(16, 16, 32, 32),
                         down_block_types=("DownEncoderBlock2D",) * 4, up_block_types=("UpDecoderBlock2D",) * 4,
                         layers_per_block=1, norm_num_groups=8, sample_size=64)


def _unet(in_channels: int = 4, xl: bool = False):
    from diffusers import UNet2DConditionModel

    extra = {}
    if xl:
        extra = {"addition_embed_type": "text_time", "addition_time_embed_dim": 8,
                 "projection_class_embeddings_input_dim": _HIDDEN + 6 * 8, "use_linear_projection": True}
    return UNet2DConditionModel(
        sample_size=8, in_channels=in_channels, out_channels=4, layers_per_block=1, block_out_channels=(32, 64),
        down_block_types=("CrossAttnDownBlock2D", "DownBlock2D"), up_block_types=("UpBlock2D", "CrossAttnUpBlock2D"),
        cross_attention_dim=2 * _HIDDEN if xl else _HIDDEN, attention_head_dim=8, norm_num_groups=16, **extra)


def _turbo_scheduler():
    from diffusers import EulerDiscreteScheduler

    # SD-Turbo's published scheduler settings (scheduler_config.json of stabilityai/sd-turbo).
    return EulerDiscreteScheduler(num_train_timesteps=1000, beta_start=0.00085, beta_end=0.012,
                                  beta_schedule="scaled_linear", prediction_type="epsilon",
                                  timestep_spacing="trailing", steps_offset=1)


def build_tiny_taesd():
    from diffusers import AutoencoderTiny

    return AutoencoderTiny(encoder_block_out_channels=(16, 16, 16, 16), decoder_block_out_channels=(16, 16, 16, 16),
                           num_encoder_blocks=(1, 1, 1, 1), num_decoder_blocks=(1, 1, 1, 1), latent_channels=4)


def build_tiny_pipeline(backend: str):
    """The tiny model of ``backend`` as an in-memory diffusers object (a pipeline, or AutoencoderTiny)."""
    from diffusers import StableDiffusionInstructPix2PixPipeline, StableDiffusionPipeline, StableDiffusionXLPipeline

    if backend not in TINY_BACKENDS:
        raise ValueError(f"no tiny model for '{backend}'; one of {TINY_BACKENDS}")
    torch.manual_seed(0)
    if backend == "taesd":
        return build_tiny_taesd()
    tok = build_tokenizer(Path(_tmpdir()))
    common = {"vae": _vae(), "text_encoder": _text_encoder(), "tokenizer": tok, "scheduler": _turbo_scheduler()}
    if backend == "sd-turbo":
        return StableDiffusionPipeline(unet=_unet(), safety_checker=None, feature_extractor=None,
                                       requires_safety_checker=False, **common)
    if backend == "instruct-pix2pix":
        return StableDiffusionInstructPix2PixPipeline(unet=_unet(in_channels=8), safety_checker=None,
                                                      feature_extractor=None, requires_safety_checker=False, **common)
    return StableDiffusionXLPipeline(unet=_unet(xl=True), text_encoder_2=_text_encoder(projection=True),
                                     tokenizer_2=tok, **common)


def _tmpdir() -> str:
    import tempfile

    return tempfile.mkdtemp(prefix="genima-tok-")


def build_tiny(backend: str, out_dir: str | Path) -> Path:
    """Write the tiny model of ``backend`` to ``out_dir`` (atomically; kept when it already exists)."""
    out = Path(out_dir)
    if (out / "model_index.json").is_file() or (out / "config.json").is_file():
        return out
    model = build_tiny_pipeline(backend)
    with atomic_path(out) as tmp:
        model.save_pretrained(tmp)
    return out
