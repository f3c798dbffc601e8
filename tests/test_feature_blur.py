"""model.feature_blur: each pass's latent maps mixed per channel with a box-blurred copy (viewseg.model.feature_blur)."""

import pytest
import torch

from viewseg.model import ModelConfig, ViewSeg
from viewseg.model.feature_blur import MIX_GAIN, LatentBlur, box_blur

from tests.reference.viewseg_query import box_blur_reference
from tests.test_model import (assert_reference_and_not_plain, finetune_into, point_query_inputs, randomise_blocks,
                              tiny_config)


@pytest.mark.parametrize("kernel", [3, 5])
def test_box_blur_is_the_window_mean_cut_at_the_border(kernel):
    torch.manual_seed(0)
    maps = torch.randn(2, 3, 4, 6, 7, dtype=torch.float64)  # (B, V, L, h, w)
    torch.testing.assert_close(box_blur(maps, kernel), box_blur_reference(maps, kernel), atol=1e-12, rtol=1e-12)
    corner = maps[..., : kernel // 2 + 1, : kernel // 2 + 1].mean(dim=(-2, -1))  # the window inside the map
    torch.testing.assert_close(box_blur(maps, kernel)[..., 0, 0], corner, atol=1e-12, rtol=1e-12)


def _models(blur: int):
    torch.manual_seed(0)
    model = ViewSeg(tiny_config(semantic_skip=True, feature_blur=blur)).double().eval()
    randomise_blocks(model)
    plain = ViewSeg(tiny_config(semantic_skip=True)).double().eval()
    plain.load_state_dict({k: v for k, v in model.state_dict().items() if "latent_blur" not in k})
    return model, plain


def test_zero_mix_is_the_model_without_it_and_a_mix_equals_the_blurred_feature_reference():
    """At its start (mix 0) the model computes what the model without the option does, bit for bit. With a
    random mix the fast path (blurred projected maps) equals the reference (features blurred by window loops,
    sampled, projected, mixed per channel), and differs from the plain model."""
    model, plain = _models(5)
    torch.manual_seed(1)
    args = point_query_inputs(model)
    for fine in (False, True):
        a, b = model.query_points(*args, fine=fine), plain.query_points(*args, fine=fine)
        for name in ("rgb", "sigma", "semantic_logits"):
            torch.testing.assert_close(getattr(a, name), getattr(b, name), atol=0, rtol=0)
    with torch.no_grad():
        for mlp in (model.mlp_coarse, model.mlp_fine):
            mlp.latent_blur.mix.uniform_(0.0, 1.5 / MIX_GAIN)  # effective mix in [0, 1.5]
    assert_reference_and_not_plain(model, plain, args)


def test_an_adam_step_moves_the_effective_mix_by_gain_times_lr():
    """Adam's first step moves every parameter with a gradient by lr: the mix's effective weights by
    MIX_GAIN x lr, the point of the gain (a zero-started weight otherwise leaves zero by < 0.15 in 300 steps)."""
    torch.manual_seed(0)
    blur = LatentBlur(4, 3)
    maps = torch.randn(2, 3, 4, 6, 7)
    target = box_blur(maps, 3)  # the blurred maps: the loss pulls every channel's mix towards 1
    opt = torch.optim.Adam(blur.parameters(), lr=1e-3)
    (blur(maps) - target).square().mean().backward()
    opt.step()
    torch.testing.assert_close(blur.weights(), torch.full((4,), MIX_GAIN * 1e-3), atol=1e-6, rtol=1e-4)


def test_init_from_a_run_without_the_blur_starts_its_mix_at_zero():
    torch.manual_seed(0)
    src = ViewSeg(tiny_config(semantic_skip=True))
    model = ViewSeg(tiny_config(semantic_skip=True, feature_blur=3))
    started, logs = finetune_into(src, model, "mlp_coarse.latent_blur.mix")
    assert started == ["mlp_coarse.latent_blur.mix", "mlp_fine.latent_blur.mix"]
    assert len(logs) == 1 and "latent_blur" in logs[0]
    assert model.mlp_coarse.latent_blur.mix.shape == (model.mlp_coarse.latent_dim,)


@pytest.mark.parametrize("bad", [dict(feature_blur=1), dict(feature_blur=4), dict(feature_blur=-3),
                                 dict(feature_blur=3, released_quirk=True)])
def test_bad_blur_settings_are_refused(bad):
    with pytest.raises(ValueError, match="feature_blur"):
        ModelConfig(**bad)
