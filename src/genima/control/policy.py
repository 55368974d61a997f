"""Inference with a trained controller: ``Controller.load(path).predict(views, joints, gripper_open, goal)``.

A trained controller is a folder, like LeRobot's ``pretrained_model/``: ``config.json`` (controller config,
view order, number and size of views, action and goal-embedding dimensions, normalisation statistics, the
render config of its training data) and ``model.safetensors`` (the weights). Training writes one beside every
checkpoint (``checkpoints/step-000200/``; ``checkpoints/last`` links to the newest).
:meth:`Controller.from_pretrained` reads such a folder with none of the training code (no Lightning) and
without unpickling anything; :meth:`Controller.load` also takes a ``.ckpt`` file (the folder beside it) or a
training ``out_dir`` (its newest folder). Inputs that do not match what the controller was trained on are
refused with a message naming what differs.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from genima.config import from_dict, to_dict
from genima.constants import ACTION_DIM, NUM_JOINTS, VIEW_ORDER
from genima.control.action_modes import decode
from genima.control.config import ControllerConfig, view_indices
from genima.data.language import LanguageEncoder, build_language_encoder
from genima.errors import GenimaError
from genima.fileio import read_json, write_json
from genima.training.checkpoint_files import (
    UntrustedCheckpointError,
    checkpoint_dir,
    last_checkpoint,
    newest_folder,
    unsafe_globals,
    untrusted_message,
)

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
KIND = "genima_controller"
FORMAT = 3
#: An older genima kept the controller inside its pickled ``.ckpt``: this metadata under :data:`LEGACY_KEY`
#: and the weights in the Lightning ``state_dict``; read only with ``trust_checkpoint``.
LEGACY_FORMAT = 2
LEGACY_KEY = "genima_controller"


class ControllerInputError(GenimaError, ValueError):
    """Inputs or a checkpoint that do not fit the controller; the message says what differs."""


def build_policy(cfg: ControllerConfig, stats: dict[str, np.ndarray], lang_dim: int, num_views: int) -> nn.Module:
    """The untrained policy network of ``cfg.backend`` (ACT or Diffusion Policy)."""
    if cfg.backend == "act":
        from genima.control.act import ACTPolicy

        return ACTPolicy(cfg, stats, lang_dim, num_views)
    if cfg.backend == "diffusion-policy":
        from genima.control.diffusion_policy import DiffusionPolicy

        return DiffusionPolicy(cfg, stats, lang_dim, num_views)
    raise ValueError(f"unknown controller backend {cfg.backend!r}")


@dataclass
class ControllerSpec:
    """What a controller is besides its weights (its folder's ``config.json``).

    The statistics are also buffers among the weights; they are stored here too because the policy is built
    from them before the weights load. ``render`` is the render config of the training data (sphere spec,
    backgrounds, K): what an agent needs to show the controller targets as its training data did.
    """

    config: ControllerConfig
    num_views: int
    view_size: int
    lang_dim: int
    stats: dict[str, np.ndarray]
    source: str = ""
    render: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"kind": KIND, "format": FORMAT, "controller": to_dict(self.config), "view_order": list(VIEW_ORDER),
                "num_views": self.num_views, "view_size": self.view_size, "action_dim": ACTION_DIM,
                "lang_dim": self.lang_dim, "stats": {k: np.asarray(v).tolist() for k, v in self.stats.items()},
                "source": self.source, "render": self.render}

    @classmethod
    def from_json(cls, meta: Mapping[str, Any], where: str) -> ControllerSpec:
        """Parse and check :meth:`to_json`'s output (or an older genima's metadata of the same fields)."""
        if meta.get("format") not in (FORMAT, LEGACY_FORMAT) or meta.get("kind", KIND) != KIND:
            raise ControllerInputError(f"{where}: not a genima controller of a format this genima reads "
                                       f"(kind {meta.get('kind')!r}, format {meta.get('format')}; this genima "
                                       f"reads format {FORMAT}); retrain with this version")
        if list(meta["view_order"]) != list(VIEW_ORDER):
            raise ControllerInputError(f"{where}: trained with view order {meta['view_order']}, this genima uses "
                                       f"{list(VIEW_ORDER)}; retrain the controller with this version")
        if int(meta["action_dim"]) != ACTION_DIM:
            raise ControllerInputError(f"{where}: trained for action dimension {meta['action_dim']}, this genima "
                                       f"uses {ACTION_DIM}")
        cfg = from_dict(ControllerConfig, meta["controller"], f"{where} (stored controller config)")
        if cfg.vision.norm == "auto":  # resolve before dropping the download: auto depends on it
            cfg.vision.norm = "frozen_bn" if cfg.vision.pretrained_backbone else "group_norm"
        cfg.vision.pretrained_backbone = False  # the trained weights come from the checkpoint
        if int(meta["num_views"]) != len(cfg.views) + len(cfg.raw_views):
            raise ControllerInputError(f"{where}: {meta['num_views']} views in the weights, but the stored "
                                       f"config's controller.views is {cfg.views} and controller.raw_views "
                                       f"{cfg.raw_views}")
        return cls(cfg, int(meta["num_views"]), int(meta["view_size"]), int(meta["lang_dim"]),
                   {k: np.asarray(v) for k, v in meta["stats"].items()}, str(meta.get("source", "")),
                   dict(meta.get("render") or {}))


def save_controller(directory: str | Path, policy: nn.Module, spec: ControllerSpec) -> None:
    """Write a controller folder: ``config.json`` and ``model.safetensors``."""
    from safetensors.torch import save_model

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    save_model(policy, str(directory / WEIGHTS_FILE))
    write_json(directory / CONFIG_FILE, spec.to_json())


def locate(path: str | Path) -> Path:
    """The controller folder for a folder, a ``.ckpt`` file (the folder beside it, or beside the file a
    ``last.ckpt`` link names) or a training ``out_dir`` (its newest folder). A ``.ckpt`` without a folder, as an
    older genima wrote them, is returned itself."""
    p = Path(path)
    if (p / CONFIG_FILE).is_file():
        return p.resolve() if p.is_symlink() else p  # ``checkpoints/last``: name the step it links to
    if p.is_dir():
        folder = newest_folder(p, CONFIG_FILE)
        if folder is not None:
            return folder
        legacy = last_checkpoint(p)
        if legacy is None:
            raise FileNotFoundError(f"controller checkpoint: no controller in {checkpoint_dir(p)} (train one with "
                                    "`genima train controller`)")
        p = legacy
    if p.is_file():
        folder = p.resolve().with_suffix("")
        return folder if (folder / CONFIG_FILE).is_file() else p
    raise FileNotFoundError(f"controller checkpoint {p}: does not exist")


def read_legacy(path: Path) -> dict[str, Any]:
    """Unpickle a ``.ckpt`` an older genima wrote (the caller vouches for the file: this can run code)."""
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # truncated / not a torch file
        raise ControllerInputError(f"{path}: cannot be read as a checkpoint ({exc})") from None
    if not isinstance(ckpt, dict) or LEGACY_KEY not in ckpt:
        raise ControllerInputError(f"{path}: not a genima controller checkpoint (no '{LEGACY_KEY}' entry)")
    return ckpt


def legacy_parts(ckpt: dict[str, Any], path: Path) -> tuple[ControllerSpec, nn.Module]:
    """The spec and the trained policy in the unpickled ``.ckpt`` of an older genima (:func:`read_legacy`):
    metadata under :data:`LEGACY_KEY`, the weights in the Lightning ``state_dict``."""
    spec = ControllerSpec.from_json(ckpt[LEGACY_KEY], str(path))
    policy = build_policy(spec.config, spec.stats, spec.lang_dim, spec.num_views)
    state = {k.removeprefix("policy."): v for k, v in ckpt.get("state_dict", {}).items() if k.startswith("policy.")}
    _check_fit(*policy.load_state_dict(state, strict=False), path)
    return spec, policy


def _check_fit(missing: Sequence[str], unexpected: Sequence[str], path: Path) -> None:
    if missing or unexpected:
        raise ControllerInputError(f"{path}: weights do not fit the stored config: missing {list(missing)[:5]}, "
                                   f"unexpected {list(unexpected)[:5]}")


class Controller:
    """A trained controller (ACT or Diffusion Policy) for inference; see :meth:`load` and :meth:`predict`."""

    def __init__(self, policy: nn.Module, spec: ControllerSpec, language: LanguageEncoder, path: Path | None = None,
                 device: str | torch.device = "cpu"):
        self.policy = policy.eval().to(device)
        self.spec = spec
        self.language = language
        self.path = path
        self.device = torch.device(device)
        self.autocast_dtype: torch.dtype | None = None

    # --- construction -------------------------------------------------------------------------------------
    @classmethod
    def from_pretrained(cls, directory: str | Path, device: str | torch.device = "cpu") -> Controller:
        """From a controller folder (``config.json`` + ``model.safetensors``)."""
        from safetensors import SafetensorError
        from safetensors.torch import load_model

        directory = Path(directory)
        try:
            meta = read_json(directory / CONFIG_FILE)
        except (FileNotFoundError, ValueError) as exc:
            raise ControllerInputError(f"{directory}: not a controller folder ({exc})") from None
        spec = ControllerSpec.from_json(meta, str(directory / CONFIG_FILE))
        policy = build_policy(spec.config, spec.stats, spec.lang_dim, spec.num_views)
        weights = directory / WEIGHTS_FILE
        try:
            missing, unexpected = load_model(policy, str(weights), strict=False)
        except (OSError, SafetensorError) as exc:
            raise ControllerInputError(f"{weights}: cannot be read as safetensors weights ({exc})") from None
        except RuntimeError as exc:  # shapes that do not fit
            raise ControllerInputError(f"{weights}: weights do not fit {CONFIG_FILE} ({exc})") from None
        _check_fit(missing, unexpected, weights)
        return cls._ready(policy, spec, directory, device)

    @classmethod
    def load(cls, path: str | Path, device: str | torch.device = "cpu", trust_checkpoint: bool = False) -> Controller:
        """From a controller folder, a ``.ckpt`` file or a training ``out_dir`` (see :func:`locate`).

        A ``.ckpt`` an older genima wrote (the controller pickled inside) is refused with
        :class:`~genima.training.checkpoint_files.UntrustedCheckpointError`, unless ``trust_checkpoint``:
        unpickling can run arbitrary code.
        """
        found = locate(path)
        if found.is_dir():
            return cls.from_pretrained(found, device)
        if not trust_checkpoint:
            try:
                unsafe = unsafe_globals(found)
            except Exception as exc:  # not a torch file at all
                raise ControllerInputError(f"{found}: cannot be read as a checkpoint ({exc})") from None
            if not unsafe:  # a training state of this genima whose folder is gone, or not a controller's
                raise ControllerInputError(f"{found}: no controller folder ({CONFIG_FILE} + {WEIGHTS_FILE}) "
                                           "beside it: not a controller checkpoint, or its folder was deleted")
            raise UntrustedCheckpointError(untrusted_message(found, "controller checkpoint",
                                                             f"it has no {CONFIG_FILE} + {WEIGHTS_FILE} folder"))
        spec, policy = legacy_parts(read_legacy(found), found)
        return cls._ready(policy, spec, found, device)

    @classmethod
    def _ready(cls, policy: nn.Module, spec: ControllerSpec, path: Path, device: str | torch.device) -> Controller:
        lang = spec.config.language
        encoder = build_language_encoder(lang.encoder, lang.dim, lang.clip_model)
        if encoder.dim != spec.lang_dim:
            raise ControllerInputError(f"{path}: trained with a {spec.lang_dim}-d goal embedding, the "
                                       f"language encoder '{lang.encoder}' gives {encoder.dim}")
        return cls(policy, spec, encoder, path, device)

    def save_pretrained(self, directory: str | Path) -> None:
        """Write this controller as a folder :meth:`from_pretrained` reads."""
        save_controller(directory, self.policy, self.spec)

    def optimize(self, precision: str = "fp32", channels_last: bool = False, compile: bool = False) -> Controller:
        """Inference speed-ups (see ``genima bench controller``): bf16 autocast, channels_last, torch.compile."""
        if precision not in ("fp32", "bf16"):
            raise ValueError(f"precision must be 'fp32' or 'bf16', got {precision!r}")
        self.autocast_dtype = torch.bfloat16 if precision == "bf16" else None
        if channels_last:
            self.policy.vision.to(memory_format=torch.channels_last)
        if compile:
            self.policy.vision.backbone = torch.compile(self.policy.vision.backbone)
        return self

    # --- properties ---------------------------------------------------------------------------------------
    @property
    def config(self) -> ControllerConfig:
        return self.spec.config

    @property
    def backend(self) -> str:
        return self.config.backend

    @property
    def inputs(self) -> str:
        return self.config.inputs

    @property
    def view_size(self) -> int:
        return self.spec.view_size

    @property
    def num_views(self) -> int:
        return self.spec.num_views

    @property
    def view_order(self) -> tuple[str, ...]:
        """The views the controller sees (``controller.views``), in ``VIEW_ORDER``."""
        return tuple(self.config.views)

    @property
    def raw_view_order(self) -> tuple[str, ...]:
        """The cameras it also sees as the raw observation (``controller.raw_views``), after :attr:`view_order`."""
        return tuple(self.config.raw_views)

    @property
    def chunk_size(self) -> int:
        return self.config.chunk_size

    @property
    def stats(self) -> dict[str, np.ndarray]:
        return self.policy.normalizer.stats()

    @property
    def render_config(self) -> dict[str, Any]:
        """The render config of the data the controller was trained on (empty when it was not recorded)."""
        return self.spec.render

    # --- inference ----------------------------------------------------------------------------------------
    def _views_array(self, views: np.ndarray | Mapping[str, np.ndarray],
                     observation: np.ndarray | Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """(V, s, s, 3) uint8 of the controller's views, then its raw views: each from a name -> view mapping,
        exactly those views, or all four in ``VIEW_ORDER`` (what the agents pass; a controller trained on fewer
        picks its own). ``observation``: the raw views, needed when the controller has ``raw_views``."""
        picked = self._pick(views, self.view_order, "views")
        if not self.raw_view_order:
            return picked
        if observation is None:
            raise ControllerInputError(f"the controller also sees the raw views {list(self.raw_view_order)}: pass "
                                       "the observation's views as observation=")
        return np.concatenate([picked, self._pick(observation, self.raw_view_order, "observation")])

    def _pick(self, views: np.ndarray | Mapping[str, np.ndarray], order: tuple[str, ...], what: str) -> np.ndarray:
        if isinstance(views, Mapping):
            missing = [n for n in order if n not in views]
            if missing:
                raise ControllerInputError(f"{what} {sorted(views)} lack the controller's views {missing}")
            views = np.stack([np.asarray(views[n]) for n in order])
        views = np.asarray(views)
        s, V = self.view_size, len(order)
        if views.ndim != 4 or views.shape[-1] != 3:
            raise ControllerInputError(f"{what} must be (V, H, W, 3) uint8 in view order {list(order)}, "
                                       f"got shape {views.shape}")
        if views.shape[0] == len(VIEW_ORDER) != V:
            views = views[view_indices(order)]
        if views.shape[0] != V:
            raise ControllerInputError(f"got {views.shape[0]} {what}, the controller was trained on {V} "
                                       f"({list(order)}); pass those or all {len(VIEW_ORDER)}")
        if views.shape[1:3] != (s, s):
            raise ControllerInputError(f"{what} are {views.shape[1]}x{views.shape[2]}, the controller was trained "
                                       f"on {s}x{s}; resize with genima.targets.tiling.resize_views")
        if views.dtype != np.uint8:
            raise ControllerInputError(f"{what} must be uint8, got {views.dtype}")
        return views

    @torch.no_grad()
    def predict_batch(self, views: np.ndarray | Sequence[Any], joint_positions: np.ndarray,
                      gripper_open: np.ndarray, goals: Sequence[str],
                      observations: np.ndarray | Sequence[Any] | None = None) -> np.ndarray:
        """(B, K, 8) float64 for a batch: views (B, V, s, s, 3) uint8, joints (B, 7), gripper (B,), B goals;
        ``observations`` (B, V, s, s, 3), the raw views of a controller with ``raw_views``."""
        if observations is None:
            observations = [None] * len(views)
        if len(observations) != len(views):
            raise ControllerInputError(f"batch of {len(views)} views but {len(observations)} observations")
        views = np.stack([self._views_array(v, o) for v, o in zip(views, observations, strict=True)])
        joints = np.asarray(joint_positions, np.float32).reshape(len(views), -1)
        if joints.shape[1] != NUM_JOINTS:
            raise ControllerInputError(f"joint positions must have {NUM_JOINTS} values, got {joints.shape[1]}")
        gripper = np.asarray(gripper_open, np.float32).reshape(-1)
        if len(gripper) != len(views) or len(goals) != len(views):
            raise ControllerInputError(f"batch of {len(views)} views but {len(gripper)} gripper states and "
                                       f"{len(goals)} goals")
        if not (np.isfinite(joints).all() and np.isfinite(gripper).all()):
            raise ControllerInputError("joint positions or gripper state contain NaN/inf")
        d = self.device
        v = torch.from_numpy(views).to(d).permute(0, 1, 4, 2, 3).float().div_(255.0)
        lang = self.language(list(goals)).to(d)
        ctx = (torch.autocast(d.type, dtype=self.autocast_dtype) if self.autocast_dtype is not None
               else contextlib.nullcontext())
        with ctx:
            out = self.policy.predict(v, torch.from_numpy(joints).to(d), torch.from_numpy(gripper).to(d), lang)
        out = out.float().cpu().numpy().astype(np.float64)
        mode = self.config.action_mode
        if mode != "absolute":  # back to target joints, executed from the current ones
            out = np.stack([decode(chunk, q, mode) for chunk, q in zip(out, joints, strict=True)])
        out[..., NUM_JOINTS] = (out[..., NUM_JOINTS] >= 0.5).astype(np.float64)
        return out

    def predict(self, views: np.ndarray | Mapping[str, np.ndarray], joint_positions: np.ndarray,
                gripper_open: float, goal: str,
                observation: np.ndarray | Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """The next K actions (K, 8): 7 absolute joint positions + gripper open (1.0) / closed (0.0), whatever
        the controller's action mode (its delta or end-effector outputs are converted).

        ``views``: (V, s, s, 3) uint8 in the controller's view order, or a dict view name -> (s, s, 3);
        ``observation``: the raw views in the same forms, for a controller with ``raw_views``.
        """
        if not isinstance(goal, str):
            raise ControllerInputError(f"goal must be a string, got {type(goal).__name__}")
        joints = np.asarray(joint_positions, np.float32)
        if joints.shape != (NUM_JOINTS,):
            raise ControllerInputError(f"joint_positions must be ({NUM_JOINTS},), got shape {joints.shape}")
        return self.predict_batch([views], joints[None], np.array([gripper_open]), [goal], [observation])[0]


class TemporalEnsembler:
    """ACT's temporal ensembling (Zhao et al. 2023; off by default, paper appendix): the action for the current
    step averages every earlier chunk's prediction for it with weights ``w_i = exp(-m * i)``, ``w_0`` the
    oldest prediction."""

    def __init__(self, chunk_size: int, m: float = 0.01):
        self.chunk_size, self.m = chunk_size, m
        self.reset()

    def reset(self) -> None:
        self._chunks: list[tuple[int, np.ndarray]] = []
        self._step = 0

    def update(self, chunk: np.ndarray) -> np.ndarray:
        """Add the chunk predicted at this step; return the action (8,) to execute now and advance one step."""
        self._chunks.append((self._step, np.asarray(chunk, np.float64)))
        self._chunks = [(s, c) for s, c in self._chunks if self._step - s < len(c)]
        preds = np.stack([c[self._step - s] for s, c in self._chunks])  # oldest first
        w = np.exp(-self.m * np.arange(len(preds)))
        action = (w[:, None] * preds).sum(0) / w.sum()
        action[NUM_JOINTS] = float(action[NUM_JOINTS] >= 0.5)
        self._step += 1
        return action
