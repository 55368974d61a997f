import pytest
import torch

from genima.control.augment import REFERENCE_SIZE, SeparableElasticTransform, augment_views, build_augment, geometry_at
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


def test_geometric_augmentations_are_the_same_fraction_of_any_view_size():
    """The paper's 4-px crop and elastic (alpha 80, sigma 10) are for 256-px views; at 64 px a 4-px crop would
    move the spheres four times as far relative to the image."""
    cfg = AugmentConfig()
    assert geometry_at(cfg, REFERENCE_SIZE) == (80.0, 10.0, 4)
    assert geometry_at(cfg, 64)[2] == 1 and geometry_at(cfg, 16)[2] == 0

    def displacement_fraction(size: int) -> float:  # std of the elastic displacement, as a fraction of the view
        alpha, sigma, _ = geometry_at(cfg, size)
        elastic = SeparableElasticTransform(alpha=alpha, sigma=sigma)
        torch.manual_seed(0)
        fields = torch.stack([elastic.make_params([torch.zeros(3, size, size)])["displacement"] for _ in range(8)])
        return float(fields.std()) / 2  # grid units (-1..1) -> fraction of the image

    assert displacement_fraction(64) == pytest.approx(displacement_fraction(256), rel=0.15)


def test_crop_moves_a_64px_sphere_by_at_most_one_pixel():
    cfg = AugmentConfig(p=1.0, noise_std=0.0, elastic_alpha=0.0, brightness=0, contrast=0, saturation=0, hue=0)
    transform = build_augment(cfg, 64)
    v = _views()
    ys, xs = torch.meshgrid(torch.arange(64.0), torch.arange(64.0), indexing="ij")

    def centre(img: torch.Tensor) -> torch.Tensor:
        w = img[0]
        return torch.stack([(w * xs).sum() / w.sum(), (w * ys).sum() / w.sum()])

    torch.manual_seed(0)
    shifts = [float((centre(augment_views(v, transform)[0]) - centre(v[0])).abs().max()) for _ in range(30)]
    assert max(shifts) <= 1.0 + 1e-4 and max(shifts) > 0.5
