"""The model stage: projection, sampling, rendering, the implicit function and the whole ViewSeg model.

Tiny inputs only (resnet18, 64x48 sources, a few rays and samples): the file runs in seconds on a CPU.
"""

import dataclasses

import numpy as np
import pytest
import torch
import torch.nn.functional as F
import yaml

from viewseg.model import (
    ModelConfig,
    PointOutputs,
    Rays,
    ResidualBlock,
    ViewSeg,
    encoding_dim,
    importance_samples,
    positional_encoding,
    project_to_grid,
    render_image,
    sample_features,
    stratified_samples,
    volume_render,
)
from viewseg.core.camera import Intrinsics, look_at_opencv, project_points
from viewseg.model.encoder import WeightsFileError
from viewseg.model.inference import EXACT
from viewseg.model.projection import gather_bags
from viewseg.core.camera_torch import rays_for_pixels, world_to_camera

from tests.reference.projection import sample_features_reference
from tests.reference.rendering import volume_render_reference
from tests.reference.viewseg_query import query_points_reference

SRC = Intrinsics.from_hfov(64, 48, 60.0)  # source views: 64x48 (divisible by 16)


def tiny_config(**overrides) -> ModelConfig:
    base = dict(backbone="resnet18", num_classes=5, n_coarse=16, n_fine=16, near=0.1, far=8.0)
    base.update(overrides)
    return ModelConfig(**base)


def checkpoint_of(model):
    """An in-memory checkpoint of ``model`` at step 3, named ``run/last.ckpt``, for the ``--init-from`` tests
    (:func:`viewseg.model.checkpoint.load_for_finetune`)."""
    from pathlib import Path

    from viewseg.model.checkpoint import Checkpoint

    return Checkpoint(Path("run/last.ckpt"), 3, {"model": {"num_classes": 5}}, model.state_dict(), None, None, {}, {})


def finetune_into(src, model, poison: str) -> tuple[list[str], list[str]]:
    """``load_for_finetune`` of ``src``'s checkpoint (:func:`checkpoint_of`) into ``model``, whose parameter
    ``poison`` is first filled with ones (so that a tensor left unloaded shows). Checks that every tensor it starts
    at zero is zero and every other one is ``src``'s; returns (the zero-started names, the log lines)."""
    from viewseg.model.checkpoint import load_for_finetune

    with torch.no_grad():
        model.get_parameter(poison).fill_(1.0)
    logs = []
    started = load_for_finetune(model, checkpoint_of(src), logs.append)
    for k, v in model.state_dict().items():
        assert torch.equal(v, torch.zeros_like(v) if k in started else src.state_dict()[k]), k
    return started, logs


def t32(a) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a), dtype=torch.float32)


def source_rig(num_views: int = 2, dtype=torch.float32):
    """Source cameras on a small arc, all looking at a point 3 m ahead: (V, 3, 3) K, (V, 4, 4) c2w_opencv."""
    poses = [look_at_opencv((0.4 * v, -0.3 * v, 1.5), (0.2, 3.0, 1.2)) for v in range(num_views)]
    return torch.tensor(np.stack([SRC.K] * num_views), dtype=dtype), torch.tensor(np.stack(poses), dtype=dtype)


def randomise_blocks(model: torch.nn.Module, std: float = 0.1) -> None:
    """fc_1 starts at zero (identity blocks): give it weights so that every block matters in a test. Also make the
    densities positive: with relu densities a random init can be negative at every point of a few test rays, and
    then nothing gets a gradient."""
    for mod in model.modules():
        if isinstance(mod, ResidualBlock):
            torch.nn.init.normal_(mod.fc_1.weight, std=std)
    with torch.no_grad():
        for mlp in (model.mlp_coarse, model.mlp_fine):
            if mlp is not None:
                mlp.rgb_out.weight[3].abs_()  # sigma = |w| . relu(h) + b > 0
                mlp.rgb_out.bias[3] = 0.1


@pytest.fixture(scope="module")
def tiny_model():
    torch.manual_seed(0)
    model = ViewSeg(tiny_config())
    randomise_blocks(model)
    return model.eval()


# ----------------------------------------------------------------------------------------------------- config


def test_config_round_trips_through_yaml_and_validates():
    cfg = tiny_config(released_quirk=True)
    assert ModelConfig(**yaml.safe_load(yaml.safe_dump(dataclasses.asdict(cfg)))) == cfg
    defaults = ModelConfig()
    assert (defaults.hidden, defaults.n_blocks, defaults.combine_layer, defaults.n_head_blocks) == (128, 5, 3, 2)
    assert (defaults.n_coarse, defaults.n_fine, defaults.near, defaults.far) == (64, 64, 0.1, 20.0)
    with pytest.raises(ValueError, match="backbone"):
        ModelConfig(backbone="vgg16")
    with pytest.raises(ValueError, match="combine_layer"):
        ModelConfig(combine_layer=4)  # 5 blocks - 2 head blocks = 3 trunk blocks
    with pytest.raises(ValueError, match="near"):
        ModelConfig(near=5.0, far=1.0)


