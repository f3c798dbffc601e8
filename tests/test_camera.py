"""Camera conventions: intrinsics, OpenCV/OpenGL/habitat conversions, projection."""

import math

import numpy as np
import pytest

from viewseg.trajectories.camera import (
    DEFAULT_INTRINSICS,
    Intrinsics,
    c2w_gl_to_opencv,
    c2w_habitat_to_opencv,
    c2w_opencv_to_gl,
    c2w_opencv_to_habitat,
    invert_rigid,
    look_at_opencv,
    pixel_rays,
    project_points,
    rotation_angle_deg,
)


def random_pose(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x, y, z, w = q
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, rng.normal(size=3)
    return T


def test_default_camera_is_the_papers():
    assert (DEFAULT_INTRINSICS.width, DEFAULT_INTRINSICS.height) == (1024, 768)
    assert DEFAULT_INTRINSICS.fx == pytest.approx(886.81, abs=0.01)
    assert DEFAULT_INTRINSICS.fy == DEFAULT_INTRINSICS.fx
    assert DEFAULT_INTRINSICS.hfov_deg == pytest.approx(60.0)
    assert (DEFAULT_INTRINSICS.cx, DEFAULT_INTRINSICS.cy) == (512.0, 384.0)


def test_resized_keeps_field_of_view_and_centre():
    small = DEFAULT_INTRINSICS.resized(128, 96)
    assert small.hfov_deg == pytest.approx(60.0)
    assert (small.cx, small.cy) == (64.0, 48.0)
    assert Intrinsics.from_dict(small.to_dict()) == small


def test_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(20):
        T = random_pose(rng)
        np.testing.assert_allclose(c2w_gl_to_opencv(c2w_opencv_to_gl(T)), T, atol=1e-12)
        np.testing.assert_allclose(c2w_habitat_to_opencv(c2w_opencv_to_habitat(T)), T, atol=1e-12)
        np.testing.assert_allclose(invert_rigid(T) @ T, np.eye(4), atol=1e-12)


def test_gl_camera_looks_along_minus_z_and_up_is_plus_y():
    c2w = look_at_opencv(eye=[0, 0, 1.5], target=[3, 0, 1.5])  # looking along world +X, Z up
    gl = c2w_opencv_to_gl(c2w)
    np.testing.assert_allclose(-gl[:3, 2], [1, 0, 0], atol=1e-12)  # GL forward = -z
    np.testing.assert_allclose(gl[:3, 1], [0, 0, 1], atol=1e-12)  # GL up = +y = world up
    np.testing.assert_allclose(c2w[:3, 1], [0, 0, -1], atol=1e-12)  # OpenCV y points down


def test_habitat_world_is_y_up():
    c2w = look_at_opencv(eye=[1, 2, 1.5], target=[3, 2, 1.5])
    hab = c2w_opencv_to_habitat(c2w)
    np.testing.assert_allclose(hab[:3, 3], [1, 1.5, -2], atol=1e-12)  # (x, z, -y)
    np.testing.assert_allclose(hab[:3, 1], [0, 1, 0], atol=1e-12)  # camera up = habitat +Y


def test_projection_of_known_point():
    intr = Intrinsics(640, 480, 500.0, 400.0, 320.0, 240.0)
    c2w = look_at_opencv(eye=[0, 0, 0], target=[1, 0, 0])  # forward = +X, right = -Y, down = -Z
    uv, z = project_points(np.array([2.0, -0.4, -0.3]), intr, c2w)
    assert z == pytest.approx(2.0)
    np.testing.assert_allclose(uv, [320 + 500 * 0.4 / 2, 240 + 400 * 0.3 / 2])
    _, zb = project_points(np.array([-1.0, 0.0, 0.0]), intr, c2w)
    assert zb < 0


def test_pixel_rays_hit_their_pixel_centres_at_planar_depth():
    intr = Intrinsics.from_hfov(32, 24, 70.0)
    c2w = random_pose(np.random.default_rng(1))
    origin, dirs = pixel_rays(intr, c2w)
    pts = origin + 2.5 * dirs  # (H, W, 3)
    uv, z = project_points(pts, intr, c2w)
    np.testing.assert_allclose(z, 2.5, atol=1e-9)
    jj, ii = np.meshgrid(np.arange(32), np.arange(24))
    np.testing.assert_allclose(uv[..., 0], jj + 0.5, atol=1e-9)
    np.testing.assert_allclose(uv[..., 1], ii + 0.5, atol=1e-9)


def test_rotation_angle():
    a = look_at_opencv([0, 0, 0], [1, 0, 0])
    b = look_at_opencv([0, 0, 0], [math.cos(math.radians(31)), math.sin(math.radians(31)), 0])
    assert rotation_angle_deg(a, b) == pytest.approx(31.0)


def test_bad_inputs():
    with pytest.raises(ValueError):
        Intrinsics.from_hfov(0, 10, 60)
    with pytest.raises(ValueError):
        Intrinsics.from_hfov(10, 10, 180)
    with pytest.raises(ValueError):
        look_at_opencv([0, 0, 0], [0, 0, 1])
