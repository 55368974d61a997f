"""Language encoders: goal text -> one fixed embedding vector per goal.

Two encoders behind one interface (``encoder(texts) -> (B, dim)`` float32, frozen, no gradients):

* ``hashed`` — needs no download: feature hashing (Weinberger et al. 2009) of word unigrams, word bigrams and
  character trigrams into ``dim`` signed buckets, L2-normalised. Deterministic across processes and machines
  (SHA-1 buckets, not Python's salted ``hash``). Different goals get different, stable vectors; a trainable
  layer of the consumer (FiLM, language token) learns what they mean. Used by the tiny profile and the tests.
* ``clip`` — the text tower of CLIP (default ``openai/clip-vit-base-patch32``, as MT-ACT and the official
  Genima controller) through transformers ``from_pretrained``; the pooled, projected text embedding.

Embeddings are computed per distinct goal and cached: datasets hold a handful of goals, and inference sees
the same goal at every step of an episode.
"""

from __future__ import annotations

import hashlib
import itertools
import re
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from genima.errors import GenimaError

_WORD = re.compile(r"[a-z0-9]+")


class LanguageEncoderError(GenimaError):
    pass


class LanguageEncoder(nn.Module):
    """Base class: frozen text -> vector, cached per string."""

    #: a short name stored in checkpoints
    kind: str = ""

    def __init__(self, dim: int):
        super().__init__()
        self.dim = int(dim)
        self._cache: dict[str, np.ndarray] = {}

    def _encode(self, texts: list[str]) -> np.ndarray:
        raise NotImplementedError

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        """(B, dim) float32 numpy embeddings of ``texts``."""
        if isinstance(texts, str):
            raise TypeError("encode() takes a sequence of strings; wrap a single goal in a list")
        missing = sorted({t for t in texts if t not in self._cache})
        if missing:
            for text, emb in zip(missing, self._encode(missing), strict=True):
                self._cache[text] = emb.astype(np.float32)
        if not texts:
            return np.zeros((0, self.dim), np.float32)
        return np.stack([self._cache[t] for t in texts])

    @torch.no_grad()
    def forward(self, texts: Sequence[str]) -> torch.Tensor:
        return torch.from_numpy(self.encode(texts))


class HashedTextEncoder(LanguageEncoder):
    """Feature-hashed bag of word uni/bigrams and character trigrams; no parameters, no download."""

    kind = "hashed"

    def _features(self, text: str) -> list[str]:
        words = _WORD.findall(text.lower())
        feats = [f"w:{w}" for w in words] + [f"b:{a}_{b}" for a, b in itertools.pairwise(words)]
        for w in words:
            padded = f"<{w}>"
            feats += [f"c:{padded[i:i + 3]}" for i in range(len(padded) - 2)]
        return feats

    def _encode(self, texts: list[str]) -> np.ndarray:
        out = np.zeros((len(texts), self.dim), np.float64)
        for row, text in enumerate(texts):
            for feat in self._features(text):
                h = int.from_bytes(hashlib.sha1(feat.encode()).digest()[:8], "little")
                out[row, h % self.dim] += 1.0 if (h >> 63) & 1 else -1.0
            norm = np.linalg.norm(out[row])
            if norm > 0:
                out[row] /= norm
        return out


class ClipTextEncoder(LanguageEncoder):
    """CLIP text tower (transformers), frozen; the projected pooled embedding (``text_embeds``)."""

    kind = "clip"

    def __init__(self, name_or_path: str = "openai/clip-vit-base-patch32"):
        from transformers import AutoTokenizer, CLIPTextModelWithProjection

        try:
            tokenizer = AutoTokenizer.from_pretrained(name_or_path)
            model = CLIPTextModelWithProjection.from_pretrained(name_or_path)
        except OSError as exc:
            raise LanguageEncoderError(
                f"language encoder 'clip': cannot load '{name_or_path}' ({str(exc).splitlines()[0]}); download it "
                "once with `huggingface-cli download openai/clip-vit-base-patch32` (or point "
                "controller.language.clip_model to a local folder), or use controller.language.encoder=hashed"
            ) from None
        super().__init__(model.config.projection_dim)
        self.name_or_path = name_or_path
        self.tokenizer = tokenizer
        self.model = model.eval().requires_grad_(False)

    @torch.no_grad()
    def _encode(self, texts: list[str]) -> np.ndarray:
        tokens = self.tokenizer(texts, padding=True, truncation=True, return_tensors="pt")
        device = next(self.model.parameters()).device
        out = self.model(**{k: v.to(device) for k, v in tokens.items()})
        return out.text_embeds.float().cpu().numpy()


def build_language_encoder(encoder: str, dim: int = 256,
                           clip_model: str = "openai/clip-vit-base-patch32") -> LanguageEncoder:
    """``encoder`` is ``"hashed"`` (offline, ``dim`` buckets) or ``"clip"`` (``clip_model`` weights)."""
    if encoder == "hashed":
        return HashedTextEncoder(dim)
    if encoder == "clip":
        return ClipTextEncoder(clip_model)
    raise LanguageEncoderError(f"unknown language encoder {encoder!r}; use 'hashed' or 'clip'")
