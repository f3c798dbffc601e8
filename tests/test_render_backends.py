"""The exact EGL rasteriser against the ray-cast reference, on hand-built meshes."""

import numpy as np
import pytest

from viewseg.render import RenderMesh, make_renderer
from viewseg.render.egl import opencv_projection
from viewseg.scenes.types import Mesh
from viewseg.core.camera import Intrinsics, look_at_opencv, project_points


def box_quads(lo, hi, n):
    """Quads of an axis-aligned box surface, each face split into n x n cells. Returns (V, F)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    verts, faces = [], []
    for axis in range(3):
        for side in (0, 1):
            a, b = [i for i in range(3) if i != axis]
            g = np.linspace(0, 1, n + 1)
            uu, vv = np.meshgrid(g, g, indexing="ij")
            p = np.zeros(uu.shape + (3,))
            p[..., axis] = hi[axis] if side else lo[axis]
            p[..., a] = lo[a] + uu * (hi[a] - lo[a])
            p[..., b] = lo[b] + vv * (hi[b] - lo[b])
            base = sum(len(v) for v in verts)
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + base
            q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
            verts.append(p.reshape(-1, 3))
            faces.append(q)
    return np.concatenate(verts), np.concatenate(faces)


@pytest.fixture(scope="module")
def room_mesh():
    rng = np.random.default_rng(0)
    parts = [box_quads([-3, -2.5, 0], [3, 2.5, 3], 12)]
    for _ in range(12):
        lo = rng.uniform([-2.5, -2, 0], [2, 1.5, 2])
        parts.append(box_quads(lo, lo + rng.uniform(0.2, 0.9, 3), 3))
    V, F, ids, off = [], [], [], 0
    for k, (v, f) in enumerate(parts):
        V.append(v)
        F.append(f + off)
        ids.append(np.full(len(f), 10 + k))
        off += len(v)
    V = np.concatenate(V).astype(np.float32)
    mesh = Mesh(
        vertices=V,
        colors=rng.integers(0, 256, (len(V), 3)).astype(np.uint8),
        faces=np.concatenate(F),
        object_ids=np.concatenate(ids),
    )
    return RenderMesh.from_mesh(mesh)


@pytest.fixture(scope="module")
def renderers(room_mesh):
    fast, ref = make_renderer("pyrender"), make_renderer("raycast")
    fast.set_mesh(room_mesh)
    ref.set_mesh(room_mesh)
    yield fast, ref
    fast.close()
    ref.close()


CAMERAS = [
    ([0.3, -1.0, 1.5], [2.0, 1.0, 1.2]),
    ([-2.0, 2.0, 2.5], [1.0, -1.0, 0.5]),
    ([0.0, 0.0, 1.0], [0.0, 0.1, 3.0]),  # looking almost straight up at the ceiling
]


@pytest.mark.parametrize("eye,target", CAMERAS)
def test_rasteriser_agrees_with_raycast_reference(renderers, room_mesh, eye, target):
    fast, ref = renderers
    intr = Intrinsics(160, 120, 130.0, 125.0, 83.0, 57.5)  # asymmetric on purpose
    c2w = look_at_opencv(eye, target)
    a, b = fast.render(intr, c2w), ref.render(intr, c2w)
    assert a.rgb.shape == (120, 160, 3) and a.instance.shape == (120, 160) and a.depth.dtype == np.float32
    assert a.hit.all() and b.hit.all()  # closed room
    assert (a.instance == b.instance).mean() >= 0.995
    valid_ids = set(room_mesh.tri_instance.tolist())
    assert set(np.unique(a.instance).tolist()) <= valid_ids  # never a blended, non-existent id
    same = a.triangle == b.triangle
    assert same.mean() >= 0.99
    assert np.median(np.abs(a.depth - b.depth)) < 1e-3
    assert np.abs(a.rgb.astype(int) - b.rgb.astype(int))[same].max() <= 2


def test_nothing_hit_gives_zero(renderers):
    fast, ref = renderers
    intr = Intrinsics.from_hfov(32, 24, 60)
    c2w = look_at_opencv([0, -20, 1.5], [0, -30, 1.5])  # outside the room, looking away
    for r in (fast, ref):
        v = r.render(intr, c2w)
        assert not v.hit.any() and (v.depth == 0).all() and (v.instance == 0).all() and (v.triangle == -1).all()


@pytest.mark.parametrize("backend", ["pyrender", "raycast"])
def test_image_orientation_matches_projection(backend):
    """A small box up and to the left of the view centre appears exactly where the camera module projects it."""
    v, f = box_quads([0, 0, 0], [0.2, 0.2, 0.2], 1)
    centre = np.array([-0.6, 3.0, 2.1])  # camera looks along +Y from z = 1.5: left is -X, up is +Z
    mesh = Mesh(vertices=(v - 0.1 + centre).astype(np.float32), colors=np.full((len(v), 3), 200, np.uint8),
                faces=f, object_ids=np.full(len(f), 7))
    intr = Intrinsics.from_hfov(200, 150, 70)
    c2w = look_at_opencv([0, 0, 1.5], [0, 3, 1.5])
    with make_renderer(backend) as r:
        r.set_mesh(RenderMesh.from_mesh(mesh))
        view = r.render(intr, c2w)
    uv, z = project_points(centre, intr, c2w)
    j, i = int(uv[0]), int(uv[1])
    assert j < 100 and i < 75  # upper-left quadrant
    assert view.instance[i, j] == 7
    assert view.depth[i, j] == pytest.approx(z - 0.1, abs=1e-3)  # the box's near face
    assert view.instance[150 - 1 - i, j] == 0 and view.instance[i, 200 - 1 - j] == 0  # not mirrored


def test_projection_matrix_maps_pixel_centres():
    intr = Intrinsics(64, 48, 50.0, 55.0, 30.0, 20.0)
    P = opencv_projection(intr, 0.1, 10.0)
    X = np.array([0.3, -0.2, 2.0, 1.0])
    clip = P @ X
    ndc = clip[:3] / clip[3]
    u, v = 50 * 0.3 / 2 + 30, 55 * -0.2 / 2 + 20
    np.testing.assert_allclose(ndc[:2], [2 * u / 64 - 1, 2 * v / 48 - 1], rtol=1e-6)
    assert -1 < ndc[2] < 1


def test_unknown_backend():
    with pytest.raises(ValueError, match="unknown render backend"):
        make_renderer("blender")


def test_generated_scene_labels_agree_with_reference_except_on_edges(tiny_scene_dir):
    """The issue's bar: >= 99.5% of pixels agree, disagreements only at instance edges, no invalid id, depth < 1 mm."""
    from viewseg.scenes.replica_io import load_semantic_mesh
    from viewseg.trajectories.circle import CircleConfig, circle_trajectory

    mesh, info = load_semantic_mesh(tiny_scene_dir)
    rmesh = RenderMesh.from_mesh(mesh)
    intr = Intrinsics.from_hfov(256, 192, 60.0)
    poses = circle_trajectory(rmesh, intr, CircleConfig(num_views=6)).c2w_opencv
    known_ids = {o.id for o in info.objects}
    with make_renderer("pyrender") as fast, make_renderer("raycast") as ref:
        fast.set_mesh(rmesh)
        ref.set_mesh(rmesh)
        for c2w in poses:
            a, b = fast.render(intr, c2w), ref.render(intr, c2w)
            assert (a.instance == b.instance).mean() >= 0.995
            assert set(np.unique(a.instance[a.hit]).tolist()) <= known_ids
            # every disagreement sits on an edge of the reference's instance image (a 4-neighbour differs)
            inst = np.pad(b.instance.astype(np.int64), 1, mode="edge")
            edge = np.zeros(b.instance.shape, bool)
            for di, dj in ((0, 1), (2, 1), (1, 0), (1, 2)):
                edge |= inst[di:di + 192, dj:dj + 256] != b.instance
            assert not ((a.instance != b.instance) & ~edge).any()
            both = a.hit & b.hit
            assert np.median(np.abs(a.depth - b.depth)[both]) < 1e-3
