"""Circling trajectories: free-space rule, radius search, replacement of bad views, on hand-built and generated rooms.

The hand-built rooms are wound as Replica is: room shell normals into the room, object normals outward.
Camera positions are checked independently of :class:`FreeSpace`: Open3D distance queries on a separate scene,
ray casts in many random directions, and the analytic geometry of the rooms.
"""

import math

import numpy as np
import pytest

from viewseg.render.types import RenderMesh
from viewseg.scenes.types import Mesh
from viewseg.core.camera import Intrinsics, look_at_opencv
from viewseg.trajectories.circle import CircleConfig, FreeSpace, Trajectory, circle_trajectory, yaw_pitch_c2w

INTR = Intrinsics.from_hfov(1024, 768, 60.0)


# ------------------------------------------------------------------------------------------ hand-built rooms


def rect_quad(axis, value, lo_a, hi_a, lo_b, hi_b, normal_sign):
    """(4, 3) quad in the plane x[axis] = value over the two cyclically next axes, winding normal sign * e_axis."""
    a, b = (axis + 1) % 3, (axis + 2) % 3
    q = np.zeros((4, 3))
    for i, (ua, ub) in enumerate([(lo_a, lo_b), (hi_a, lo_b), (hi_a, hi_b), (lo_a, hi_b)]):
        q[i, axis], q[i, a], q[i, b] = value, ua, ub
    return q if normal_sign > 0 else q[::-1]


def box_quads(lo, hi):
    """Six quads of a closed box with outward normals."""
    quads = []
    for axis in range(3):
        a, b = (axis + 1) % 3, (axis + 2) % 3
        for sign, v in ((-1, lo[axis]), (1, hi[axis])):
            quads.append(rect_quad(axis, v, lo[a], hi[a], lo[b], hi[b], sign))
    return quads


def quads_mesh(parts):
    """A Mesh of (list of (4, 3) quads, object id) parts."""
    V = np.concatenate([q for quads, _ in parts for q in quads]).astype(np.float32)
    ids = np.concatenate([np.full(len(quads), oid) for quads, oid in parts])
    return Mesh(vertices=V, colors=np.full((len(V), 3), 128, np.uint8), faces=np.arange(len(V)).reshape(-1, 4),
                object_ids=ids)


def room(floor_rects, polygon, height, boxes=(), ceiling=True, floor=True):
    """A room: floor rectangles (x0, y0, x1, y1), walls along a counter-clockwise polygon, a ceiling, closed boxes."""
    shell = [rect_quad(2, 0.0, x0, x1, y0, y1, +1) for x0, y0, x1, y1 in floor_rects] if floor else []
    if ceiling:
        shell += [rect_quad(2, height, x0, x1, y0, y1, -1) for x0, y0, x1, y1 in floor_rects]
    for i in range(len(polygon)):
        (ax, ay), (bx, by) = polygon[i], polygon[(i + 1) % len(polygon)]
        shell.append(np.array([[ax, ay, 0], [ax, ay, height], [bx, by, height], [bx, by, 0]], float))  # normal inward
    return quads_mesh([(shell, 1)] + [(box_quads(lo, hi), 10 + k) for k, (lo, hi) in enumerate(boxes)])


BOX_OBSTACLES = [((1.0, 1.0, 0.0), (1.8, 1.6, 0.8)), ((4.0, 3.0, 0.0), (4.6, 4.5, 2.0)), ((2.6, 2.2, 0.0), (3.4, 2.8, 0.4))]
L_RECTS = [(0.0, 0.0, 8.0, 4.0), (0.0, 4.0, 4.0, 8.0)]
L_POLY = [(0, 0), (8, 0), (8, 4), (4, 4), (4, 8), (0, 8)]


def box_room():
    return room([(0, 0, 6, 5)], [(0, 0), (6, 0), (6, 5), (0, 5)], 3.0, BOX_OBSTACLES)


def l_room():
    return room(L_RECTS, L_POLY, 2.8)


def in_rects(p, rects, margin=0.0):
    """(M,) bool: xy inside one of the rectangles shrunk by margin."""
    return np.any([(p[:, 0] >= x0 + margin) & (p[:, 0] <= x1 - margin) & (p[:, 1] >= y0 + margin) & (p[:, 1] <= y1 - margin)
                   for x0, y0, x1, y1 in rects], axis=0)


def in_boxes(p, boxes, margin=0.0):
    lo = np.array([b[0] for b in boxes]) - margin
    hi = np.array([b[1] for b in boxes]) + margin
    return np.any(np.all((p[:, None] >= lo) & (p[:, None] <= hi), axis=-1), axis=1)


# ----------------------------------------------------------------------------- independent checks of positions


