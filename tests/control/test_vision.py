import torch
import torchvision

from genima.control.vision import FilmResNet18, MultiViewEncoder


def test_width_64_has_torchvision_resnet18_layout_so_imagenet_weights_load():
    net = FilmResNet18(cond_dim=8, width=64, norm="frozen_bn")
    reference = {k: v.shape for k, v in torchvision.models.resnet18().state_dict().items()
                 if not k.startswith("fc.") and not k.endswith("num_batches_tracked")}
    ours = {k: v.shape for k, v in net.state_dict().items() if not k.startswith("film.")}
    assert ours == reference


def test_film_changes_features_and_is_identity_with_zero_modulation():
    torch.manual_seed(0)
    net = FilmResNet18(cond_dim=8, width=8).eval()
    x = torch.rand(2, 3, 32, 32)
    a, b = torch.randn(1, 8).expand(2, 8), torch.randn(1, 8).expand(2, 8)
    assert not torch.allclose(net(x, a), net(x, b))
    for film in net.film.values():
        torch.nn.init.zeros_(film.proj.weight)
        torch.nn.init.zeros_(film.proj.bias)
    assert torch.allclose(net(x, a), net(x, b))  # with gamma = beta = 0 the goal has no effect


def test_multi_view_encoder_is_one_backbone_call_over_all_views():
    torch.manual_seed(0)
    enc = MultiViewEncoder(cond_dim=4, width=8).eval()
    views, cond = torch.rand(2, 4, 3, 32, 32), torch.randn(2, 4)
    out = enc(views, cond)
    assert out.shape == (2, 4, 64, 1, 1)
    single = enc.backbone(views[1, 2:3], cond[1:2])
    torch.testing.assert_close(out[1, 2], single[0], rtol=1e-4, atol=1e-5)


def test_stage_features_are_the_backbone_stages_of_every_view():
    torch.manual_seed(0)
    enc = MultiViewEncoder(8, width=8).eval()
    views, cond = torch.rand(2, 4, 3, 64, 64), torch.rand(2, 8)
    with torch.no_grad():
        batched = enc.features(views, cond, ("layer2", "layer4"))
        enc.batch_views = False
        looped = enc.features(views, cond, ("layer2", "layer4"))
        final = enc(views, cond)
    assert batched["layer2"].shape == (2, 4, 16, 8, 8) and batched["layer4"].shape == (2, 4, 64, 2, 2)
    assert enc.backbone.stage_channels("layer2") == 16
    for name in ("layer2", "layer4"):
        torch.testing.assert_close(batched[name], looped[name], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(final, looped["layer4"])
