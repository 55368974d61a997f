"""Controller configs (ACT, Diffusion Policy) and `genima train controller`.

Defaults are the ``tiny`` CPU profile (a few CPU minutes on 64x64 views); ``configs/paper.yaml`` holds the
paper's settings (appendix, "Controller hyperparameters" and "Diffusion Policy hyperparameters").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from genima.config import choice, subset, value
from genima.constants import VIEW_ORDER
from genima.training.config import TrainerConfig

#: Sub-folder of the render output root read for each ``controller.inputs`` value.
INPUT_FOLDERS: dict[str, str] = {
    "genima": "controller",
    "full_context": "controller_full_context",
    "rgb": "controller_rgb",
}


@dataclass
class LanguageConfig:
    """Goal text -> one embedding vector (FiLM and the language token consume it)."""

    encoder: str = choice("hashed", "hashed", "clip",
                          help="hashed: offline hashed word/char-n-gram features, no download; "
                               "clip: CLIP text tower (needs the weights)")
    clip_model: str = "openai/clip-vit-base-patch32"  # hub id or local folder with the text tower + tokenizer
    dim: int = value(256, ge=8, help="embedding size of the hashed encoder (clip: fixed by the model)")


@dataclass
class VisionConfig:
    """ResNet-18 per view, shared weights, FiLM on layers 2-4 (MT-ACT; paper §2.2)."""

    pretrained_backbone: bool = False  # ImageNet weights (torchvision download); paper: true
    norm: str = choice("auto", "auto", "frozen_bn", "group_norm",
                       help="auto: frozen batch norm with pretrained weights, group norm from random init")
    width: int = value(16, ge=8, help="channels of the first ResNet-18 stage: 64 = torchvision's ResNet-18 (paper); "
                                       "the CPU profile uses 16 (16x fewer FLOPs, random init only)")
    last_stride: int = choice(2, 2, 1, help="stride of ResNet layer 4; 1 keeps layer 3's resolution (4x the image "
                                           "tokens; ours, for small views: 64 px gives 2x2 tokens per view at 2)")


@dataclass
class ActConfig:
    """ACT (Zhao et al. 2023) as the paper modifies it (appendix "ACT Overview")."""

    hidden_dim: int = value(64, ge=8)
    num_heads: int = value(4, ge=1)
    enc_layers: int = value(2, ge=1)
    dec_layers: int = value(2, ge=1)
    vae_enc_layers: int = value(2, ge=1, help="layers of the CVAE encoder (ACT uses enc_layers)")
    ff_dim: int = value(256, ge=8)
    dropout: float = value(0.1, ge=0.0, le=1.0)
    latent_dim: int = value(32, ge=1)
    kl_weight: float = value(10.0, ge=0.0)
    gripper_weight: float = value(0.05, ge=0.0, help="weight of the gripper BCE loss (official code: 0.05)")
    proprio_dropout: float = value(0.3, ge=0.0, le=1.0)
    keypoint_tokens: bool = value(False, help="add one token per view of spatial-softmax keypoints of the image "
                                              "features (ours; Levine et al. 2016): sub-cell sphere positions")
    keypoint_layer: str = choice("layer4", "layer4", "layer3", "layer2", "layer1",
                                 help="ResNet stage the keypoints come from; layer4: its projected map (2x2 cells "
                                      "at 64 px), earlier stages: a 1x1 conv to keypoint_channels maps of their "
                                      "finer grid (8x8 at layer2)")
    keypoint_channels: int = value(32, ge=1, help="keypoint maps of an earlier stage (keypoint_layer != layer4)")


@dataclass
class DiffusionPolicyConfig:
    """Diffusion Policy (Chi et al. 2023): 1-D conditional UNet over the action chunk, DDPM."""

    down_dims: list[int] = value([32, 64], help="channels per UNet level; chunk_size must divide by 2^(levels-1)")
    kernel_size: int = value(5, ge=1)
    num_groups: int = value(8, ge=1)
    step_embed_dim: int = value(64, ge=8)
    view_feature_dim: int = value(64, ge=8, help="per-view image feature after pooling")
    train_steps: int = value(50, ge=1)
    inference_steps: int = value(50, ge=1)
    beta_schedule: str = choice("squaredcos_cap_v2", "squaredcos_cap_v2", "linear", "scaled_linear")
    inference_seed: int = 0  # fixed noise at inference: same input, same actions


@dataclass
class AugmentConfig:
    """Image augmentations (paper appendix; official-implementation-notes.md), torchvision transforms v2."""

    enabled: bool = True
    p: float = value(0.5, ge=0.0, le=1.0, help="probability of each of elastic, colour jitter, random crop")
    elastic_alpha: float = value(80.0, ge=0.0, help="pixels at 256-px views; scaled to the view size (augment.py)")
    elastic_sigma: float = value(10.0, gt=0.0, help="pixels at 256-px views; scaled to the view size")
    brightness: float = value(0.2, ge=0.0)
    contrast: float = value(0.2, ge=0.0)
    saturation: float = value(0.1, ge=0.0)
    hue: float = value(0.05, ge=0.0, le=0.5)
    crop_padding: int = value(4, ge=0, help="pixels at 256-px views (paper: 4); scaled to the view size, 1 at 64 px")
    noise_std: float = value(5.0 / 255.0, ge=0.0, help="Gaussian noise, always applied")


@dataclass
class OptimConfig:
    lr: float = value(1e-3, gt=0.0)
    backbone_lr: float = value(1e-3, gt=0.0)
    weight_decay: float = value(1e-4, ge=0.0)
    lr_schedule: str = choice("constant", "constant", "cosine",
                              help="cosine: decay to 0 over trainer.max_steps (ours, for short CPU runs; paper: "
                                   "constant)")
    warmup_steps: int = value(0, ge=0, help="linear warm-up steps before the schedule")


@dataclass
class ControllerConfig:
    backend: str = choice("act", "act", "diffusion-policy")
    inputs: str = choice("genima", "genima", "full_context", "rgb",
                         help="genima: spheres over random backgrounds; full_context: spheres over the observation;"
                              " rgb: raw observation (the ACT / Diffusion Policy baselines)")
    chunk_size: int = value(20, ge=1, help="actions per prediction (paper: ACT 20, Diffusion Policy 16)")
    action_mode: str = choice("absolute", "absolute", "delta", "end_effector",
                              help="what the 7 arm numbers of an action are: target joints (paper's), each step's "
                                   "change of them, or the tool centre point's pose through IK (Fig. 4)")
    views: list[str] = subset(list(VIEW_ORDER), *VIEW_ORDER,
                              help="the cameras the controller sees, a subset of the four in view order (paper: "
                                   "all); inference still takes all four views and picks these")
    raw_views: list[str] = subset([], *VIEW_ORDER,
                                  help="cameras the controller also sees as the raw observation, after `views` "
                                       "(ours, beyond the paper: the close-up the drawings blur; "
                                       "docs/decisions.md, \"Raw views beside the drawings\"); empty: none")
    language: LanguageConfig = field(default_factory=LanguageConfig)
    vision: VisionConfig = field(default_factory=VisionConfig)
    act: ActConfig = field(default_factory=ActConfig)
    diffusion_policy: DiffusionPolicyConfig = field(default_factory=DiffusionPolicyConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)


def view_indices(views: Sequence[str], key: str = "controller.views", empty: bool = False) -> list[int]:
    """Positions of ``views`` in ``VIEW_ORDER``; a repeated or reordered list is refused, an empty one unless
    ``empty``. ``key`` names the config key in the error."""
    from genima.config import ConfigError

    idx = [VIEW_ORDER.index(v) for v in views if v in VIEW_ORDER]
    if len(idx) != len(views) or (not idx and not empty) or len(set(idx)) != len(idx) or idx != sorted(idx):
        raise ConfigError(f"config key '{key}': {list(views)} must be a {'' if empty else 'non-empty '}subset of "
                          f"{list(VIEW_ORDER)}, in that order")
    return idx


def raw_view_indices(cfg: ControllerConfig) -> list[int]:
    """Positions of ``controller.raw_views`` in ``VIEW_ORDER``; refused on a controller of raw views already."""
    from genima.config import ConfigError

    idx = view_indices(cfg.raw_views, "controller.raw_views", empty=True)
    if idx and cfg.inputs == "rgb":
        raise ConfigError(f"config key 'controller.raw_views': {list(cfg.raw_views)} adds raw views to a controller "
                          "that sees the raw observation already (controller.inputs=rgb); leave it empty")
    return idx


@dataclass
class TrainControllerConfig:
    data: str = "outputs/targets"  # render output root; reads data/<controller|controller_full_context|controller_rgb>
    raw_data: str = value("", help="render output root whose controller_rgb store gives controller.raw_views "
                                   "(the same episodes as data's); empty: data")
    out_dir: str = "outputs/checkpoints/controller"
    val_fraction: float = value(0.1, ge=0.0, lt=1.0, help="episodes held out for validation (at least one "
                                                            "when there are two or more episodes and this > 0)")
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)


@dataclass
class EvalActionsConfig:
    """``genima eval actions``: open-loop accuracy of a controller's action chunks on the episodes its training
    held out."""

    checkpoint: str = "outputs/checkpoints/controller"  # a training out_dir (its newest checkpoint) or a checkpoint
    out_dir: str = "outputs/eval/actions"
    data: str = value("", help="render output root; empty: the one the checkpoint's training read "
                               "(its out_dir/config.yaml)")
    max_frames: int = value(120, ge=1, help="frames spread evenly over the held-out episodes")