def independent_clearance(mesh: Mesh, points):
    """Distance to the mesh (a separate Open3D scene) and the shortest hit of 256 random rays from each point."""
    import open3d as o3d

    tris, _ = mesh.triangles()
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(tris.astype(np.uint32)))
    dist = scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()
    d = np.random.default_rng(123).normal(size=(256, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.concatenate(np.broadcast_arrays(points[:, None, :], d[None]), axis=-1).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()  # (M, 256)
    return dist, t


def check_in_free_space(traj: Trajectory, mesh: Mesh, cfg: CircleConfig):
    p = traj.positions
    dist, t = independent_clearance(mesh, p)
    assert traj.num_views == cfg.num_views == len(p)
    assert dist.min() >= cfg.min_clearance - 1e-4
    assert np.isfinite(t).all()  # closed rooms: every ray from a camera hits something (not outside the room)
    assert t.min() >= cfg.min_clearance - 1e-4
    np.testing.assert_allclose(p[:, 2], traj.floor_z + cfg.height, atol=1e-9)
    assert (traj.near_fraction <= cfg.max_near_fraction).all()


# ------------------------------------------------------------------------------------------------ the tests


def test_free_space_rule():
    mesh = box_room()
    fs = FreeSpace.from_mesh(mesh)
    pts = np.array([
        [3.0, 1.5, 1.5],   # open room
        [1.4, 1.3, 0.4],   # inside the first obstacle (0.2+ from its faces)
        [4.3, 3.75, 1.0],  # inside the tall obstacle
        [3.0, 2.5, 4.0],   # above the ceiling (outside the room)
        [9.0, 2.5, 1.5],   # beside the room
        [0.1, 2.0, 1.5],   # 0.1 m from a wall
        [1.4, 1.3, 1.2],   # above the first obstacle, 0.4 m clear
    ])
    np.testing.assert_array_equal(fs.inside(pts), [True, False, False, False, False, True, True])
    np.testing.assert_array_equal(fs.is_free(pts, 0.2), [True, False, False, False, False, False, True])
    np.testing.assert_allclose(fs.clearance(pts[[0, 5, 6]]), [math.hypot(0.7, 1.1), 0.1, 0.4], atol=1e-5)  # 1st: to the low box
    # the same rule from a RenderMesh
    assert FreeSpace.from_mesh(RenderMesh.from_mesh(mesh)).is_free(pts, 0.2).tolist() == fs.is_free(pts, 0.2).tolist()


def test_missing_ceiling_means_outside_unless_tolerated():
    mesh = room([(0, 0, 4, 4)], [(0, 0), (4, 0), (4, 4), (0, 4)], 2.5, ceiling=False)
    p = np.array([[2.0, 2.0, 1.2]])
    assert not FreeSpace.from_mesh(mesh).is_free(p)[0]  # upward rays escape: not inside a room
    assert FreeSpace.from_mesh(mesh, max_bad_rays=10).is_free(p)[0]


def test_floor_and_centre():
    mesh = box_room()
    mesh.vertices[:, 2] += 0.7  # floor at z = 0.7, obstacles tops face up too (the median ignores them)
    fs = FreeSpace.from_mesh(mesh)
    assert fs.floor_height() == pytest.approx(0.7, abs=1e-5)
    # a thick floor slab (a closed box): the floor is its top, not its underside
    slab = room([(0, 0, 6, 5)], [(0, 0), (6, 0), (6, 5), (0, 5)], 3.0, [((0, 0, -0.3), (6, 5, 0.0))], floor=False)
    assert FreeSpace.from_mesh(slab).floor_height() == pytest.approx(0.0, abs=1e-5)
    np.testing.assert_allclose(fs.center(0.7 + 1.5), [3.0, 2.5])
    # the L-shaped room's bounding-box centre (4, 4) is its inner corner: the centre moves to a free point nearby
    fl = FreeSpace.from_mesh(l_room())
    c = fl.center(1.5, 0.2)
    assert not fl.is_free(np.array([[4.0, 4.0, 1.5]]))[0]
    assert fl.is_free(np.array([[c[0], c[1], 1.5]]))[0]
    assert np.linalg.norm(c - [4.0, 4.0]) < 0.5


def test_yaw_pitch_matches_look_at():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(5, 3))
    yaw, pitch = rng.uniform(-3, 3, 5), rng.uniform(-1, 1, 5)
    got = yaw_pitch_c2w(p, yaw, pitch)
    for i in range(5):
        f = [math.cos(pitch[i]) * math.cos(yaw[i]), math.cos(pitch[i]) * math.sin(yaw[i]), math.sin(pitch[i])]
        np.testing.assert_allclose(got[i], look_at_opencv(p[i], p[i] + f), atol=1e-12)


@pytest.mark.parametrize("which", ["box", "L"])
@pytest.mark.parametrize("look", ["center", "outward", "along"])
def test_hand_built_rooms_stay_in_free_space(which, look):
    mesh = box_room() if which == "box" else l_room()
    cfg = CircleConfig(num_views=24, look=look, height=1.2 if which == "box" else 1.5)
    traj = circle_trajectory(mesh, INTR, cfg, name=which)
    check_in_free_space(traj, mesh, cfg)
    p = traj.positions
    rects = [(0, 0, 6, 5)] if which == "box" else L_RECTS
    assert in_rects(p, rects, margin=cfg.min_clearance - 1e-4).all()  # inside the room, off its walls
    if which == "box":
        assert not in_boxes(p, BOX_OBSTACLES, margin=cfg.min_clearance - 1e-4).any()  # in no obstacle, off its faces
    assert np.all(np.diff(traj.angles) > 0)  # counter-clockwise, no duplicate


def check_look_directions(traj: Trajectory):
    """Forward in xy is the look mode's direction turned by the recorded yaw offset and jitter."""
    p, f = traj.positions, traj.forward
    to_c = traj.center[:2] - p[:, :2]
    to_c /= np.linalg.norm(to_c, axis=1, keepdims=True)
    expected = {"center": to_c, "outward": -to_c, "along": np.stack([to_c[:, 1], -to_c[:, 0]], 1)}[traj.look]
    a = np.radians(traj.yaw_offsets_deg + traj.yaw_jitter_deg)
    exp = np.stack([np.cos(a) * expected[:, 0] - np.sin(a) * expected[:, 1],
                    np.sin(a) * expected[:, 0] + np.cos(a) * expected[:, 1]], 1)
    fxy = f[:, :2] / np.linalg.norm(f[:, :2], axis=1, keepdims=True)
    np.testing.assert_allclose(fxy, exp, atol=1e-9)


def test_look_modes_and_pitch():
    mesh = box_room()
    for look in ("center", "outward", "along"):
        traj = circle_trajectory(mesh, INTR, CircleConfig(num_views=16, look=look, pitch_deg=-10.0))
        p, f = traj.positions, traj.forward
        assert traj.look == look
        check_look_directions(traj)
        assert (traj.yaw_jitter_deg == 0).all()
        assert (traj.yaw_offsets_deg == 0).mean() >= 0.75
        np.testing.assert_allclose(f[:, 2], math.sin(math.radians(-10.0)), atol=1e-12)
        np.testing.assert_allclose(traj.c2w_opencv[:, 2, 0], 0.0, atol=1e-12)  # camera x is level: no roll
        if look == "along":  # travel is counter-clockwise: forward x radial has +z
            radial = p[:, :2] - traj.center[:2]
            assert (radial[:, 0] * f[:, 1] - radial[:, 1] * f[:, 0] > 0).all()


def test_explicit_radius_and_auto_radius():
    empty = room([(0, 0, 6, 5)], [(0, 0), (6, 0), (6, 5), (0, 5)], 3.0)
    traj = circle_trajectory(empty, INTR, CircleConfig(num_views=12, radius=1.0, look="center"))
    np.testing.assert_allclose(traj.radii, 1.0, atol=1e-9)
    np.testing.assert_allclose(traj.center, [3.0, 2.5, 1.5], atol=1e-5)
    np.testing.assert_allclose(traj.angles, np.arange(12) * 2 * math.pi / 12, atol=1e-9)
    # auto: the largest radius (search step 0.05 m down from the half-extent, 3 m) where >= 75% of the circle is
    # at least 0.2 m from the walls; computed here from the rectangle [0.2, 5.8] x [0.2, 4.8] directly
    cfg = CircleConfig(num_views=12)
    a = 2 * math.pi * np.arange(72) / 72
    r = next(r for r in np.arange(3.0, 0.3 - 1e-9, -0.05)
             if np.mean((np.abs(r * np.cos(a)) <= 2.8) & (np.abs(r * np.sin(a)) <= 2.3)) >= 0.75)
    traj = circle_trajectory(empty, INTR, cfg)
    assert traj.radius == pytest.approx(r, abs=0.051)
    assert 2.3 < traj.radius < 2.8  # larger than the short half-width: some views moved inward
    assert (traj.radii < traj.radius - 1e-6).any()
    check_in_free_space(traj, empty, cfg)


def test_near_surface_views_are_replaced():
    # an empty 8 x 8 room with a pillar just inside the circle at angle 0: the camera there, looking at the
    # centre, would see the pillar's face 0.35 m ahead over most of its image
    R = 2.5
    pillar = ((4 + R - 0.35 - 0.8, 4 - 0.4, 0.0), (4 + R - 0.35, 4 + 0.4, 3.0))
    mesh = room([(0, 0, 8, 8)], [(0, 0), (8, 0), (8, 8), (0, 8)], 3.0, [pillar])
    off = CircleConfig(num_views=12, radius=R, pitch_deg=0.0, max_near_fraction=1.0)
    on = CircleConfig(num_views=12, radius=R, pitch_deg=0.0)
    blind = circle_trajectory(mesh, INTR, off)
    fs = FreeSpace.from_mesh(mesh)
    small = INTR.resized(64, 48)
    near = lambda c2w: ((fs.planar_depth(small, c2w) > 0) & (fs.planar_depth(small, c2w) < 0.5)).mean(axis=(1, 2))
    assert near(blind.c2w_opencv)[0] > 0.5  # the construction works: the view at angle 0 sees mostly pillar
    traj = circle_trajectory(mesh, INTR, on)
    check_in_free_space(traj, mesh, on)
    assert (near(traj.c2w_opencv) <= 0.5 + 0.05).all()  # re-measured at another resolution
    assert near(traj.c2w_opencv)[0] < near(blind.c2w_opencv)[0] - 0.2
    assert not np.allclose(traj.c2w_opencv[0], blind.c2w_opencv[0])  # replaced ...
    np.testing.assert_allclose(traj.c2w_opencv[1:], blind.c2w_opencv[1:])  # ... and only that one


def test_same_seed_same_trajectory():
    mesh = box_room()
    cfg = CircleConfig(num_views=12, yaw_jitter_deg=5.0, pitch_jitter_deg=3.0, seed=7)
    a, b = circle_trajectory(mesh, INTR, cfg), circle_trajectory(mesh, INTR, cfg)
    np.testing.assert_array_equal(a.c2w_opencv, b.c2w_opencv)
    c = circle_trajectory(mesh, INTR, CircleConfig(num_views=12, yaw_jitter_deg=5.0, pitch_jitter_deg=3.0, seed=8))
    assert not np.allclose(a.c2w_opencv, c.c2w_opencv)
    assert np.abs(a.yaw_jitter_deg).max() <= 5.0 and np.abs(a.yaw_jitter_deg).max() > 0.5
    assert np.abs(a.pitch_deg + 10.0).max() <= 3.0
    np.testing.assert_allclose(np.degrees(np.arcsin(a.forward[:, 2])), a.pitch_deg, atol=1e-9)
    check_look_directions(a)  # the recorded jitter is the one applied


def test_impossible_scenes_raise():
    low = room([(0, 0, 4, 4)], [(0, 0), (4, 0), (4, 4), (0, 4)], 1.0)  # the ceiling is below camera height
    with pytest.raises(ValueError, match=r"scene 'low'.*no free point at camera height"):
        circle_trajectory(low, INTR, CircleConfig(num_views=8), name="low")
    solid = quads_mesh([(box_quads((0, 0, 0), (4, 4, 3)), 10)])  # only a closed block: no inside anywhere
    with pytest.raises(ValueError, match="scene 'solid'"):
        circle_trajectory(solid, INTR, CircleConfig(num_views=8), name="solid")
    # a corridor too narrow for 60 views that each see less than half their image closer than 0.5 m
    with pytest.raises(ValueError, match=r"scene 'corridor': found only \d+ of 60 valid views"):
        corridor = room([(0, 0, 0.7, 6)], [(0, 0), (0.7, 0), (0.7, 6), (0, 6)], 2.5)
        circle_trajectory(corridor, INTR, CircleConfig(num_views=60, radius=2.5), name="corridor")


def test_generated_scenes_stay_in_free_space():
    """20 procedural rooms (every room type, rectangular and L-shaped), at low density, 12 views each."""
    from viewseg.scenes.synth.generate import generate_scene

    cfg = CircleConfig(num_views=12)
    for index in range(20):
        scene = generate_scene(seed=0, index=index, faces_target=1000)  # as coarse as the generator goes
        traj = circle_trajectory(scene, INTR, cfg)
        assert traj.scene_name == scene.name
        check_in_free_space(traj, scene.semantic_mesh, cfg)
        check_look_directions(traj)
        # inside no object: the camera is outside every object's oriented box that leaves room to stand in
        for o in scene.info.objects:
            if o.class_name in ("wall", "floor", "ceiling") or max(o.sizes) == 0:
                continue
            q = np.array(o.rotation)  # [x, y, z, w], a yaw only
            yaw = 2 * math.atan2(q[2], q[3])
            R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
            local = (traj.positions - np.array(o.center)) @ R  # world -> box frame
            inside = np.all(np.abs(local) < np.array(o.sizes) / 2, axis=1)
            assert not inside.any(), (scene.name, o.class_name)
