"""Noisy source cameras: bounds, per-axis angles, determinism per (seed, key), numpy / torch agreement."""

import inspect
import math

import numpy as np
import pytest
import torch

from viewseg.trajectories.noise import (
    CameraNoise,
    draw_angles,
    draw_noise,
    max_rotation_deg,
    perturb_batch,
    perturb_sources,
)
from viewseg.core.camera import look_at_opencv
from viewseg.core.rotations import rotation_angle_deg, xyz_angles, xyz_rotation


def source_cameras(n, seed=0):
    """(n, 4, 4) c2w_opencv cameras around a room, looking at random points."""
    rng = np.random.default_rng(seed)
    eyes = rng.uniform(-3, 3, size=(n, 3))
    return np.stack([look_at_opencv(e, e + rng.normal(size=3) * [1, 1, 0.2]) for e in eyes])


def test_angles_within_bounds_and_uniform():
    a = 10.0
    ang = draw_angles(CameraNoise(rotation_deg=a), key=0, num_views=20000)  # (V, 3)
    assert ang.shape == (20000, 3)
    assert np.abs(ang).max() <= a
    assert ang.max() > 0.99 * a and ang.min() < -0.99 * a
    assert np.abs(ang.mean(0)).max() < 0.2  # standard error 5.77 / sqrt(20000) = 0.04 deg
    assert ang.std(0) == pytest.approx(np.full(3, a / math.sqrt(3)), rel=0.02)  # uniform: a / sqrt(3)
    assert np.histogram(ang[:, 0], bins=4, range=(-a, a))[0] == pytest.approx(np.full(4, 5000), rel=0.06)


def test_relative_rotation_is_the_drawn_per_axis_angles():
    noise = CameraNoise(rotation_deg=10.0)
    src = source_cameras(500)
    out = perturb_sources(src, noise, key=3)
    ang = draw_angles(noise, key=3, num_views=500)
    rel = np.swapaxes(src[:, :3, :3], -1, -2) @ out[:, :3, :3]  # R^T R' = Rx(ax) Ry(ay) Rz(az)
    np.testing.assert_allclose(xyz_angles(rel), ang, atol=1e-9)
    np.testing.assert_allclose(rel, xyz_rotation(ang), atol=1e-12)
    total = np.array([rotation_angle_deg(s, o) for s, o in zip(src, out)])
    # The total angle is bounded by 2 acos(cos^3(a/2) - sin^3(a/2)) = 17.80 deg (reached at e.g. (-a, -a, a)),
    # which is a little above sqrt(3) a = 17.32 deg: composing three rotations is not adding their vectors.
    bound = max_rotation_deg(10.0)
    assert bound == pytest.approx(17.7959, abs=1e-4) and math.sqrt(3) * 10 < bound < 30
    assert total.max() <= bound + 1e-9
    assert rotation_angle_deg(np.eye(3), xyz_rotation([-10.0, -10.0, 10.0])) == pytest.approx(bound)
    # orthonormal, right-handed
    rot = out[:, :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(out[:, :3, :3]), 1.0, atol=1e-12)


def test_rotation_is_about_the_cameras_own_axes():
    # a pure +10 deg (right-handed) about camera x (right) tilts forward z towards -y (up): z' = cos z - sin y
    c2w = source_cameras(1)[0]
    R = c2w[:3, :3] @ xyz_rotation([10.0, 0.0, 0.0])
    expected_z = math.cos(math.radians(10)) * c2w[:3, 2] - math.sin(math.radians(10)) * c2w[:3, 1]
    np.testing.assert_allclose(R[:, 2], expected_z, atol=1e-12)
    np.testing.assert_allclose(R[:, 0], c2w[:3, 0], atol=1e-12)


def test_centre_unchanged_without_translation_noise_and_target_never_touched():
    stack = source_cameras(5)  # index 0 = target, 1..4 = sources
    before = stack.copy()
    out = stack.copy()
    out[1:] = perturb_sources(stack[1:], CameraNoise(), key=11)
    assert np.array_equal(out[0], before[0])  # bitwise
    assert np.array_equal(stack, before)  # input not modified
    assert np.array_equal(out[1:, :3, 3], before[1:, :3, 3])  # centres bitwise unchanged
    assert np.array_equal(out[1:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (4, 1)))
    assert not np.allclose(out[1:, :3, :3], before[1:, :3, :3])
    for fn in (perturb_sources, perturb_batch):  # the API has no target camera to perturb
        assert not any("tgt" in p or "target" in p for p in inspect.signature(fn).parameters)


def test_translation_noise_in_camera_axes_within_bounds():
    noise = CameraNoise(rotation_deg=10.0, translation_m=0.2)
    src = source_cameras(200)
    out = perturb_sources(src, noise, key=5)
    drawn = draw_noise(noise, 5, 200)
    offset = np.einsum("vji,vj->vi", src[:, :3, :3], out[:, :3, 3] - src[:, :3, 3])  # R^T (C' - C)
    np.testing.assert_allclose(offset, drawn.translation_m, atol=1e-12)
    assert np.abs(offset).max() <= 0.2 and np.abs(offset).max() > 0.19
    # the angles do not depend on the translation noise
    np.testing.assert_array_equal(drawn.angles_deg, draw_angles(CameraNoise(10.0), 5, 200))


