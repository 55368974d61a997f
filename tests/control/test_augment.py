import torch

from genima.control.augment import augment_views, build_augment
from genima.control.config import AugmentConfig


def _views(size: int = 64) -> torch.Tensor:
    v = torch.zeros(4, 3, size, size)
    v[:, :, size // 4: size // 2, size // 4: size // 2] = 1.0
    return v


def test_augmented_views_keep_shape_and_range_and_change():
    torch.manual_seed(0)
    t = build_augment(AugmentConfig(), 64)
    v = _views()
    out = augment_views(v, t)
    assert out.shape == v.shape and out.dtype == torch.float32
    assert out.min() >= 0.0 and out.max() <= 1.0
    assert not torch.equal(out, v)  # at least the Gaussian noise


def test_each_view_draws_its_own_parameters():
    torch.manual_seed(0)
    cfg = AugmentConfig(p=1.0, noise_std=0.0, elastic_alpha=0.0)  # colour jitter + crop only
    out = augment_views(_views(), build_augment(cfg, 64))
    assert not torch.equal(out[0], out[1])


def test_noise_has_the_configured_strength():
    torch.manual_seed(0)
    cfg = AugmentConfig(p=0.0)  # only the always-on noise
    v = torch.full((4, 3, 64, 64), 0.5)
    out = augment_views(v, build_augment(cfg, 64))
    assert abs(float((out - v).std()) - 5 / 255) < 2e-3


def test_disabled_is_identity_and_small_views_work():
    v = _views(16)
    assert augment_views(v, build_augment(AugmentConfig(enabled=False), 16)) is v
    out = augment_views(v, build_augment(AugmentConfig(p=1.0), 16))  # elastic kernel scaled to the view size
    assert out.shape == v.shape


def test_separable_elastic_equals_torchvision_elastic():
    from torchvision.transforms import v2

    from genima.control.augment import SeparableElasticTransform

    img = torch.rand(3, 96, 96)
    ours, theirs = SeparableElasticTransform(alpha=80.0, sigma=10.0), v2.ElasticTransform(alpha=80.0, sigma=10.0)
    torch.manual_seed(3)
    a = ours.make_params([img])["displacement"]
    torch.manual_seed(3)
    b = theirs.make_params([img])["displacement"]
    torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)
    torch.manual_seed(4)
    out_a = ours(img)
    torch.manual_seed(4)
    torch.testing.assert_close(out_a, theirs(img), rtol=1e-4, atol=1e-4)
