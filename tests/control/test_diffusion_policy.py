import pytest
import torch

from genima.control.diffusion_policy import ConditionalUnet1D, DiffusionPolicy
from genima.control.normalize import compute_stats
from genima.errors import GenimaError

from .helpers import tiny_batch, tiny_controller_config


def test_unet_keeps_the_chunk_shape_and_uses_the_condition():
    torch.manual_seed(0)
    unet = ConditionalUnet1D(8, cond_dim=6, down_dims=[16, 32, 64], kernel_size=3, groups=4, step_embed_dim=16)
    x, t = torch.randn(2, 16, 8), torch.tensor([3, 7])
    a = unet(x, t, torch.zeros(2, 6))
    b = unet(x, t, torch.ones(2, 6))
    assert a.shape == x.shape and not torch.allclose(a, b)
    assert not torch.allclose(a, unet(x, torch.tensor([4, 7]), torch.zeros(2, 6)))  # and the timestep


def test_chunk_size_must_fit_the_unet_levels(controller_store):
    cfg = tiny_controller_config("diffusion-policy", chunk_size=6)
    cfg.diffusion_policy.down_dims = [16, 32, 64]
    with pytest.raises(GenimaError, match="chunk_size=6 must be divisible by 4"):
        DiffusionPolicy(cfg, compute_stats(controller_store, controller_store.keys()), 32, 4)


def test_loss_and_seeded_sampling(controller_store):
    torch.manual_seed(0)
    cfg = tiny_controller_config("diffusion-policy")
    policy = DiffusionPolicy(cfg, compute_stats(controller_store, controller_store.keys()), 32, 4).eval()
    b = tiny_batch(controller_store, cfg)
    loss = policy.loss(b)
    assert torch.isfinite(loss["loss"]) and loss["loss"] > 0
    with torch.no_grad():
        a = policy.predict(b["views"], b["joints"], b["gripper"], b["language"])
        c = policy.predict(b["views"], b["joints"], b["gripper"], b["language"])
    assert a.shape == (8, cfg.chunk_size, 8)
    torch.testing.assert_close(a, c, rtol=0, atol=0)  # fixed inference noise
    assert ((a[..., 7] >= 0) & (a[..., 7] <= 1)).all()
    # clip_sample keeps samples in [-1, 1], i.e. inside the training range of every joint
    stats = policy.normalizer.stats()
    assert (a[..., :7].numpy() <= stats["action_max"][:7] + 1e-5).all()