# ------------------------------------------------------------------------------------------ positional encoding


def test_positional_encoding_layout_and_input_size():
    assert encoding_dim(10, True) == 66 and encoding_dim(10, False) == 63
    x = torch.tensor([[0.3, -1.2, 2.0]])
    enc = positional_encoding(x, 10)  # (1, 63)
    assert enc.shape == (1, 63)
    k = 4  # frequency 2^4 of coordinate 1: sin at 1 * 10 + 4, cos 30 further on; raw x last
    assert enc[0, 10 + k].item() == pytest.approx(np.sin(16 * -1.2), abs=1e-5)
    assert enc[0, 30 + 10 + k].item() == pytest.approx(np.cos(16 * -1.2), abs=1e-5)
    torch.testing.assert_close(enc[0, 60:], x[0])


# ------------------------------------------------------------------------------------------ rays and projection


def test_projection_agrees_with_camera_project_points():
    K, c2w = source_rig(2)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2, 0.5, 0], [2, 6, 3], size=(1, 200, 3))
    uv, grid, valid = project_to_grid(world_to_camera(t32(pts)[:, None], c2w[None]), K[None], (48, 64))
    assert uv.shape == grid.shape == (1, 2, 200, 2) and valid.shape == (1, 2, 200)
    for v in range(2):
        uv_ref, z_ref = project_points(pts[0], SRC, c2w[v].double().numpy())
        front = z_ref > 1e-6
        np.testing.assert_allclose(uv[0, v][front].numpy(), uv_ref[front], rtol=1e-4, atol=1e-3)
        inside = front & (uv_ref[:, 0] >= 0) & (uv_ref[:, 0] <= 64) & (uv_ref[:, 1] >= 0) & (uv_ref[:, 1] <= 48)
        np.testing.assert_array_equal(valid[0, v].numpy(), inside)
        assert 0 < inside.sum() < 200  # the test has points both in and out of view
        np.testing.assert_allclose(grid[0, v][inside].numpy(), uv_ref[inside] / [32.0, 24.0] - 1.0, atol=1e-4)


def coordinate_feature_map(h: int = 12, w: int = 16, stride: int = 4) -> torch.Tensor:
    """(1, 1, 2, h, w) map whose texel (i, j) holds the image (u, v) of its centre: (4 j + 2, 4 i + 2)."""
    ii, jj = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    return torch.stack([stride * jj + stride / 2, stride * ii + stride / 2]).float()[None, None]


def test_sampled_feature_at_a_projected_point_is_the_map_value_there():
    """A map that stores each texel's image coordinates is linear in (u, v): bilinear sampling at a projection must
    return the projection itself (computed independently by the camera module)."""
    K, c2w = source_rig(1)
    fmap = coordinate_feature_map()
    rng = np.random.default_rng(1)
    # points whose projections fall in the interior region covered by texel centres (2 <= u <= 62, 2 <= v <= 46)
    uv_target = rng.uniform([2, 2], [62, 46], size=(50, 2))
    depth = rng.uniform(0.5, 7.0, size=(50, 1))
    d_cam = np.concatenate([(uv_target - [SRC.cx, SRC.cy]) / [SRC.fx, SRC.fy], np.ones((50, 1))], axis=1)
    pts = (depth * d_cam) @ c2w[0, :3, :3].double().numpy().T + c2w[0, :3, 3].double().numpy()
    uv_ref, _ = project_points(pts, SRC, c2w[0].double().numpy())
    p = t32(pts)[None]
    _, grid, valid = project_to_grid(world_to_camera(p[:, None], c2w[None]), K[None], (48, 64))
    assert valid.all()
    got = sample_features(fmap, grid, valid)[0, 0]  # (50, 2)
    np.testing.assert_allclose(got.numpy(), uv_ref, atol=2e-3)
    ref = sample_features_reference(fmap, p, K[None], c2w[None], (48, 64))[0, 0]
    np.testing.assert_allclose(ref.numpy(), uv_ref, atol=2e-3)


