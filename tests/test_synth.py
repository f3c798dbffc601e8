"""Tests of the procedural room generator (``viewseg.scenes.synth``), its CLI and the preview.

Scenes are generated at low density (``faces_target`` of a few thousand quads) so the whole file runs in
seconds; one test builds a 300 k-quad scene to check the face-count logic.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from PIL import Image

from viewseg.labelmaps.replica import REPLICA_CLASS_IDS
from viewseg.scenes import load_replica_scene, write_replica_scene
from viewseg.scenes.cli import main as cli_main
from viewseg.scenes.preview import write_preview
from viewseg.scenes.synth import (
    ROOM_TYPES,
    build_scene,
    choose_cell,
    count_faces,
    generate_dataset,
    generate_scene,
    plan_scene,
)

LOW = 6000  # quads: low density keeps the tests fast
COVERAGE_SEEDS = range(10)


@pytest.fixture(scope="module")
def built():
    """One low-density scene per room type: {seed: (plan, scene)} (seeds 0..5 cycle through the types)."""
    out = {}
    for seed in range(len(ROOM_TYPES)):
        plan = plan_scene(seed, 0)
        out[seed] = (plan, build_scene(plan, choose_cell(plan, LOW)))
    return out


@pytest.fixture(scope="module")
def plans():
    return {seed: plan_scene(seed, 0) for seed in COVERAGE_SEEDS}


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ------------------------------------------------------------------------------------------------ files


def test_written_scene_loads_back_identical(tmp_path, built):
    plan, scene = built[3]
    write_replica_scene(tmp_path / "s", scene)
    back = load_replica_scene(tmp_path / "s")
    for a, b in ((scene.mesh, back.mesh), (scene.semantic_mesh, back.semantic_mesh)):
        for f in ("vertices", "normals", "colors", "faces"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert np.array_equal(scene.semantic_mesh.object_ids, back.semantic_mesh.object_ids)
    assert back.info.objects == scene.info.objects
    assert back.info.id_to_label == scene.info.id_to_label


def test_same_seed_is_byte_identical_and_other_seed_differs(tmp_path):
    kw = dict(num_scenes=2, faces_target=LOW, progress=False)
    generate_dataset(tmp_path / "a", seed=7, preview=True, **kw)
    generate_dataset(tmp_path / "b", seed=7, preview=True, **kw)
    generate_dataset(tmp_path / "c", seed=8, preview=False, **kw)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert Path("scenes.json") in files and Path("synth_001/preview.png") in files
    assert len(files) == 1 + 2 * 4
    for f in files:
        assert _sha(tmp_path / "a" / f) == _sha(tmp_path / "b" / f), f
    for f in ("synth_000/mesh.ply", "synth_000/habitat/mesh_semantic.ply", "synth_001/habitat/info_semantic.json"):
        assert _sha(tmp_path / "a" / f) != _sha(tmp_path / "c" / f), f


# ------------------------------------------------------------------------------------------------ semantics


def test_instances_and_classes_are_consistent(built):
    for plan, scene in built.values():
        m, sm, info = scene.mesh, scene.semantic_mesh, scene.info
        assert m.faces.shape[1] == 4 and m.faces.dtype == np.int64  # all quads, like Replica
        assert np.array_equal(m.vertices, sm.vertices) and np.array_equal(m.faces, sm.faces)
        ids = [o.id for o in info.objects]
        assert len(ids) == len(set(ids)) and min(ids) >= 1 and max(ids) < 2**16
        assert set(np.unique(sm.object_ids)) == set(ids)  # every face's id has an object, every object has faces
        for o in info.objects:
            assert o.class_id == REPLICA_CLASS_IDS[o.class_name]
            assert info.id_to_label[o.id] == o.class_id
        assert info.id_to_label[0] == -2
        assert len(info.objects) == len(plan.objects)
        names = {o.class_name for o in info.objects}
        assert {"floor", "wall", "ceiling", "door"} <= names


def test_class_coverage_over_ten_seeds(plans):
    classes = set().union(*({o.class_name for o in p.objects} for p in plans.values()))
    assert len(classes) >= 30, sorted(classes)
    must = {"bed", "pillow", "nightstand", "lamp", "sofa", "cushion", "chair", "table", "desk", "shelf", "book",
            "tv-screen", "picture", "indoor-plant", "sink", "toilet", "refrigerator", "countertop", "base-cabinet",
            "wall-cabinet", "window", "door", "vase", "box", "bin", "switch", "wall-plug"}
    assert must <= classes, sorted(must - classes)


def test_every_room_type_has_its_furniture(plans):
    assert {plans[s].room_type for s in range(len(ROOM_TYPES))} == set(ROOM_TYPES)
    signature = {"bedroom": "bed", "living_room": "sofa", "office": "desk", "kitchen": "countertop",
                 "dining_room": "table", "bathroom": "toilet"}
    for rt, cls in signature.items():
        plan = plan_scene(11, 0, room_type=rt)
        assert plan.room_type == rt
        assert cls in {o.class_name for o in plan.objects}, rt


# ------------------------------------------------------------------------------------------------ geometry


def test_room_sizes_and_footprints():
    shapes = set()
    for seed in range(18):
        room = plan_scene(seed, 0).room
        sx, sy = room.extent
        assert 3.0 <= sx <= 9.0 and 3.0 <= sy <= 9.0, (seed, room.extent)
        assert 2.4 <= room.height <= 3.2
        poly = np.asarray(room.polygon)
        x, y = poly[:, 0], poly[:, 1]
        area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        assert area > 0  # counter-clockwise
        rect_area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in room.rects)
        assert math.isclose(area, rect_area, rel_tol=1e-9)
        shapes.add(len(poly))
        assert any(o.kind == "door" for o in room.openings)
    assert shapes == {4, 6}  # rectangles and L-shapes


def _yaw_of(q) -> float:
    x, y, z, w = q
    assert abs(x) < 1e-9 and abs(y) < 1e-9  # boxes only turn about +Z
    return 2 * math.atan2(z, w)


def _overlap(a, b, tol: float = 1e-3) -> bool:
    """Independent separating-axis test of two yaw-only boxes (centre, sizes, quaternion), by corner projection."""
    (ca, sa, qa), (cb, sb, qb) = a, b
    if min(ca[2] + sa[2] / 2, cb[2] + sb[2] / 2) - max(ca[2] - sa[2] / 2, cb[2] - sb[2] / 2) <= tol:
        return False

    def corners(c, s, q):
        t = _yaw_of(q)
        r = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        loc = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.asarray(s[:2]) / 2
        return loc @ r.T + np.asarray(c[:2])

    pa, pb = corners(ca, sa, qa), corners(cb, sb, qb)
    for poly in (pa, pb):
        for k in range(4):
            e = poly[(k + 1) % 4] - poly[k]
            n = np.array([-e[1], e[0]]) / max(np.linalg.norm(e), 1e-12)
            a_, b_ = pa @ n, pb @ n
            if min(a_.max(), b_.max()) - max(a_.min(), b_.min()) <= tol:
                return False
    return True


def test_no_furniture_interpenetrates(built):
    for plan, scene in built.values():
        boxes = {o.id: (o.center, o.sizes, o.rotation) for o in scene.info.objects}
        objs = plan.objects

        def ancestors(i):
            out = set()
            while i is not None:
                out.add(i)
                i = objs[i].parent
            return out

        solid = [i for i, o in enumerate(objs) if o.mount in ("floor", "wall", "ceiling")]
        openings = [i for i, o in enumerate(objs) if o.kind in ("door", "window")]
        assert len(solid) > 5
        for i, j in itertools.combinations(solid + openings, 2):
            assert not _overlap(boxes[i + 1], boxes[j + 1]), (plan.room_type, objs[i].kind, objs[j].kind)
        on = [i for i, o in enumerate(objs) if o.mount == "on"]
        for i in on:  # supported things touch their support only
            for j in solid + on:
                if j != i and j not in ancestors(i) and i not in ancestors(j):
                    assert not _overlap(boxes[i + 1], boxes[j + 1]), (plan.room_type, objs[i].kind, objs[j].kind)
        for i in solid + on:  # inside the room
            c, s, _ = boxes[i + 1]
            assert c[2] - s[2] / 2 >= -1e-6 and c[2] + s[2] / 2 <= plan.room.height + 1e-6


def test_rooms_are_closed(built):
    rng = np.random.default_rng(0)
    for plan, scene in built.values():
        tris, _ = scene.mesh.triangles()
        rc = o3d.t.geometry.RaycastingScene()
        rc.add_triangles(o3d.core.Tensor(scene.mesh.vertices), o3d.core.Tensor(tris.astype(np.uint32)))
        for x0, y0, x1, y1 in plan.room.rects:
            for _ in range(2):
                p = np.array([rng.uniform(x0 + 0.5, x1 - 0.5), rng.uniform(y0 + 0.5, y1 - 0.5), rng.uniform(1.3, 2.1)])
                d = rng.normal(size=(2000, 3))
                rays = np.concatenate([np.broadcast_to(p, d.shape), d / np.linalg.norm(d, axis=1, keepdims=True)], 1)
                t = rc.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
                assert np.isfinite(t).all(), (plan.room_type, int((~np.isfinite(t)).sum()))


def test_normals_and_winding(built):
    for plan, scene in built.values():
        m = scene.mesh
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
        v = m.vertices[m.faces].astype(np.float64)  # (F, 4, 3)
        fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]) + np.cross(v[:, 2] - v[:, 0], v[:, 3] - v[:, 0])
        vn = m.normals[m.faces].mean(axis=1)
        big = np.linalg.norm(fn, axis=1) > 1e-10
        agree = np.einsum("ij,ij->i", fn[big], vn[big]) > 0
        assert agree.mean() > 0.999, plan.room_type
        ids = scene.semantic_mesh.object_ids
        by_class = {o.id: o.class_name for o in scene.info.objects}
        cls = np.array([by_class[i] for i in ids])
        centre = v.mean(axis=1)
        fnorm = vn / np.linalg.norm(vn, axis=1, keepdims=True)
        assert (fnorm[cls == "floor", 2] > 0.99).all() and (fnorm[cls == "ceiling", 2] < -0.99).all()
        walls = (cls == "wall") & (np.abs(fnorm[:, 2]) < 0.1)
        ahead = plan.room.contains((centre[walls] + 0.05 * fnorm[walls])[:, :2])
        behind = plan.room.contains((centre[walls] - 0.05 * fnorm[walls])[:, :2])
        assert ahead.mean() > 0.6  # wall faces (not the reveals behind them) face into the room
        assert not (behind & ~ahead).any()  # no wall face looks out of the room


def test_vertex_colours_carry_texture(built):
    plan, scene = built[0]
    ids = scene.semantic_mesh.object_ids
    floor = next(o.id for o in scene.info.objects if o.class_name == "floor")
    verts = np.unique(scene.mesh.faces[ids == floor])
    assert scene.mesh.colors[verts].astype(float).std(axis=0).max() > 4.0  # texture + shading, not flat
    means = {}
    for o in scene.info.objects:
        vv = np.unique(scene.mesh.faces[ids == o.id])
        means[o.id] = scene.mesh.colors[vv].astype(float).mean(axis=0)
    assert len({tuple(np.round(c)) for c in means.values()}) > 0.8 * len(means)  # instances look different


def test_faces_target_reaches_the_target():
    plan = plan_scene(5, 0)  # a bathroom: the smallest room, so nearly all quads come from subdivision
    cell = choose_cell(plan, 300_000)
    assert 300_000 <= count_faces(plan, cell) <= 1.1 * 300_000
    scene = build_scene(plan, cell)
    assert scene.mesh.num_faces == count_faces(plan, cell) >= 300_000
    assert count_faces(plan_scene(1, 0), choose_cell(plan_scene(1, 0), 1_000_000)) >= 1_000_000
    default = generate_scene(5, 0, faces_target=None).mesh.num_faces
    assert 50_000 <= default <= 400_000


# ------------------------------------------------------------------------------------------------ CLI, preview


def test_cli_help_lists_every_option(capsys):
    with pytest.raises(SystemExit) as e:
        cli_main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for opt in ("--out", "--num-scenes", "--seed", "--faces", "--room-types", "--preview", "--no-preview"):
        assert opt in text
    script = Path(sys.executable).with_name("viewseg-synth")
    if script.exists():  # the console entry point, as installed
        res = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
        assert res.returncode == 0 and "--num-scenes" in res.stdout


def test_cli_tiny_run_writes_index(tmp_path, capsys):
    out = tmp_path / "ds"
    assert cli_main(["--out", str(out), "--num-scenes", "2", "--seed", "3", "--faces", "3000", "--no-preview",
                     "--room-types", "bathroom", "office"]) == 0
    printed = capsys.readouterr().out
    assert "synth_001" in printed and "distinct classes" in printed
    index = json.loads((out / "scenes.json").read_text())
    assert [s["name"] for s in index["scenes"]] == ["synth_000", "synth_001"]
    assert {s["room_type"] for s in index["scenes"]} == {"bathroom", "office"}
    for s in index["scenes"]:
        assert {"room_type", "seed", "size", "num_faces", "num_objects", "classes"} <= set(s)
        scene = load_replica_scene(out / s["name"])
        assert scene.mesh.num_faces == s["num_faces"] and len(scene.info.objects) == s["num_objects"]
        assert not (out / s["name"] / "preview.png").exists()


def test_preview_png(tmp_path, built):
    _, scene = built[2]
    write_replica_scene(tmp_path / "s", scene)
    png = write_preview(tmp_path / "s", tmp_path / "s" / "preview.png")
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[0] > 500 and img.shape[1] > 900
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 1000  # actual pictures, not a blank canvas
