"""The geometry core: camera conventions, projection / unprojection / rays (numpy and torch), rotations, ray casting."""

import math

import numpy as np
import pytest

import torch
from scipy.spatial.transform import Rotation

from viewseg.core import camera_torch as ct
from viewseg.core.camera import (
    DEFAULT_INTRINSICS,
    Intrinsics,
    c2w_gl_to_opencv,
    c2w_habitat_to_opencv,
    c2w_opencv_to_gl,
    c2w_opencv_to_habitat,
    camera_to_world,
    invert_rigid,
    look_at_opencv,
    pixel_centers,
    pixel_rays,
    project_points,
    unproject,
    unproject_depth,
    world_to_camera,
)
from viewseg.core.raycast import RaycastScene, interpolate_barycentric
from viewseg.core.rotations import quat_to_matrix, rotation_angle_deg, xyz_angles, xyz_rotation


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


# ------------------------------------------------------------------------------------------ pixel grid, unprojection


def test_pixel_centers_full_grid_and_lattice():
    u, v = pixel_centers(5, 3)
    assert u.shape == v.shape == (3, 5)
    np.testing.assert_array_equal(u[0], np.arange(5) + 0.5)
    np.testing.assert_array_equal(v[:, 0], np.arange(3) + 0.5)
    image = np.arange(24 * 32).reshape(24, 32)  # pixel (i, j) holds i * 32 + j
    u, v = pixel_centers(32, 24, stride=8)  # rows and columns 4, 12, 20 (, 28)
    sub = image[4::8, 4::8]
    assert u.shape == sub.shape == (3, 4)
    np.testing.assert_array_equal((v - 0.5) * 32 + (u - 0.5), sub)
    with pytest.raises(ValueError):
        pixel_centers(4, 4, stride=0)


def test_unproject_inverts_project_points_also_with_skew():
    rng = np.random.default_rng(2)
    for K in (Intrinsics.from_hfov(64, 48, 70.0), np.array([[50.0, 3.0, 30.0], [0.0, 45.0, 25.0], [0.0, 0.0, 1.0]])):
        c2w = random_pose(rng)
        uv = rng.uniform(0, 60, size=(7, 11, 2))
        depth = rng.uniform(0.2, 9.0, size=(7, 11))
        pts = unproject(uv, depth, K, c2w)  # (7, 11, 3)
        uv2, z = project_points(pts, K, c2w)
        np.testing.assert_allclose(uv2, uv, atol=1e-9)
        np.testing.assert_allclose(z, depth, atol=1e-12)
    # a scalar depth broadcasts over all coordinates
    assert unproject(uv[0], 2.0, K, c2w).shape == (11, 3)


def test_unproject_depth_lands_on_pixel_centres_and_skips_invalid_pixels():
    intr = Intrinsics.from_hfov(16, 12, 60.0)
    c2w = random_pose(np.random.default_rng(3))
    depth = np.full((12, 16), 2.0, np.float32)
    depth[0, :3] = 0.0
    depth[5, 5] = np.nan
    pts, valid = unproject_depth(depth, intr, c2w)
    assert valid.shape == (12, 16) and valid.sum() == 12 * 16 - 4 and len(pts) == valid.sum()
    uv, z = project_points(pts, intr, c2w)
    u, v = pixel_centers(16, 12)
    np.testing.assert_allclose(uv, np.stack([u[valid], v[valid]], -1), atol=1e-9)
    np.testing.assert_allclose(z, 2.0, atol=1e-12)
    pts4, valid4 = unproject_depth(depth, intr, c2w, stride=4)  # rows 2, 6, 10; columns 2, 6, 10, 14
    assert valid4.shape == (3, 4) and valid4.all()
    centres = np.stack([np.array([2, 6, 10, 14])[None].repeat(3, 0), np.array([2, 6, 10])[:, None].repeat(4, 1)], -1)
    np.testing.assert_allclose(pts4, unproject(centres.reshape(-1, 2) + 0.5, 2.0, intr, c2w), atol=1e-12)
    with pytest.raises(ValueError, match="intrinsics say"):
        unproject_depth(depth[:, :8], intr, c2w)


def test_batched_cameras_equal_one_camera_at_a_time():
    rng = np.random.default_rng(4)
    intr = Intrinsics.from_hfov(8, 6, 60.0)
    c2w = np.stack([random_pose(rng) for _ in range(3)])  # (S, 4, 4)
    pts = rng.normal(size=(20, 3))
    cam = world_to_camera(pts, c2w)  # (S, 20, 3)
    uv, z = project_points(pts, intr, c2w)
    origins, dirs = pixel_rays(intr, c2w)  # (S, 3), (S, H, W, 3)
    assert cam.shape == (3, 20, 3) and uv.shape == (3, 20, 2) and dirs.shape == (3, 6, 8, 3)
    for s in range(3):
        np.testing.assert_array_equal(cam[s], world_to_camera(pts, c2w[s]))
        np.testing.assert_allclose(uv[s], project_points(pts, intr, c2w[s])[0], atol=1e-12)
        np.testing.assert_array_equal(dirs[s], pixel_rays(intr, c2w[s])[1])
        np.testing.assert_array_equal(origins[s], c2w[s, :3, 3])
        np.testing.assert_allclose(camera_to_world(cam[s], c2w[s]), pts, atol=1e-12)
    np.testing.assert_allclose(camera_to_world(cam, c2w), np.broadcast_to(pts, (3, 20, 3)), atol=1e-12)