def test_deterministic_per_seed_and_key():
    src = source_cameras(4)
    noise = CameraNoise()
    same = perturb_sources(src, noise, key=7), perturb_sources(src, CameraNoise(seed=0), key=7)
    assert np.array_equal(*same)
    assert not np.allclose(perturb_sources(src, noise, key=8), same[0])
    assert not np.allclose(perturb_sources(src, CameraNoise(seed=1), key=7), same[0])
    # camera v's noise does not depend on how many cameras follow it
    np.testing.assert_array_equal(draw_angles(noise, 7, 2), draw_angles(noise, 7, 4)[:2])
    # string keys are stable across processes and versions (sha256 of the key, not Python's hash): golden values
    np.testing.assert_allclose(
        draw_angles(noise, "room_0:12", 1), [[1.5320842659390954, -6.082670605135472, 6.624042422300176]], atol=1e-12
    )
    assert not np.allclose(draw_angles(noise, ("room_0", 12), 3), draw_angles(noise, ("room_0", 13), 3))
    with pytest.raises(TypeError, match="ints >= 0 or strs"):
        draw_angles(noise, -1, 2)
    # a Generator gives fresh noise at every call (training)
    rng = np.random.default_rng(0)
    assert not np.allclose(perturb_sources(src, noise, rng), perturb_sources(src, noise, rng))


def test_batch_noise_does_not_depend_on_batch_order():
    noise = CameraNoise()
    pairs = np.stack([source_cameras(3, seed=s) for s in range(3)])  # (B, V, 4, 4)
    keys = [40, "room_1:3", (2, 9)]
    out = perturb_batch(pairs, noise, keys)
    for b in range(3):
        np.testing.assert_array_equal(out[b], perturb_sources(pairs[b], noise, keys[b]))
    flipped = perturb_batch(pairs[::-1], noise, keys[::-1])
    np.testing.assert_array_equal(flipped, out[::-1])
    with pytest.raises(ValueError, match="B keys"):
        perturb_batch(pairs, noise, keys[:2])


def test_numpy_and_torch_agree_and_torch_keeps_dtype_and_device():
    noise = CameraNoise(rotation_deg=10.0, translation_m=0.1)
    src = np.stack([source_cameras(4, seed=s) for s in range(2)])  # (B, V, 4, 4)
    ref = perturb_sources(src, noise, key=(1, 2))
    for dtype, tol in ((torch.float64, 1e-12), (torch.float32, 1e-5)):
        t = torch.as_tensor(src, dtype=dtype)
        out = perturb_sources(t, noise, key=(1, 2))
        assert isinstance(out, torch.Tensor) and out.dtype == dtype and out.device == t.device
        assert out.shape == t.shape
        np.testing.assert_allclose(out.numpy(), ref, atol=tol)
        ob = perturb_batch(t, noise, [(1, 2), 3])
        np.testing.assert_allclose(ob.numpy(), perturb_batch(src, noise, [(1, 2), 3]), atol=tol)
    t = torch.as_tensor(src, dtype=torch.float32)
    assert torch.equal(perturb_sources(t, CameraNoise(translation_m=0.0), 0)[..., :3, 3], t[..., :3, 3])
    assert isinstance(perturb_sources(src.astype(np.float32), noise, 0), np.ndarray)
    assert perturb_sources(src.astype(np.float32), noise, 0).dtype == np.float32


def test_zero_noise_is_identity_and_bad_inputs_raise():
    src = source_cameras(3)
    assert np.array_equal(perturb_sources(src, CameraNoise(rotation_deg=0.0), key=0), src)
    with pytest.raises(ValueError, match=r"\(\.\.\., V, 4, 4\)"):
        perturb_sources(src[0], CameraNoise(), key=0)  # a single (4, 4) pose: V is required
    with pytest.raises(ValueError, match="rotation_deg"):
        CameraNoise(rotation_deg=-1.0)
    with pytest.raises(ValueError, match="translation_m"):
        CameraNoise(translation_m=float("nan"))
    with pytest.raises(TypeError, match="floating point"):
        perturb_sources(torch.zeros(2, 4, 4, dtype=torch.int64), CameraNoise(), key=0)


def test_camera_noise_problem_is_the_one_range_check():
    """CameraNoise.problem rules the noise range for every caller (CameraNoise itself, the evaluation commands'
    options, the robustness levels, the training config), naming the value as the caller calls it."""
    from viewseg.trajectories.noise import CameraNoise

    assert CameraNoise.problem(0.0, 0.0, 0) is None and CameraNoise.problem(180.0, 2.5, 7) is None
    names = {"rotation_deg": "--camera-noise-deg", "translation_m": "--noise-translation", "seed": "--noise-seed"}
    for (deg, t, seed), message in [
            ((-5.0, 0.0, 0), "--camera-noise-deg must be a number of degrees in [0, 180], got -5.0"),
            ((float("nan"), 0.0, 0), "--camera-noise-deg must be a number of degrees in [0, 180], got nan"),
            ((180.5, 0.0, 0), "--camera-noise-deg must be a number of degrees in [0, 180], got 180.5"),
            ((10.0, -0.1, 0), "--noise-translation must be a finite number of metres >= 0, got -0.1"),
            ((10.0, float("inf"), 0), "--noise-translation must be a finite number of metres >= 0, got inf"),
            ((10.0, 0.0, -1), "--noise-seed must be an integer >= 0, got -1"),
            ((10.0, 0.0, 1.5), "--noise-seed must be an integer >= 0, got 1.5")]:
        assert CameraNoise.problem(deg, t, seed, names=names) == message
        with pytest.raises(ValueError) as e:
            CameraNoise(deg, t, seed)
        assert str(e.value) == CameraNoise.problem(deg, t, seed)  # the same rule, the fields' own names
    assert CameraNoise.problem(200.0) == "rotation_deg must be a number of degrees in [0, 180], got 200.0"
