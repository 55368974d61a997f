"""Diffusion Policy (Chi et al. 2023) as a controller and as the paper's baseline (appendix table
"Diffusion Policy hyperparameters": ResNet-18, 1-D conditional UNet noise predictor, DDPM with 50 train and
50 test steps, chunk 16, actions scaled to [-1, 1]).

diffusers has no 1-D UNet that takes a global conditioning vector (``UNet1DModel`` only takes the timestep;
a ``UNet1DConditionModel`` was proposed in huggingface/diffusers#9615 and not merged), so
:class:`ConditionalUnet1D` is a compact one built from diffusers' ``Conv1dBlock``, ``Downsample1D``,
``Upsample1D`` and timestep embeddings: residual blocks with FiLM from [timestep embedding, observation
features], as Chi et al. describe. The noise schedule and the sampling loop use diffusers' ``DDPMScheduler``.
Observation features: per view the FiLM ResNet-18 map, global-average-pooled and projected; plus the
normalised joint state, the gripper and the goal embedding.
"""

from __future__ import annotations

import itertools

import numpy as np
import torch
import torch.nn.functional as F
from diffusers import DDPMScheduler
from diffusers.models.downsampling import Downsample1D
from diffusers.models.embeddings import TimestepEmbedding, Timesteps
from diffusers.models.resnet import Conv1dBlock
from diffusers.models.upsampling import Upsample1D
from torch import nn

from genima.constants import ACTION_DIM, NUM_JOINTS
from genima.control.config import ControllerConfig
from genima.control.normalize import Normalizer
from genima.control.vision import MultiViewEncoder
from genima.errors import GenimaError


class FiLMResBlock1D(nn.Module):
    """Conv1dBlock -> FiLM(cond) -> Conv1dBlock, plus a residual connection."""

    def __init__(self, in_ch: int, out_ch: int, cond_dim: int, kernel_size: int, groups: int):
        super().__init__()
        self.block1 = Conv1dBlock(in_ch, out_ch, kernel_size, n_groups=groups)
        self.block2 = Conv1dBlock(out_ch, out_ch, kernel_size, n_groups=groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * out_ch))
        self.residual = nn.Conv1d(in_ch, out_ch, 1) if in_ch != out_ch else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, bias = self.film(cond)[..., None].chunk(2, dim=1)
        h = self.block1(x) * (1 + scale) + bias
        return self.block2(h) + self.residual(x)