def test_points_behind_the_camera_or_outside_the_image_get_zero_features():
    K, c2w = source_rig(1)
    fmap = torch.rand(1, 1, 8, 12, 16) + 1.0  # all values > 1: a zero can only come from the mask
    cam_pts = torch.tensor(
        [
            [0.0, 0.0, 2.0],  # centre of the image, in view
            [0.0, 0.0, -2.0],  # behind: would project to the image centre too
            [0.0, 0.0, 0.0],  # at the camera centre
            [5.0, 0.0, 2.0],  # far right of the image
            [0.0, -3.0, 2.0],  # above the image
        ]
    )
    world = cam_pts @ c2w[0, :3, :3].T + c2w[0, :3, 3]
    _, grid, valid = project_to_grid(world_to_camera(world[None, None], c2w[None]), K[None], (48, 64))
    assert valid[0, 0].tolist() == [True, False, False, False, False]
    feats = sample_features(fmap, grid, valid)[0, 0]  # (5, 8)
    assert (feats[0] > 1).all() and (feats[1:] == 0).all()
    ref = sample_features_reference(fmap, world[None], K[None], c2w[None], (48, 64))[0, 0]
    torch.testing.assert_close(ref, feats)
    # the offset (a linear layer's bias) is what an invalid point gets; valid ones get it added
    offset = torch.arange(8.0)
    with_offset = sample_features(fmap, grid, valid, offset=offset)[0, 0]
    torch.testing.assert_close(with_offset[1:], offset.expand(4, 8))
    torch.testing.assert_close(with_offset[0], feats[0] + offset)


def test_fast_feature_sampling_equals_grid_sample_and_the_loop_reference():
    torch.manual_seed(0)
    K, c2w = source_rig(3)
    K, c2w = K[None].repeat(2, 1, 1, 1), c2w[None].repeat(2, 1, 1, 1)  # (B=2, V=3)
    fmap = torch.randn(2, 3, 7, 12, 16)
    pts = torch.rand(2, 300, 3) * torch.tensor([6.0, 8.0, 3.0]) - torch.tensor([3.0, 1.0, 0.0])
    _, grid, valid = project_to_grid(world_to_camera(pts[:, None], c2w), K, (48, 64))
    assert 0.2 < valid.float().mean() < 0.95
    fast = sample_features(fmap, grid, valid)  # (2, 3, 300, 7)
    gs = F.grid_sample(fmap.flatten(0, 1), grid.flatten(0, 1)[:, :, None], padding_mode="border", align_corners=False)
    gs = gs[..., 0].transpose(1, 2).reshape(2, 3, 300, 7) * valid[..., None]
    torch.testing.assert_close(fast, gs, atol=1e-5, rtol=1e-5)
    ref = sample_features_reference(fmap, pts, K, c2w, (48, 64))
    torch.testing.assert_close(fast, ref, atol=1e-4, rtol=1e-4)


