"""The fast whole-image path (viewseg.model.inference) against the exact one (every sample, float32)."""

import pytest
import torch

from viewseg.core.camera import Intrinsics, look_at_opencv
from viewseg.core.camera_torch import pixel_grid, rays_for_pixels
from viewseg.model import Rays, ViewSeg, render_image
from viewseg.model.inference import EXACT, InferenceConfig, PassRunner, fine_samples_to_keep, render_chunk

from tests.test_model import randomise_blocks, source_rig, t32, tiny_config


def _scene(model):
    torch.manual_seed(0)
    K, c2w = source_rig(2)
    src = torch.rand(2, 3, 48, 64)
    K_t = t32(Intrinsics.from_hfov(32, 24, 60.0).K)
    c2w_t = t32(look_at_opencv((0.2, -0.1, 1.5), (0.2, 3.0, 1.2)))
    return src, K, c2w, K_t, c2w_t


def _chunk_inputs(model):
    src, K, c2w, K_t, c2w_t = _scene(model)
    feats = model.encode(src[None])
    rays = Rays(*rays_for_pixels(K_t[None], c2w_t[None], pixel_grid(24, 32)[None]))
    return feats, K[None], c2w[None], rays


def _fast_and_exact(model, cfg):
    """One chunk of target rays through render_chunk (fp32 runners) and through the exact training-path render."""
    with torch.no_grad():
        feats, K, c2w, rays = _chunk_inputs(model)
        latents = model._latent_maps(feats)
        runners = {fine: PassRunner(model, fine, lat, torch.float32) for fine, lat in latents.items()}
        fast = render_chunk(model, runners, cfg, feats, K, c2w, rays)
        exact = model._render(feats, latents, K, c2w, rays, False)
    return fast, exact, runners, rays


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(1)
    m = ViewSeg(tiny_config())
    randomise_blocks(m)
    return m.eval()


def test_compacted_evaluation_of_every_sample_equals_the_exact_pass(model):
    """Gather / evaluate / scatter with nothing skipped is the training path's rendering (up to float order)."""
    cfg = InferenceConfig(precision="fp32", coarse_stages=3, termination=0.0, fine_keep=0.0)
    fast, exact, runners, rays = _fast_and_exact(model, cfg)
    for a, b in ((fast.coarse, exact.coarse), (fast.fine, exact.fine)):
        for name in ("rgb", "semantic_logits", "depth", "weights", "acc"):
            torch.testing.assert_close(getattr(a, name), getattr(b, name), atol=1e-5, rtol=1e-4)
    n_rays = rays.num_rays
    assert runners[False].points_evaluated == n_rays * 16 and runners[True].points_evaluated == n_rays * 32


@pytest.mark.parametrize("pool", ["mean", "learned"])
def test_fast_path_with_the_semantic_skip_equals_the_exact_pass(pool):
    """The skip's K channels travel in the projected latent maps of the fast path (fp32 runners here) too, and its
    learned view gates see the same per-view states there."""
    torch.manual_seed(1)
    m = ViewSeg(tiny_config(semantic_skip=True, semantic_skip_pool=pool))
    randomise_blocks(m)
    for mlp in (m.mlp_coarse, m.mlp_fine):
        torch.nn.init.normal_(mlp.lin_sem.weight, std=0.1)
        if mlp.skip_gate is not None:
            torch.nn.init.normal_(mlp.skip_gate.weight, std=0.5)
    m.eval()
    fast, exact, _, _ = _fast_and_exact(m, InferenceConfig(precision="fp32", coarse_stages=3, termination=0.0,
                                                           fine_keep=0.0))
    for a, b in ((fast.coarse, exact.coarse), (fast.fine, exact.fine)):
        torch.testing.assert_close(a.semantic_logits, b.semantic_logits, atol=1e-5, rtol=1e-4)
    assert exact.fine.semantic_logits.std() > 0.01


def test_fine_samples_are_kept_next_to_heavy_coarse_samples():
    t_c = torch.tensor([[[1.0, 2.0, 3.0, 4.0, 5.0]]])
    w_c = torch.tensor([[[0.0, 0.0, 0.9, 0.1, 0.0]]])
    t_f = torch.tensor([[[0.5, 1.5, 2.5, 3.0, 3.5, 4.5, 5.5]]])
    keep = fine_samples_to_keep(t_c, w_c, t_f, fine_keep=0.2)  # only coarse sample 3.0 is heavy (0.1 < 0.2 * 0.9)
    assert keep.tolist() == [[[False, False, True, True, True, False, False]]]
    keep = fine_samples_to_keep(t_c, w_c, t_f, fine_keep=0.1)  # now 4.0 as well
    assert keep.tolist() == [[[False, False, True, True, True, True, False]]]
    assert fine_samples_to_keep(t_c, w_c, t_f, 0.0).all()