class ConditionalUnet1D(nn.Module):
    """Noise predictor over an action chunk: ``(B, K, D), t (B,), cond (B, C) -> (B, K, D)``."""

    def __init__(self, action_dim: int, cond_dim: int, down_dims: list[int], kernel_size: int = 5,
                 groups: int = 8, step_embed_dim: int = 64):
        super().__init__()
        self.time_proj = Timesteps(step_embed_dim, flip_sin_to_cos=True, downscale_freq_shift=0)
        self.time_embed = TimestepEmbedding(step_embed_dim, step_embed_dim * 4, act_fn="mish", out_dim=step_embed_dim)
        c = cond_dim + step_embed_dim
        dims = [action_dim, *down_dims]
        self.down = nn.ModuleList()
        for i, (cin, cout) in enumerate(itertools.pairwise(dims)):
            last = i == len(down_dims) - 1
            self.down.append(nn.ModuleList([
                FiLMResBlock1D(cin, cout, c, kernel_size, groups), FiLMResBlock1D(cout, cout, c, kernel_size, groups),
                nn.Identity() if last else Downsample1D(cout, use_conv=True)]))
        mid = down_dims[-1]
        self.mid = nn.ModuleList([FiLMResBlock1D(mid, mid, c, kernel_size, groups) for _ in range(2)])
        self.up = nn.ModuleList()
        rev = list(reversed(down_dims))
        for i, (cin, cout) in enumerate(itertools.pairwise(rev)):
            self.up.append(nn.ModuleList([
                FiLMResBlock1D(2 * cin, cout, c, kernel_size, groups),
                FiLMResBlock1D(cout, cout, c, kernel_size, groups),
                Upsample1D(cout, use_conv_transpose=True) if i < len(rev) - 1 else nn.Identity()]))
        self.final = nn.Sequential(Conv1dBlock(down_dims[0], down_dims[0], kernel_size, n_groups=groups),
                                   nn.Conv1d(down_dims[0], action_dim, 1))
        self.levels = len(down_dims)

    def forward(self, sample: torch.Tensor, timestep: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        x = sample.transpose(1, 2)  # (B, D, K)
        t = self.time_embed(self.time_proj(timestep.reshape(-1).expand(x.shape[0])).to(cond.dtype))
        c = torch.cat([t, cond], dim=-1)
        skips = []
        for res1, res2, down in self.down:
            x = res2(res1(x, c), c)
            skips.append(x)
            x = down(x)
        for res in self.mid:
            x = res(x, c)
        for res1, res2, up in self.up:
            x = torch.cat([x, skips.pop()], dim=1)
            x = up(res2(res1(x, c), c))
        return self.final(x).transpose(1, 2)


class DiffusionPolicy(nn.Module):
    """``loss(batch) -> {"loss", "mse"}``; ``predict(...) -> (B, K, 8)`` un-normalised."""

    def __init__(self, cfg: ControllerConfig, stats: dict[str, np.ndarray], lang_dim: int, num_views: int):
        super().__init__()
        d, v = cfg.diffusion_policy, cfg.vision
        factor = 2 ** (len(d.down_dims) - 1)
        if cfg.chunk_size % factor:
            raise GenimaError(f"controller.chunk_size={cfg.chunk_size} must be divisible by {factor} for "
                              f"controller.diffusion_policy.down_dims={list(d.down_dims)}")
        self.cfg, self.chunk_size, self.num_views = cfg, cfg.chunk_size, num_views
        self.normalizer = Normalizer(stats, "minmax")
        self.vision = MultiViewEncoder(lang_dim, width=v.width, pretrained=v.pretrained_backbone, norm=v.norm)
        self.view_proj = nn.Linear(self.vision.out_channels, d.view_feature_dim)
        cond_dim = num_views * d.view_feature_dim + ACTION_DIM + lang_dim
        self.unet = ConditionalUnet1D(ACTION_DIM, cond_dim, list(d.down_dims), d.kernel_size, d.num_groups,
                                      d.step_embed_dim)
        self.scheduler = DDPMScheduler(num_train_timesteps=d.train_steps, beta_schedule=d.beta_schedule,
                                       clip_sample=True, prediction_type="epsilon")

    def _condition(self, views: torch.Tensor, joints: torch.Tensor, gripper: torch.Tensor,
                   language: torch.Tensor) -> torch.Tensor:
        feats = self.vision(views, language).mean(dim=(-2, -1))  # (B, V, C) global average pool
        feats = F.relu(self.view_proj(feats.float())).flatten(1)
        state = torch.cat([self.normalizer.state(joints), gripper.reshape(-1, 1).to(joints.dtype)], dim=-1)
        return torch.cat([feats, state.float(), language.float()], dim=-1)

    def loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        cond = self._condition(batch["views"], batch["joints"], batch["gripper"], batch["language"])
        target = self.normalizer.action(batch["actions"].float())
        noise = torch.randn_like(target)
        t = torch.randint(0, self.scheduler.config.num_train_timesteps, (target.shape[0],), device=target.device)
        noisy = self.scheduler.add_noise(target, noise, t)
        pred = self.unet(noisy, t, cond)
        valid = batch["mask"].to(pred.dtype)[..., None]
        mse = (((pred.float() - noise) ** 2) * valid).sum() / (valid.sum() * ACTION_DIM).clamp_min(1.0)
        return {"loss": mse, "mse": mse}

    def predict(self, views: torch.Tensor, joints: torch.Tensor, gripper: torch.Tensor,
                language: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, K, 8): absolute joint positions and the gripper-open value clipped to [0, 1]."""
        cond = self._condition(views, joints, gripper, language)
        if generator is None:
            generator = torch.Generator(device=views.device).manual_seed(self.cfg.diffusion_policy.inference_seed)
        x = torch.randn((views.shape[0], self.chunk_size, ACTION_DIM), generator=generator, device=views.device)
        scheduler = DDPMScheduler.from_config(self.scheduler.config)
        scheduler.set_timesteps(self.cfg.diffusion_policy.inference_steps, device=views.device)
        for t in scheduler.timesteps:
            eps = self.unet(x, t.to(views.device), cond).float()
            x = scheduler.step(eps, t, x, generator=generator).prev_sample
        out = self.normalizer.unaction(x)
        return torch.cat([out[..., :NUM_JOINTS], out[..., NUM_JOINTS:].clamp(0.0, 1.0)], dim=-1)