# ------------------------------------------------------------------------------------------ torch agrees with numpy


def test_torch_camera_agrees_with_numpy():
    rng = np.random.default_rng(5)
    intr = Intrinsics.from_hfov(32, 24, 70.0)
    c2w = np.stack([random_pose(rng) for _ in range(2)])  # (B, 4, 4)
    K = np.stack([intr.K] * 2)
    t64 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float64)  # noqa: E731
    uv = ct.pixel_grid(24, 32, dtype=torch.float64)  # (H*W, 2)
    u, v = pixel_centers(32, 24)
    np.testing.assert_array_equal(uv.numpy(), np.stack([u, v], -1).reshape(-1, 2))
    assert ct.pixel_grid(2, 3).dtype == torch.float32
    origins, dirs = ct.rays_for_pixels(t64(K), t64(c2w), uv[None].expand(2, -1, -1))  # (B, R, 3)
    o_np, d_np = pixel_rays(intr, c2w)  # (B, 3), (B, H, W, 3)
    np.testing.assert_allclose(dirs.numpy(), d_np.reshape(2, -1, 3), atol=1e-12)
    np.testing.assert_allclose(origins.numpy(), np.broadcast_to(o_np[:, None], (2, 32 * 24, 3)), atol=0)
    pts = rng.normal(size=(2, 50, 3)) * 3
    np.testing.assert_allclose(ct.world_to_camera(t64(pts), t64(c2w)).numpy(),
                               np.stack([world_to_camera(pts[b], c2w[b]) for b in range(2)]), atol=1e-12)
    np.testing.assert_allclose(ct.rotate_to_camera(t64(pts), t64(c2w)).numpy(),
                               np.stack([pts[b] @ c2w[b, :3, :3] for b in range(2)]), atol=1e-12)
    uv_t, z_t = ct.project_points(t64(pts), t64(K), t64(c2w))
    for b in range(2):
        uv_n, z_n = project_points(pts[b], intr, c2w[b])
        front = z_n > 1e-6
        np.testing.assert_allclose(uv_t[b].numpy()[front], uv_n[front], atol=1e-9)
        np.testing.assert_allclose(z_t[b].numpy(), z_n, atol=1e-12)
    depth = rng.uniform(0.5, 5.0, size=(2, 50))
    pix = rng.uniform(0, 32, size=(2, 50, 2))
    np.testing.assert_allclose(ct.unproject(t64(pix), t64(depth), t64(K), t64(c2w)).numpy(),
                               np.stack([unproject(pix[b], depth[b], intr, c2w[b]) for b in range(2)]), atol=1e-12)
    pts_cam = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, -2.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    _, in_front = ct.camera_to_pixels(pts_cam, t64(intr.K))
    assert in_front.tolist() == [True, False, False]


# ------------------------------------------------------------------------------------------ rotations


def test_quaternions_match_the_textbook_formula():
    rng = np.random.default_rng(6)
    q = rng.normal(size=(200, 4))
    R = quat_to_matrix(q * 3.0)  # any length: normalised
    qn = q / np.linalg.norm(q, axis=1, keepdims=True)
    for (x, y, z, w), r in zip(qn, R):
        textbook = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
        np.testing.assert_allclose(r, textbook, atol=1e-14)
    assert quat_to_matrix([0.0, 0.0, 0.0, 1.0]).shape == (3, 3)
    with pytest.raises(ValueError, match="zero quaternion"):
        quat_to_matrix([0.0, 0.0, 0.0, 0.0])


def _rx_ry_rz(ax, ay, az):
    a, b, c = np.radians([ax, ay, az])
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def test_xyz_euler_is_the_product_of_the_axis_rotations_and_round_trips():
    rng = np.random.default_rng(7)
    ang = rng.uniform(-80, 80, size=(4, 5, 3))
    R = xyz_rotation(ang)  # (4, 5, 3, 3)
    assert R.shape == (4, 5, 3, 3)
    for idx in np.ndindex(4, 5):
        np.testing.assert_allclose(R[idx], _rx_ry_rz(*ang[idx]), atol=1e-14)
    np.testing.assert_allclose(xyz_angles(R), ang, atol=1e-9)
    assert xyz_rotation([0.0, 0.0, 0.0]).shape == (3, 3)