def test_feature_sampling_gradient_equals_grid_samples_and_gradcheck():
    """The transposed-gather backward of gather_bags: same map gradient as grid_sample's (with the offset too),
    and torch.autograd.gradcheck in float64 for the table and the weights."""
    torch.manual_seed(0)
    K, c2w = source_rig(3)
    K, c2w = K[None].repeat(2, 1, 1, 1), c2w[None].repeat(2, 1, 1, 1)  # (B=2, V=3)
    pts = torch.rand(2, 300, 3) * torch.tensor([6.0, 8.0, 3.0]) - torch.tensor([3.0, 1.0, 0.0])
    _, grid, valid = project_to_grid(world_to_camera(pts[:, None], c2w), K, (48, 64))
    upstream = torch.randn(2, 3, 300, 7)
    fmap = torch.randn(2, 3, 7, 12, 16, requires_grad=True)
    offset = torch.randn(7, requires_grad=True)
    (sample_features(fmap, grid, valid, offset=offset) * upstream).sum().backward()
    fmap_ref = fmap.detach().clone().requires_grad_()
    offset_ref = offset.detach().clone().requires_grad_()
    gs = F.grid_sample(fmap_ref.flatten(0, 1), grid.flatten(0, 1)[:, :, None], padding_mode="border",
                       align_corners=False)
    gs = gs[..., 0].transpose(1, 2).reshape(2, 3, 300, 7) * valid[..., None] + offset_ref  # (2, 3, 300, 7)
    (gs * upstream).sum().backward()
    torch.testing.assert_close(fmap.grad, fmap_ref.grad, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(offset.grad, offset_ref.grad, atol=1e-4, rtol=1e-4)

    table = torch.randn(6, 3, dtype=torch.float64, requires_grad=True)
    index = torch.tensor([[0, 1, 1, 5], [2, 2, 2, 2], [5, 4, 0, 0]])  # repeats, a texel (3) read by nobody
    weights = torch.rand(3, 4, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(gather_bags, (table, index, weights))


def test_feature_sampling_gradient_in_bfloat16_is_accumulated_accurately():
    """Many points reading few texels: the bf16 table gradient is within a few bf16 roundings of float64."""
    torch.manual_seed(0)
    index = torch.randint(0, 20, (20000, 4))
    weights = torch.rand(20000, 4)
    upstream = torch.randn(20000, 16)
    table = torch.randn(20, 16, dtype=torch.bfloat16, requires_grad=True)
    gather_bags(table, index, weights.bfloat16()).backward(upstream.bfloat16())
    exact = torch.zeros(20, 16, dtype=torch.float64)
    terms = upstream.bfloat16().double()[:, None] * weights.bfloat16().double()[..., None]  # (20000, 4, 16)
    exact.index_add_(0, index.reshape(-1), terms.reshape(-1, 16))
    err = (table.grad.double() - exact).abs().max() / exact.abs().max()
    assert err < 2 ** -7  # one bf16 rounding; embedding_bag's own backward (a bf16 running sum): 0.10 here


# ------------------------------------------------------------------------------------------ sampling


def test_stratified_samples_stay_in_their_strata():
    torch.manual_seed(0)
    det = stratified_samples(0.1, 20.0, 64, (2, 5), perturb=False)
    assert det.shape == (2, 5, 64)
    torch.testing.assert_close(det[1, 3], torch.linspace(0.1, 20.0, 64))
    jit = stratified_samples(0.1, 20.0, 64, (2, 5), perturb=True)
    assert (jit >= 0.1).all() and (jit <= 20.0).all() and (jit.diff(dim=-1) >= 0).all()
    assert (jit - det).abs().max() <= 0.5 * (19.9 / 63) + 1e-5
    assert (jit - det).abs().mean() > 0.01  # actually jittered


@pytest.mark.parametrize("perturb", [False, True])
def test_importance_samples_concentrate_where_the_weights_peak(perturb):
    torch.manual_seed(0)
    t = stratified_samples(0.1, 20.0, 64, (3, 4), perturb=False)
    weights = torch.full_like(t, 1e-4)
    weights[..., 20] = 1.0  # a surface at t[20] = 6.42 m
    merged = importance_samples(t, weights, 64, perturb)
    assert merged.shape == (3, 4, 128) and (merged.diff(dim=-1) >= 0).all()
    fine = merged[~torch.isin(merged, t)].reshape(-1)  # the 64 new samples of each ray
    step = t[0, 0, 1] - t[0, 0, 0]
    near_peak = ((fine - t[0, 0, 20]).abs() <= step).float().mean()
    assert near_peak > 0.9  # >= 90% of the fine samples within one coarse interval of the peak
    uniform = importance_samples(t, torch.ones_like(t), 64, perturb)
    uniform_fine = uniform[~torch.isin(uniform, t)]
    assert ((uniform_fine - t[0, 0, 20]).abs() <= step).float().mean() < 0.1


# ------------------------------------------------------------------------------------------ volume rendering


def wall_scene(num_rays: int = 6, n_samples: int = 61, wall: float = 3.0, empty: bool = False):
    t = torch.linspace(0.0, 6.0, n_samples).expand(1, num_rays, n_samples).contiguous()  # spacing 0.1 m
    sigma = torch.where(t >= wall - 1e-4, torch.tensor(1e3), torch.tensor(0.0))
    if empty:
        sigma = torch.zeros_like(sigma)
    wall_rgb, wall_logits = torch.tensor([0.2, 0.7, 0.4]), torch.tensor([-1.0, 3.0, 0.5])
    rgb = torch.where((t >= wall - 1e-4)[..., None], wall_rgb, torch.rand(*t.shape, 3))
    logits = torch.where((t >= wall - 1e-4)[..., None], wall_logits, torch.randn(*t.shape, 3))
    ray_norm = torch.linspace(1.0, 1.4, num_rays)[None]  # oblique rays are longer than their planar depth
    return sigma, rgb, logits, t, ray_norm, wall_rgb, wall_logits


@pytest.mark.parametrize("render", [volume_render, volume_render_reference])
def test_an_opaque_wall_at_3m_renders_its_depth_colour_and_logits(render):
    sigma, rgb, logits, t, ray_norm, wall_rgb, wall_logits = wall_scene()
    out = render(sigma, rgb, logits, t, ray_norm)
    torch.testing.assert_close(out.depth, torch.full((1, 6), 3.0), atol=1e-3, rtol=0)
    torch.testing.assert_close(out.acc, torch.ones(1, 6), atol=1e-5, rtol=0)
    torch.testing.assert_close(out.weights.sum(-1), torch.ones(1, 6), atol=1e-5, rtol=0)
    torch.testing.assert_close(out.rgb, wall_rgb.expand(1, 6, 3), atol=1e-4, rtol=0)
    torch.testing.assert_close(out.semantic_logits, wall_logits.expand(1, 6, 3), atol=1e-4, rtol=0)
    assert out.weights[..., :30].abs().max() < 1e-6  # nothing in front of the wall
    # behind it the transmittance falls by 1e-10 per sample: weights must be exactly 0, never subnormal floats
    # (which slow a CPU down 10-100x in the backward pass)
    assert not ((out.weights != 0) & (out.weights.abs() < torch.finfo(torch.float32).tiny)).any()


@pytest.mark.parametrize("render", [volume_render, volume_render_reference])
def test_empty_space_accumulates_nothing(render):
    sigma, rgb, logits, t, ray_norm, *_ = wall_scene(empty=True)
    out = render(sigma, rgb, logits, t, ray_norm)
    assert out.acc.abs().max() < 1e-6 and out.depth.abs().max() < 1e-5 and out.rgb.abs().max() < 1e-6


def test_volume_render_matches_the_sample_loop_reference():
    torch.manual_seed(0)
    t = torch.sort(torch.rand(2, 7, 24) * 10 + 0.1, dim=-1).values
    sigma = torch.randn(2, 7, 24).relu() * 0.8  # partly zero, partly dense
    rgb, logits, ray_norm = torch.rand(2, 7, 24, 3), torch.randn(2, 7, 24, 5), 1 + torch.rand(2, 7)
    fast, ref = volume_render(sigma, rgb, logits, t, ray_norm), volume_render_reference(sigma, rgb, logits, t, ray_norm)
    for name in ("rgb", "semantic_logits", "depth", "weights", "acc"):
        torch.testing.assert_close(getattr(fast, name), getattr(ref, name), atol=1e-5, rtol=1e-5)


# ------------------------------------------------------------------------------------------ the model


def test_encode_shapes_and_image_size_check(tiny_model):
    src = torch.rand(1, 2, 3, 48, 64)
    feats = tiny_model.encode(src)
    assert feats.features.shape == (1, 2, 256, 12, 16) and feats.image_size == (48, 64)
    with pytest.raises(ValueError, match="divisible by 16"):
        tiny_model.encode(torch.rand(1, 2, 3, 40, 64))
    # ImageNet normalisation happens inside: the first conv sees (x - mean) / std
    seen = []
    hook = tiny_model.encoder.encoder.conv1.register_forward_pre_hook(lambda mod, args: seen.append(args[0]))
    try:
        tiny_model.encode(src)
    finally:
        hook.remove()
    mean, std = torch.tensor([0.485, 0.456, 0.406]), torch.tensor([0.229, 0.224, 0.225])
    torch.testing.assert_close(seen[0], (src[0] - mean[:, None, None]) / std[:, None, None])


def point_query_inputs(model):
    """:meth:`ViewSeg.query_points`' arguments for a float64 ``model``: three random 64x48 source views on
    :func:`source_rig` (built in float64: rotations orthonormal to 1e-16), (1, 9, 5, 3) points in front of them and
    unit view directions: (feats, src_K, src_c2w, points, viewdirs)."""
    K, c2w = source_rig(3, torch.float64)
    feats = model.encode(torch.rand(1, 3, 3, 48, 64, dtype=torch.float64))
    pts = torch.rand(1, 9, 5, 3, dtype=torch.float64) * torch.tensor([4.0, 6.0, 2.5]) - torch.tensor([2.0, -0.5, 0.0])
    vd = F.normalize(torch.randn(1, 9, 3, dtype=torch.float64), dim=-1)
    return feats, K[None], c2w[None], pts, vd


def assert_reference_and_not_plain(model, plain, args) -> None:
    """For an option's float64 ``model`` with its layer set to non-zero weights: both passes' fast point queries
    (``args``: :func:`point_query_inputs`) equal the per-view reference to 1e-9 and differ from ``plain``, the
    model without the option (same other weights), in logits and densities."""
    for fine in (False, True):
        fast = model.query_points(*args, fine=fine)
        ref = query_points_reference(model, *args, fine=fine)
        for name in ("rgb", "sigma", "semantic_logits"):
            torch.testing.assert_close(getattr(fast, name), getattr(ref, name), atol=1e-9, rtol=1e-9)
        plain_out = plain.query_points(*args, fine=fine)
        assert (fast.semantic_logits - plain_out.semantic_logits).abs().max() > 1e-3
        assert (fast.sigma - plain_out.sigma).abs().max() > 1e-4


@pytest.mark.parametrize("quirk", [False, True])
def test_fast_point_queries_equal_the_per_view_reference(quirk):
    """In float64: the 2^9 positional-encoding band turns float32 rounding of metre-scale coordinates into visible
    phase differences between two (equally correct) ways of transforming the points."""
    torch.manual_seed(0)
    model = ViewSeg(tiny_config(released_quirk=quirk)).double().eval()
    randomise_blocks(model)
    args = point_query_inputs(model)
    for fine in (False, True):
        fast = model.query_points(*args, fine=fine)
        ref = query_points_reference(model, *args, fine=fine)
        assert fast.rgb.shape == (1, 9, 5, 3) and fast.sigma.shape == (1, 9, 5)
        assert fast.semantic_logits.shape == (1, 9, 5, 5)
        assert fast.sigma.abs().max() > 0.1  # not a trivial comparison
        for name in ("rgb", "sigma", "semantic_logits"):
            torch.testing.assert_close(getattr(fast, name), getattr(ref, name), atol=1e-9, rtol=1e-9)


def test_render_shapes_and_units(tiny_model):
    torch.manual_seed(0)
    K, c2w = source_rig(2)
    uv = torch.rand(1, 20, 2) * torch.tensor([64.0, 48.0])
    rays = Rays.cat([Rays(*rays_for_pixels(K[None, v], c2w[None, v], uv)) for v in range(2)])
    out = tiny_model(torch.rand(1, 2, 3, 48, 64), K[None], c2w[None], rays, perturb=True)
    assert out.final is out.fine
    for res, s in ((out.coarse, 16), (out.fine, 32)):
        assert res.rgb.shape == (1, 40, 3) and res.semantic_logits.shape == (1, 40, 5)
        assert res.depth.shape == res.acc.shape == (1, 40)
        assert res.weights.shape == res.t_vals.shape == (1, 40, s)
        assert (res.rgb >= 0).all() and (res.rgb <= 1).all()
        assert (res.acc >= 0).all() and (res.acc <= 1 + 1e-5).all()
        assert (res.t_vals >= 0.1).all() and (res.t_vals <= 8.0).all() and (res.t_vals.diff(dim=-1) >= 0).all()
        assert (res.depth >= 0).all() and (res.depth <= 8.0 * res.acc + 1e-4).all()
    no_fine = ViewSeg(tiny_config(n_fine=0)).eval()
    assert no_fine.mlp_fine is None
    res = no_fine(torch.rand(1, 2, 3, 48, 64), K[None], c2w[None], rays, perturb=False)
    assert res.fine is None and res.final is res.coarse


def test_rendered_depth_is_planar_not_ray_length(tiny_model):
    """Replace the implicit function by a wall at world z = 3 m in front of an axis-aligned camera: every pixel,
    also the oblique corner rays (34% longer), must render depth 3 m."""
    cfg = tiny_config(n_coarse=61, n_fine=0, near=0.1, far=6.1)  # samples every 0.1 m
    model = ViewSeg(cfg).eval()

    def wall(fine, latent, feats, src_K, src_c2w, points, viewdirs, mlp=None):
        solid = points[..., 2] >= 3.0 - 1e-4
        b, r, s = solid.shape
        return PointOutputs(torch.full((b, r, s, 3), 0.5), solid * 1e3, torch.zeros(b, r, s, cfg.num_classes))

    model._query = wall
    K = t32(Intrinsics.from_hfov(32, 24, 90.0).K)
    for inference in (EXACT, None):  # the exact path, then the default fast one (early termination at the wall)
        img = render_image(model, torch.rand(1, 3, 48, 64), t32(SRC.K)[None], torch.eye(4)[None], K, torch.eye(4),
                           24, 32, inference=inference)
        torch.testing.assert_close(img.depth, torch.full((24, 32), 3.0), atol=2e-3, rtol=0)


def test_released_quirk_uses_only_lin_in_lin_z_and_the_last_head_blocks():
    K, c2w = source_rig(2)
    uv = torch.rand(1, 8, 2) * torch.tensor([64.0, 48.0])
    rays = Rays(*rays_for_pixels(K[None, 0], c2w[None, 0], uv))
    src = torch.rand(1, 2, 3, 48, 64)
    for quirk in (False, True):
        torch.manual_seed(0)
        model = ViewSeg(tiny_config(released_quirk=quirk))
        randomise_blocks(model)
        out = model(src, K[None], c2w[None], rays, perturb=False)
        sum(o.rgb.sum() + o.semantic_logits.sum() + o.depth.sum() for o in (out.coarse, out.fine)).backward()
        for mlp in (model.mlp_coarse, model.mlp_fine):
            unused = list(mlp.trunk) + list(mlp.rgb_head[:-1]) + list(mlp.sem_head[:-1])
            used = [mlp.lin_in, *mlp.lin_z, mlp.rgb_head[-1], mlp.sem_head[-1], mlp.rgb_out, mlp.sem_out]
            assert all(p.grad is not None and p.grad.abs().sum() > 0 for m in used for p in m.parameters())
            unused_grads = [p.grad for m in unused for p in m.parameters()]
            if quirk:
                assert all(g is None for g in unused_grads)
            else:
                assert all(g is not None and g.abs().sum() > 0 for g in unused_grads)
        # and the quirk's output does not depend on the unused blocks at all
        if quirk:
            model.eval()  # no ASPP dropout / batch statistics: the same input gives the same output
            with torch.no_grad():
                before = model(src, K[None], c2w[None], rays, perturb=False).fine.semantic_logits
                for block in model.mlp_fine.trunk:
                    block.fc_1.weight.add_(1.0)
                after = model(src, K[None], c2w[None], rays, perturb=False).fine.semantic_logits
            torch.testing.assert_close(before, after)


def test_init_encoder_from_loads_the_encoder_and_a_2d_classifier_as_the_semantic_skip():
    """``Method.init_encoder_from``: the default has no encoder; the 2D network loads its encoder, ViewSeg its
    encoder and, with the semantic skip, the 2D network's classifier as each implicit function's ``lin_sem``."""
    from pathlib import Path

    from viewseg.model.checkpoint import Checkpoint, CheckpointError
    from viewseg.model.method import Method
    from viewseg.model.seg2d import Seg2DConfig, Seg2DNet

    torch.manual_seed(0)
    seg_cfg = Seg2DConfig(backbone="resnet18", num_classes=5, feature_dim=16)
    seg = Seg2DNet(seg_cfg)
    ckpt = Checkpoint(Path("seg/last.ckpt"), 7, {"method": "seg2d", "model": dataclasses.asdict(seg_cfg)},
                      seg.state_dict(), None, None, {}, {})
    n, logs = len(seg.encoder.state_dict()), []
    other = Seg2DNet(seg_cfg)
    assert other.init_encoder_from(ckpt, logs.append) == n and other.num_classes == 5
    assert all(torch.equal(v, seg.encoder.state_dict()[k]) for k, v in other.encoder.state_dict().items())
    assert not torch.equal(other.classifier.weight, seg.classifier.weight)  # the encoder only
    model = ViewSeg(tiny_config(feature_dim=16, semantic_skip=True))
    assert model.init_encoder_from(ckpt, logs.append) == n + 4 and model.num_classes == 5
    for mlp in (model.mlp_coarse, model.mlp_fine):
        assert torch.equal(mlp.lin_sem.weight, seg.classifier.weight[:, :, 0, 0])
        assert torch.equal(mlp.lin_sem.bias, seg.classifier.bias)
    encoder_line = f"init-encoder-from seg/last.ckpt: {n} encoder tensors (backbone 'resnet18', feature_dim 16, step 7)"
    assert logs == [encoder_line, encoder_line, "init-encoder-from seg/last.ckpt: its classifier (5 classes) as the "
                    "semantic skip of 2 implicit function(s)"]

    class NoEncoder(torch.nn.Module, Method):
        pass

    with pytest.raises(CheckpointError, match=r"^the model \(NoEncoder\) has no encoder to initialise from seg/last"):
        NoEncoder().init_encoder_from(ckpt)
    assert NoEncoder().num_classes == -1


@pytest.mark.parametrize("fmt", ["pt", "safetensors"])
def test_encoder_weights_load_from_a_local_file(tmp_path, fmt):
    import torchvision

    torch.manual_seed(3)
    resnet = torchvision.models.resnet18(weights=None)
    state = resnet.state_dict()  # includes fc.*, which the encoder has no use for
    path = tmp_path / f"resnet18.{fmt}"
    if fmt == "pt":
        torch.save(state, path)
    else:
        from safetensors.torch import save_file

        save_file({k: v.contiguous() for k, v in state.items()}, str(path))
    model = ViewSeg(tiny_config(encoder_weights=str(path)))
    torch.testing.assert_close(model.encoder.encoder.conv1.weight, state["conv1.weight"])
    torch.testing.assert_close(model.encoder.encoder.layer3[1].bn2.running_var, state["layer3.1.bn2.running_var"])
    with pytest.raises(ValueError, match="resnet34"):
        ViewSeg(tiny_config(backbone="resnet34", encoder_weights=str(path)))
    with pytest.raises(WeightsFileError, match="resnet18"):
        ViewSeg(tiny_config(encoder_weights=str(tmp_path / "missing.pt")))


def test_imagenet_weights_offline_give_a_clear_error(monkeypatch):
    import segmentation_models_pytorch.encoders as smp_encoders

    def offline(*args, **kwargs):
        raise OSError("We couldn't connect to 'https://huggingface.co' (offline)")

    monkeypatch.setattr(smp_encoders, "hf_hub_download", offline)
    with pytest.raises(WeightsFileError, match=r"ImageNet weights of backbone 'resnet18'.*offline"):
        ViewSeg(tiny_config(encoder_weights="imagenet"))


def test_render_image_in_chunks_equals_one_chunk(tiny_model):
    torch.manual_seed(0)
    K, c2w = source_rig(2)
    src = torch.rand(2, 3, 48, 64)
    K_t = t32(Intrinsics.from_hfov(32, 24, 60.0).K)  # target at half the source resolution
    c2w_t = t32(look_at_opencv((0.2, -0.1, 1.5), (0.2, 3.0, 1.2)))
    tiny_model.train()
    small = render_image(tiny_model, src, K, c2w, K_t, c2w_t, 24, 32, chunk=100)
    assert tiny_model.training  # mode restored
    tiny_model.eval()
    big = render_image(tiny_model, src, K, c2w, K_t, c2w_t, 24, 32, chunk=10_000)
    assert small.semantic.shape == (24, 32) and small.semantic.dtype == torch.int64
    assert small.semantic_logits.shape == (24, 32, 5) and small.rgb.shape == (24, 32, 3)
    assert small.depth.shape == small.acc.shape == (24, 32)
    for name in ("semantic_logits", "depth", "rgb", "acc"):
        torch.testing.assert_close(getattr(small, name), getattr(big, name), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(small.semantic, small.semantic_logits.argmax(-1))


def test_gradients_reach_the_encoder_and_the_mlp():
    torch.manual_seed(0)
    model = ViewSeg(tiny_config())
    randomise_blocks(model)
    K, c2w = source_rig(2)
    uv = torch.rand(1, 16, 2) * torch.tensor([64.0, 48.0])
    rays = Rays(*rays_for_pixels(K[None, 0], c2w[None, 0], uv))
    out = model(torch.rand(1, 2, 3, 48, 64), K[None], c2w[None], rays)
    loss = sum(F.mse_loss(o.rgb, torch.full_like(o.rgb, 0.3)) for o in (out.coarse, out.fine))
    labels = torch.zeros(16, dtype=torch.long)
    loss = loss + sum(F.cross_entropy(o.semantic_logits[0], labels) for o in (out.coarse, out.fine))
    loss.backward()
    for p in (model.encoder.encoder.conv1.weight, model.encoder.decoder.block2[0][0].weight):
        assert p.grad is not None and p.grad.abs().sum() > 0
    for mlp in (model.mlp_coarse, model.mlp_fine):
        for p in (mlp.lin_in.weight, mlp.lin_z[0].weight, mlp.lin_z[2].bias, mlp.rgb_out.weight, mlp.sem_out.weight):
            assert p.grad is not None and p.grad.abs().sum() > 0


def test_twenty_steps_overfit_one_tiny_batch():
    torch.manual_seed(0)
    model = ViewSeg(tiny_config(num_classes=4))
    K, c2w = source_rig(2)
    src = torch.rand(1, 2, 3, 48, 64)
    uv = torch.rand(1, 128, 2) * torch.tensor([64.0, 48.0])
    rays = Rays(*rays_for_pixels(K[None, 0], c2w[None, 0], uv))
    target_rgb = torch.rand(1, 128, 3)
    target_cls = (uv[0, :, 0] > 32).long() + 2 * (uv[0, :, 1] > 24).long()  # 4 image quadrants
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(20):
        out = model(src, K[None], c2w[None], rays, perturb=True)
        loss = sum(
            F.mse_loss(o.rgb, target_rgb) + 0.04 * F.cross_entropy(o.semantic_logits[0], target_cls)
            for o in (out.coarse, out.fine)
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.isfinite(losses).all()
    assert np.mean(losses[-3:]) < 0.6 * losses[0], losses


def test_tune_cpu_allocator_lets_big_blocks_be_reused_without_page_faults():
    """Run in a fresh process: the setting is process-wide."""
    import subprocess
    import sys

    code = """
import resource, torch
from viewseg.model import tune_cpu_allocator

def faults_per_alloc():
    for _ in range(2):  # warm-up: 256 MB blocks, above glibc's default mmap threshold (the heap grows once)
        torch.empty(64 << 20).fill_(1.0)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(12):  # the heap's layout may still make one or two of these fault in fresh pages
        torch.empty(64 << 20).fill_(1.0)
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 12

default = faults_per_alloc()
assert tune_cpu_allocator()
tuned = faults_per_alloc()
print(default, tuned)
assert default > 30_000 and tuned < 0.3 * default, (default, tuned)  # 65536 pages per block by default
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_resolve_device_names():
    from viewseg.model import resolve_device

    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("cuda:1") == torch.device("cuda", 1)  # a name only: nothing is allocated
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