def test_rays_stop_after_an_opaque_stage_and_render_the_same(model):
    """Density 1e4 everywhere: every ray is opaque at its first sample, so after the first of 4 coarse stages no
    coarse sample is evaluated and only fine samples next to the first coarse one are; the image is unchanged."""
    opaque = ViewSeg(tiny_config())
    opaque.load_state_dict(model.state_dict())
    with torch.no_grad():
        for mlp in (opaque.mlp_coarse, opaque.mlp_fine):
            mlp.rgb_out.weight[3].zero_()
            mlp.rgb_out.bias[3] = 1e4
    opaque.eval()
    cfg = InferenceConfig(precision="fp32", coarse_stages=4, termination=1e-3, fine_keep=1e-3)
    fast, exact, runners, rays = _fast_and_exact(opaque, cfg)
    n_rays = rays.num_rays
    assert runners[False].points_evaluated == n_rays * 4  # the first stage of 16 / 4 samples only
    assert runners[True].points_evaluated < n_rays * 32 / 2
    for name in ("rgb", "semantic_logits", "depth", "acc"):
        torch.testing.assert_close(getattr(fast.final, name), getattr(exact.final, name), atol=1e-4, rtol=1e-4)


def test_render_image_defaults_to_the_fast_path_and_exact_is_available(model):
    src, K, c2w, K_t, c2w_t = _scene(model)
    assert model.inference == InferenceConfig() and not model.inference.is_exact and EXACT.is_exact
    exact = render_image(model, src, K, c2w, K_t, c2w_t, 24, 32, inference=EXACT)
    assert exact.points_evaluated is None
    fast = render_image(model, src, K, c2w, K_t, c2w_t, 24, 32)
    assert fast.points_evaluated is not None and 0 < fast.points_evaluated <= 24 * 32 * (16 + 32)
    bf16 = render_image(model, src, K, c2w, K_t, c2w_t, 24, 32,
                        inference=InferenceConfig(precision="bf16", termination=0.0, fine_keep=0.0))
    assert bf16.depth.dtype == torch.float32 and bf16.semantic_logits.dtype == torch.float32
    # bfloat16 matrix products: close to float32, not equal
    assert (bf16.depth - exact.depth).abs().mean() < 0.05
    assert (bf16.semantic == exact.semantic).float().mean() > 0.9


def test_inference_config_rejects_bad_values():
    with pytest.raises(ValueError, match="precision"):
        InferenceConfig(precision="fp16")
    with pytest.raises(ValueError, match="coarse_stages"):
        InferenceConfig(coarse_stages=0)
    with pytest.raises(ValueError, match="termination"):
        InferenceConfig(termination=1.0)
    assert InferenceConfig(precision="fp32").mlp_dtype(torch.device("cpu")) == torch.float32
    assert InferenceConfig(precision="bf16").mlp_dtype(torch.device("cpu")) == torch.bfloat16


def test_compiled_field_equals_the_eager_fast_path(model):
    """torch.compile of the per-point field (fixed blocks, last one padded) renders what the eager path renders."""
    src, K, c2w, K_t, c2w_t = _scene(model)
    eager_cfg = InferenceConfig(precision="fp32", termination=1e-3, fine_keep=1e-3)
    eager = render_image(model, src, K, c2w, K_t, c2w_t, 24, 32, inference=eager_cfg)
    compiled = render_image(model, src, K, c2w, K_t, c2w_t, 24, 32,
                            inference=InferenceConfig(precision="fp32", termination=1e-3, fine_keep=1e-3, compile=True))
    assert compiled.points_evaluated == eager.points_evaluated
    for name in ("semantic_logits", "depth", "rgb", "acc"):
        torch.testing.assert_close(getattr(compiled, name), getattr(eager, name), atol=1e-4, rtol=1e-4)


def test_a_failing_compiler_falls_back_to_eager_with_a_warning(model, monkeypatch):
    import viewseg.model.inference as inference

    def broken(*args, **kwargs):
        raise RuntimeError("no C++ compiler")

    monkeypatch.setattr(inference, "_COMPILED", {})  # a fresh wrapper, whose compilation then fails
    monkeypatch.setattr(torch, "compile", lambda fn, **kwargs: broken)
    src, K, c2w, K_t, c2w_t = _scene(model)
    cfg = InferenceConfig(precision="fp32", termination=1e-3, fine_keep=1e-3)
    eager = render_image(model, src, K, c2w, K_t, c2w_t, 24, 32, inference=cfg)
    with pytest.warns(UserWarning, match="running it eagerly: RuntimeError: no C\\+\\+ compiler"):
        out = render_image(model, src, K, c2w, K_t, c2w_t, 24, 32,
                           inference=InferenceConfig(precision="fp32", termination=1e-3, fine_keep=1e-3, compile=True))
    torch.testing.assert_close(out.depth, eager.depth)