def test_torch_xyz_rotation_agrees_with_scipy():
    rng = np.random.default_rng(8)
    ang = rng.uniform(-180, 180, size=(64, 3))
    ref = Rotation.from_euler("XYZ", ang, degrees=True).as_matrix()
    got = ct.xyz_rotation(torch.tensor(ang, dtype=torch.float64))
    np.testing.assert_allclose(got.numpy(), ref, atol=1e-14)
    a32 = torch.tensor(ang[:4].reshape(2, 2, 3), dtype=torch.float32, requires_grad=True)
    R32 = ct.xyz_rotation(a32)  # (2, 2, 3, 3), float32, differentiable
    assert R32.shape == (2, 2, 3, 3) and R32.dtype == torch.float32
    R32.sum().backward()
    assert a32.grad is not None and torch.isfinite(a32.grad).all()


def test_rotation_angle_agrees_with_scipy_and_broadcasts():
    rng = np.random.default_rng(9)
    Ra = Rotation.random(50, random_state=1).as_matrix()
    Rb = Rotation.random(50, random_state=2).as_matrix()
    ref = np.degrees((Rotation.from_matrix(Ra).inv() * Rotation.from_matrix(Rb)).magnitude())
    got = rotation_angle_deg(Ra, Rb)  # (50,)
    np.testing.assert_allclose(got, ref, atol=1e-5)
    T = np.stack([random_pose(rng) for _ in range(4)])  # (4, 4, 4) rigid transforms: their rotation block counts
    one = rotation_angle_deg(T[0], T)
    assert one.shape == (4,) and one[0] == pytest.approx(0.0, abs=1e-5)
    assert isinstance(rotation_angle_deg(T[0], T[1]), float)
    assert rotation_angle_deg(T[0], T[1]) == one[1]


# ------------------------------------------------------------------------------------------ ray casting


def _wall_mesh(z: float = 3.0):
    """Two triangles making the square [-5, 5]^2 in the plane z = ``z``, and a vertex attribute = position."""
    v = np.array([[-5, -5, z], [5, -5, z], [5, 5, z], [-5, 5, z]], np.float64)
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def test_cast_hits_and_barycentric_interpolation():
    v, tris = _wall_mesh()
    scene = RaycastScene(v, tris)
    o = np.array([[0.5, -1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 5.0]])
    d = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    hits = scene.cast(o, d)
    assert hits.t.dtype == np.float32 and hits.primitive.dtype == np.int64
    np.testing.assert_allclose(hits.t[:2], [1.5, 3.0], rtol=1e-6)  # in units of |dir|
    assert hits.hit.tolist() == [True, True, False] and hits.primitive[2] == -1 and np.isinf(hits.t[2])
    pos = interpolate_barycentric(v, tris, hits.primitive[hits.hit], hits.uv[hits.hit])  # (2, 3)
    np.testing.assert_allclose(pos, [[0.5, -1.0, 3.0], [0.0, 0.0, 3.0]], atol=1e-5)
    # broadcasting and the shapes of a (2, 2) batch
    grid = scene.cast(np.zeros(3), np.array([[[0.1, 0.0, 1.0], [0.0, 0.1, 1.0]], [[0.0, 0.0, -1.0], [9.0, 0, 1.0]]]))
    assert grid.t.shape == (2, 2) and grid.uv.shape == (2, 2, 2)
    assert grid.hit.tolist() == [[True, True], [False, False]]


def test_occlusion_distance_all_hits_and_planar_depth():
    v, tris = _wall_mesh(3.0)
    v2, tris2 = _wall_mesh(4.0)
    scene = RaycastScene(np.concatenate([v, v2]), np.concatenate([tris, tris2 + 4]))
    seg = scene.occluded(np.zeros((2, 3)), np.array([[0.0, 0.0, 2.9], [0.0, 0.0, 3.1]]))
    assert seg.tolist() == [False, True]  # only the longer segment reaches the wall
    np.testing.assert_allclose(scene.distance(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 3.5]])), [2.0, 0.5], atol=1e-6)
    allh = scene.all_hits(np.array([[0.0, 0.1, 0.0]]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(np.sort(allh.t), [3.0, 4.0], rtol=1e-6)
    assert (allh.ray == 0).all() and set(allh.primitive.tolist()) <= {0, 1, 2, 3}
    intr = Intrinsics.from_hfov(8, 6, 60.0)
    c2w = look_at_opencv([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], up=(0.0, 1.0, 0.0))  # looks along +z at the walls
    depth = scene.planar_depth(intr, np.stack([c2w, look_at_opencv([0, 0, 0], [0, 0, -1], up=(0.0, 1.0, 0.0))]))
    assert depth.shape == (2, 6, 8) and depth.dtype == np.float32
    np.testing.assert_allclose(depth[0], 3.0, rtol=1e-6)  # planar, not ray length
    assert (depth[1] == 0).all()  # looking away: nothing hit


def test_raycast_scene_rejects_bad_meshes():
    v, tris = _wall_mesh()
    with pytest.raises(ValueError, match="no"):
        RaycastScene(v, np.zeros((0, 3), int))
    with pytest.raises(ValueError, match="index 7"):
        RaycastScene(v, np.array([[0, 1, 7]]))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        RaycastScene(v[:, :2], tris)
