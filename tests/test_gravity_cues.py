"""model.gravity_cues: per source view, cues that a rotated camera leaves exact (model.encoding.gravity_encoding)."""

import pytest
import torch

from viewseg.core.camera_torch import world_to_camera
from viewseg.model import ModelConfig, ViewSeg
from viewseg.model.encoding import GRAVITY_DIM, gravity_encoding, point_encoding
from viewseg.trajectories.noise import CameraNoise, perturb_sources

from tests.reference.viewseg_query import gravity_cues_reference
from tests.test_model import (assert_reference_and_not_plain, finetune_into, point_query_inputs, randomise_blocks,
                              tiny_config)


def test_the_cues_are_height_horizontal_distance_and_ray_z_and_a_rotation_noise_leaves_them_exact():
    """By hand for one point, then the premise of the option: 10-deg rotation noise on the source cameras moves
    every point's camera-frame encoding and none of its gravity cues."""
    pts = torch.tensor([[[[3.0, 4.0, 0.5]]]], dtype=torch.float64)  # (B, R, S, 3)
    vd = torch.tensor([[[0.0, 0.6, -0.8]]], dtype=torch.float64)  # (B, R, 3)
    centres = torch.tensor([[[0.0, 0.0, 1.5]]], dtype=torch.float64)  # (B, V, 3)
    cues = gravity_encoding(pts, vd, centres)  # (1, 1, 1, 27)
    assert cues.shape == (1, 1, 1, GRAVITY_DIM)
    torch.testing.assert_close(cues[0, 0, 0, -3:], torch.tensor([-1.0, 5.0, -0.8], dtype=torch.float64))
    torch.testing.assert_close(cues[0, 0, 0, 1], torch.sin(torch.tensor(-2.0, dtype=torch.float64)))  # sin(2^1 dz)

    torch.manual_seed(0)
    model = ViewSeg(tiny_config(gravity_cues=True)).double().eval()
    _, _, c2w, points, viewdirs = point_query_inputs(model)
    noisy = perturb_sources(c2w[0], CameraNoise(rotation_deg=10.0), key=3)[None]  # (1, V, 4, 4)
    exact = gravity_encoding(points, viewdirs, c2w[:, :, :3, 3])
    torch.testing.assert_close(gravity_encoding(points, viewdirs, noisy[:, :, :3, 3]), exact, atol=0, rtol=0)
    for j in range(c2w.shape[1]):
        ref = gravity_cues_reference(torch.linalg.inv(c2w[:, j]), points.reshape(1, -1, 3), viewdirs, points.shape[2])
        torch.testing.assert_close(exact[:, j], ref, atol=1e-12, rtol=1e-12)
    cam = world_to_camera(points.reshape(1, 1, -1, 3), noisy)  # (1, V, R*S, 3)
    cam_exact = world_to_camera(points.reshape(1, 1, -1, 3), c2w)
    assert (point_encoding(cam, None, 2) - point_encoding(cam_exact, None, 2)).abs().max() > 0.1


def _models():
    torch.manual_seed(0)
    model = ViewSeg(tiny_config(semantic_skip=True, gravity_cues=True)).double().eval()
    randomise_blocks(model)
    plain = ViewSeg(tiny_config(semantic_skip=True)).double().eval()
    plain.load_state_dict({k: v for k, v in model.state_dict().items() if "lin_gravity" not in k})
    with torch.no_grad():  # as loaded from a checkpoint without the cues (ZERO_START)
        for mlp in (model.mlp_coarse, model.mlp_fine):
            mlp.lin_gravity.weight.zero_()
            mlp.lin_gravity.bias.zero_()
    return model, plain


def test_zero_start_is_the_model_without_the_cues_and_trained_ones_equal_the_reference():
    """At its start (lin_gravity 0) the model computes what the model without the option does, to float64 rounding
    (lin_in reads a strided slice of the wider input, which may change the GEMM's summation order). With
    random weights the fast path equals the per-view reference and differs from the plain model."""
    model, plain = _models()
    torch.manual_seed(1)
    args = point_query_inputs(model)
    for fine in (False, True):
        a, b = model.query_points(*args, fine=fine), plain.query_points(*args, fine=fine)
        for name in ("rgb", "sigma", "semantic_logits"):
            torch.testing.assert_close(getattr(a, name), getattr(b, name), atol=1e-12, rtol=1e-12)
    with torch.no_grad():
        for mlp in (model.mlp_coarse, model.mlp_fine):
            torch.nn.init.normal_(mlp.lin_gravity.weight, std=0.3)
    assert_reference_and_not_plain(model, plain, args)


def test_the_cues_get_a_gradient_in_training():
    torch.manual_seed(0)
    model = ViewSeg(tiny_config(gravity_cues=True)).double()
    randomise_blocks(model)
    out = model.query_points(*point_query_inputs(model))
    out.semantic_logits.square().sum().backward()
    assert model.mlp_coarse.lin_gravity.weight.grad.abs().max() > 0


def test_init_from_a_run_without_the_cues_starts_them_at_zero():
    torch.manual_seed(0)
    src = ViewSeg(tiny_config(semantic_skip=True))
    model = ViewSeg(tiny_config(semantic_skip=True, gravity_cues=True))
    started, logs = finetune_into(src, model, "mlp_coarse.lin_gravity.weight")
    assert started == [f"mlp_{p}.lin_gravity.{w}" for p in ("coarse", "fine") for w in ("bias", "weight")]
    assert len(logs) == 1 and "lin_gravity" in logs[0]


def test_cues_with_the_released_quirk_are_refused():
    with pytest.raises(ValueError, match="gravity_cues"):
        ModelConfig(gravity_cues=True, released_quirk=True)
