"""Replica scene-folder I/O: PLY reader/writer and info_semantic.json, on tiny hand-made files."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import plyfile
import pytest
import trimesh

from viewseg.scenes import (
    Mesh,
    ReplicaScene,
    SceneFormatError,
    SemanticObject,
    load_replica_scene,
    load_semantic_mesh,
    make_semantic_info,
    read_ply,
    read_semantic_info,
    replica_classes,
    write_ply,
    write_replica_scene,
    write_semantic_info,
)
from viewseg.core import io as core_io

# ----------------------------------------------------------------------------------------------- fixtures

# Two quads sharing an edge, 6 vertices, in the z = 0 plane.
VERTS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]], np.float32)
NORMALS = np.tile(np.array([0, 0, 1], np.float32), (6, 1))
COLORS = np.array([[10, 20, 30], [40, 50, 60], [70, 80, 90], [100, 110, 120], [130, 140, 150], [160, 170, 180]],
                  np.uint8)
ALPHA = np.array([255, 254, 253, 0, 1, 2], np.uint8)
QUADS = np.array([[0, 1, 2, 3], [1, 4, 5, 2]], np.int64)
IDS = np.array([5, 7], np.int64)

REPLICA_HEADER = [
    "ply",
    "format binary_little_endian 1.0",
    "element vertex 6",
    "property float x",
    "property float y",
    "property float z",
    "property float nx",
    "property float ny",
    "property float nz",
    "property uchar red",
    "property uchar green",
    "property uchar blue",
    "element face 2",
    "property list uchar int vertex_indices",
    "property int object_id",
    "end_header",
]


def quad_mesh(object_ids=IDS, alpha=None) -> Mesh:
    return Mesh(vertices=VERTS.copy(), colors=COLORS.copy(), faces=QUADS.copy(), normals=NORMALS.copy(),
                alpha=alpha, object_ids=object_ids)


def assert_mesh_equal(a: Mesh, b: Mesh) -> None:
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.colors, b.colors)
    np.testing.assert_array_equal(a.faces, b.faces)
    for name in ("normals", "alpha", "object_ids"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y)


_STRUCT = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h", "ushort": "H",
           "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I", "float": "f", "float32": "f",
           "double": "d", "float64": "d"}


def ply_bytes(fmt: str, elements: list, trailer: bytes = b"") -> bytes:
    """Hand-written PLY, independent of the code under test.

    ``elements``: ``[(name, props, rows)]``; a prop is ``("float", "x")`` or ``("list", "uchar", "int", name)``;
    a row is a tuple with one value per prop (a sequence for a list prop).
    """
    head = ["ply", f"format {fmt} 1.0", "comment made by hand"]
    for name, props, rows in elements:
        head.append(f"element {name} {len(rows)}")
        head += [f"property {' '.join(p)}" for p in props]
    head.append("end_header")
    out = ("\n".join(head) + "\n").encode("ascii")
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    for _, props, rows in elements:
        for row in rows:
            if order is None:
                tokens = []
                for p, v in zip(props, row):
                    tokens += [str(len(v))] + [str(x) for x in v] if p[0] == "list" else [str(v)]
                out += (" ".join(tokens) + "\n").encode("ascii")
            else:
                for p, v in zip(props, row):
                    if p[0] == "list":
                        out += struct.pack(order + _STRUCT[p[1]], len(v))
                        out += struct.pack(order + _STRUCT[p[2]] * len(v), *v)
                    else:
                        out += struct.pack(order + _STRUCT[p[0]], v)
    return out + trailer


VERTEX_PROPS = [("float", c) for c in ("x", "y", "z", "nx", "ny", "nz")]
VERTEX_PROPS += [("uchar", c) for c in ("red", "green", "blue")]
FACE_PROPS = [("list", "uchar", "int", "vertex_indices"), ("int", "object_id")]


def vertex_rows(verts=VERTS):
    return [tuple(float(x) for x in v) + tuple(float(x) for x in n) + tuple(int(x) for x in c)
            for v, n, c in zip(verts, NORMALS, COLORS)]


def face_rows(faces=QUADS, ids=IDS):
    return [(list(map(int, f)), int(i)) for f, i in zip(faces, ids)]


def replica_like(fmt="binary_little_endian", verts=VERTS, faces=QUADS, ids=IDS, trailer=b"") -> bytes:
    return ply_bytes(fmt, [("vertex", VERTEX_PROPS, vertex_rows(verts)), ("face", FACE_PROPS, face_rows(faces, ids))],
                     trailer)


def write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


# ----------------------------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("object_ids", [IDS, None], ids=["semantic", "plain"])
def test_round_trip(tmp_path, object_ids):
    mesh = quad_mesh(object_ids)
    write_ply(tmp_path / "m.ply", mesh)
    assert_mesh_equal(read_ply(tmp_path / "m.ply"), mesh)


def test_round_trip_triangles_and_alpha(tmp_path):
    tris = Mesh(vertices=VERTS, colors=COLORS, faces=np.array([[0, 1, 2], [2, 3, 0], [1, 4, 5]]), normals=NORMALS,
                alpha=ALPHA, object_ids=np.array([1, 2, 3]))
    write_ply(tmp_path / "t.ply", tris)
    assert_mesh_equal(read_ply(tmp_path / "t.ply"), tris)


def test_written_header_is_replica_layout_line_by_line(tmp_path):
    write_ply(tmp_path / "s.ply", quad_mesh())
    write_ply(tmp_path / "a.ply", quad_mesh(None, alpha=ALPHA))
    header = (tmp_path / "s.ply").read_bytes().split(b"end_header\n")[0].decode().splitlines() + ["end_header"]
    assert header == REPLICA_HEADER
    header = (tmp_path / "a.ply").read_bytes().split(b"end_header\n")[0].decode().splitlines() + ["end_header"]
    expected = REPLICA_HEADER[:12] + ["property uchar alpha"] + REPLICA_HEADER[12:14] + ["end_header"]
    assert header == expected
    # Binary body right after the header: 6 * 27 vertex bytes + 2 * (1 + 16 + 4) face bytes.
    body = (tmp_path / "s.ply").read_bytes().split(b"end_header\n", 1)[1]
    assert len(body) == 6 * 27 + 2 * 21


def test_written_file_loads_in_plyfile(tmp_path):
    write_ply(tmp_path / "s.ply", quad_mesh(alpha=ALPHA))
    data = plyfile.PlyData.read(str(tmp_path / "s.ply"))
    v, f = data["vertex"], data["face"]
    assert [p.name for p in v.properties] == ["x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "alpha"]
    np.testing.assert_array_equal(np.stack([v["x"], v["y"], v["z"]], 1), VERTS)
    np.testing.assert_array_equal(np.stack([v["red"], v["green"], v["blue"]], 1), COLORS)
    np.testing.assert_array_equal(v["alpha"], ALPHA)
    np.testing.assert_array_equal(np.stack(f["vertex_indices"]), QUADS)
    np.testing.assert_array_equal(f["object_id"], IDS)
    assert data.text is False and data.byte_order == "<"


@pytest.mark.parametrize("object_ids", [IDS, None], ids=["semantic", "plain"])
def test_written_file_loads_in_trimesh(tmp_path, object_ids):
    write_ply(tmp_path / "m.ply", quad_mesh(object_ids))
    tm = trimesh.load(tmp_path / "m.ply", process=False)
    assert len(tm.vertices) == 6 and len(tm.faces) == 4
    np.testing.assert_array_equal(tm.vertices, VERTS)
    # trimesh splits quad i = [a, b, c, d] into face i = [a, b, c] and face F + i = [c, d, a]
    np.testing.assert_array_equal(tm.faces, [[0, 1, 2], [1, 4, 5], [2, 3, 0], [5, 2, 1]])


def test_quads_split_into_triangles_keep_ids(tmp_path):
    write(tmp_path, "q.ply", replica_like())
    tris, ids = read_ply(tmp_path / "q.ply").triangles()
    np.testing.assert_array_equal(tris, [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    np.testing.assert_array_equal(ids, [5, 5, 7, 7])


def test_writer_computes_normals_when_missing(tmp_path):
    mesh = Mesh(vertices=VERTS, colors=COLORS, faces=QUADS)
    write_ply(tmp_path / "n.ply", mesh)
    np.testing.assert_allclose(read_ply(tmp_path / "n.ply").normals, NORMALS, atol=1e-6)


def test_writer_rejects_bad_mesh(tmp_path):
    with pytest.raises(ValueError, match="outside"):
        write_ply(tmp_path / "x.ply", Mesh(vertices=VERTS, colors=COLORS, faces=QUADS + 10))
    with pytest.raises(ValueError, match="colors"):
        write_ply(tmp_path / "x.ply", Mesh(vertices=VERTS, colors=COLORS[:3], faces=QUADS))
    assert not (tmp_path / "x.ply").exists()


# ----------------------------------------------------------------------------------------------- reader inputs


@pytest.mark.parametrize("fmt", ["ascii", "binary_big_endian", "binary_little_endian"])
def test_hand_written_formats_read_the_same(tmp_path, fmt):
    path = write(tmp_path, "h.ply", replica_like(fmt))
    assert_mesh_equal(read_ply(path), quad_mesh())


@pytest.mark.parametrize("fmt", ["ascii", "binary_big_endian", "binary_little_endian"])
def test_extra_properties_and_unknown_elements_are_skipped(tmp_path, fmt):
    vprops = [("double", "x"), ("double", "y"), ("double", "z"), ("float", "quality"), ("uchar", "red"),
              ("uchar", "green"), ("uchar", "blue"), ("uchar", "alpha"), ("float", "u")]
    vrows = [tuple(map(float, v)) + (0.5,) + tuple(map(int, c)) + (int(a), 0.25)
             for v, c, a in zip(VERTS, COLORS, ALPHA)]
    fprops = [("uchar", "flags"), ("list", "int", "uint", "vertex_index"), ("ushort", "object_id"), ("float", "w")]
    frows = [(9, list(map(int, f)), int(i), 1.5) for f, i in zip(QUADS, IDS)]
    elements = [
        ("material", [("float", "r"), ("int", "k")], [(0.1, 1), (0.2, 2)]),
        ("vertex", vprops, vrows),
        ("edge", [("list", "uchar", "int", "pair"), ("short", "tag")], [([0, 1], 3), ([1, 2, 3], 4)]),
        ("face", fprops, frows),
        ("tail", [("list", "ushort", "double", "vals")], [([1.0, 2.0],), ([],)]),
    ]
    mesh = read_ply(write(tmp_path, "x.ply", ply_bytes(fmt, elements)))
    assert_mesh_equal(mesh, Mesh(vertices=VERTS, colors=COLORS, faces=QUADS, alpha=ALPHA, object_ids=IDS))


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
@pytest.mark.parametrize("ply_type, ids", [
    ("int", [5, -3]), ("int32", [5, 2**31 - 1]), ("uint", [5, 2**32 - 1]), ("uint32", [0, 7]),
    ("short", [-32768, 32767]), ("int16", [5, 7]), ("ushort", [5, 65535]), ("uint16", [0, 7]),
])
def test_object_id_integer_types(tmp_path, fmt, ply_type, ids):
    fprops = [("list", "uchar", "int", "vertex_indices"), (ply_type, "object_id")]
    data = ply_bytes(fmt, [("vertex", VERTEX_PROPS, vertex_rows()), ("face", fprops, face_rows(ids=ids))])
    mesh = read_ply(write(tmp_path, "ids.ply", data))
    assert mesh.object_ids.dtype == np.int64
    np.testing.assert_array_equal(mesh.object_ids, ids)


def test_optional_alpha(tmp_path):
    vprops = VERTEX_PROPS + [("uchar", "alpha")]
    rows = [r + (int(a),) for r, a in zip(vertex_rows(), ALPHA)]
    with_alpha = read_ply(write(tmp_path, "a.ply", ply_bytes("binary_little_endian", [
        ("vertex", vprops, rows), ("face", FACE_PROPS, face_rows())])))
    np.testing.assert_array_equal(with_alpha.alpha, ALPHA)
    np.testing.assert_array_equal(with_alpha.colors, COLORS)
    assert read_ply(write(tmp_path, "b.ply", replica_like())).alpha is None


def test_blank_lines_after_ascii_data_are_tolerated(tmp_path):
    """Trailing data is an error (BAD_PLY below); blank lines at the end of an ASCII file are not data."""
    assert_mesh_equal(read_ply(write(tmp_path, "a.ply", replica_like("ascii", trailer=b"\n  \n"))), quad_mesh())


# ----------------------------------------------------------------------------------------------- bad inputs


def _no_end_header():
    return b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"


def _cut(data: bytes, n: int) -> bytes:
    return data[:-n]


BAD_PLY = {
    "not_ply": (lambda: b"solid cube\nfacet normal 0 0 1\n", "not a ply"),
    "binary_junk": (lambda: bytes(range(256)) * 4, "not a ply"),
    "no_end_header": (_no_end_header, "end_header"),
    "bad_format": (lambda: replica_like().replace(b"binary_little_endian", b"binary_middle_endian"), "format"),
    "bad_property_type": (lambda: replica_like().replace(b"property float x", b"property float128 x"), "property"),
    "property_before_element": (lambda: b"ply\nformat ascii 1.0\nproperty float x\nend_header\n", "property"),
    "no_vertex_element": (lambda: b"ply\nformat ascii 1.0\nelement face 0\nend_header\n", "vertex"),
    "no_color": (lambda: replica_like().replace(b"property uchar red\n", b""), "red"),
    "float_object_id": (lambda: replica_like().replace(b"property int object_id", b"property float object_id"),
                        "object_id"),
    "truncated_vertices": (lambda: replica_like()[:-(2 * 21 + 30)], "truncated"),
    "truncated_faces": (lambda: _cut(replica_like(), 3), "truncated"),
    "truncated_first_face": (lambda: _cut(replica_like(), 2 * 21), "truncated"),
    "truncated_ascii": (lambda: replica_like("ascii").rsplit(b"\n", 2)[0] + b"\n", "truncated"),
    "truncated_big_endian": (lambda: _cut(replica_like("binary_big_endian"), 1), "truncated"),
    "index_out_of_range": (lambda: replica_like(faces=np.array([[0, 1, 2, 3], [1, 4, 6, 2]])), "face 1"),
    "negative_index": (lambda: replica_like(faces=np.array([[0, 1, 2, -1], [1, 4, 5, 2]])), "out of range"),
    "nan_vertex": (lambda: replica_like(verts=np.where(np.arange(18).reshape(6, 3) == 7, np.nan, VERTS)),
                   "non-finite"),
    "inf_vertex_ascii": (lambda: replica_like("ascii", verts=np.where(np.arange(18).reshape(6, 3) == 0, np.inf, VERTS)),
                         "non-finite"),
    "zero_vertices": (lambda: ply_bytes("binary_little_endian", [("vertex", VERTEX_PROPS, []),
                                                                 ("face", FACE_PROPS, face_rows())]), "empty"),
    "zero_faces": (lambda: ply_bytes("binary_little_endian", [("vertex", VERTEX_PROPS, vertex_rows()),
                                                              ("face", FACE_PROPS, [])]), "empty"),
    "pentagon": (lambda: replica_like(faces=[[0, 1, 4, 5, 2], [0, 1, 2, 3, 4]]), "corners"),
    "two_corner_face": (lambda: replica_like("ascii", faces=[[0, 1, 2, 3], [1, 4]]), "corners"),
    "mixed_tri_quad": (lambda: replica_like(faces=[[0, 1, 2, 3], [1, 4, 5]]), "mixed"),
    "mixed_quad_tri_ascii": (lambda: replica_like("ascii", faces=[[0, 1, 2], [1, 4, 5, 2]]), "mixed"),
    "ascii_junk_token": (lambda: replica_like("ascii").replace(b"0.0 0.0 0.0", b"0.0 abc 0.0", 1), "not a number"),
    # The header's counts must match the data: trailing data is an error, a wrong count is named as one.
    "trailing_bytes": (lambda: replica_like(trailer=b"\x00garbage\n"), "9 bytes of trailing data"),
    "trailing_ascii_line": (lambda: replica_like("ascii", trailer=b"1 2 3\n"), "trailing data"),
    "too_few_faces_declared": (lambda: replica_like().replace(b"element face 2", b"element face 1"),
                               "fits 2 faces"),
    "too_few_faces_declared_ascii": (lambda: replica_like("ascii").replace(b"element face 2", b"element face 1"),
                                     "trailing data"),
    "too_few_vertices_declared": (lambda: replica_like().replace(b"element vertex 6", b"element vertex 5"),
                                  "fits 6 vertices"),
    "too_many_vertices_declared": (lambda: replica_like().replace(b"element vertex 6", b"element vertex 7"),
                                   "fits 6 vertices"),
    "too_many_vertices_declared_big_endian": (
        lambda: replica_like("binary_big_endian").replace(b"element vertex 6", b"element vertex 8"), "fits 6 vertices"),
    "wrong_vertex_count_ascii": (lambda: replica_like("ascii").replace(b"element vertex 6", b"element vertex 5"),
                                 "looks like 6 vertices and 2 faces"),
}


@pytest.mark.parametrize("case", sorted(BAD_PLY))
def test_bad_ply_raises_scene_format_error(tmp_path, case):
    make, word = BAD_PLY[case]
    path = write(tmp_path, f"{case}.ply", make())
    with pytest.raises(SceneFormatError) as err:
        read_ply(path)
    message = str(err.value)
    assert f"{case}.ply" in message and word in message.lower(), message
    assert err.value.path == path


def test_missing_ply_raises_scene_format_error(tmp_path):
    with pytest.raises(SceneFormatError, match=r"nothere\.ply.*not found"):
        read_ply(tmp_path / "nothere.ply")
    with pytest.raises(SceneFormatError, match="not a regular file"):
        read_ply(tmp_path)


# ----------------------------------------------------------------------------------------------- atomic writes


def _crash_midway(monkeypatch):
    """Make every atomic write fail like a full disk once its data went to the temporary file."""

    def broken(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(core_io.os, "fsync", broken)


def test_crash_during_write_ply_leaves_no_file(tmp_path, monkeypatch):
    _crash_midway(monkeypatch)
    with pytest.raises(OSError, match="No space"):
        write_ply(tmp_path / "m.ply", quad_mesh())
    assert list(tmp_path.iterdir()) == []


def test_crash_during_write_keeps_old_file(tmp_path, monkeypatch):
    write_ply(tmp_path / "m.ply", quad_mesh())
    before = (tmp_path / "m.ply").read_bytes()
    _crash_midway(monkeypatch)
    with pytest.raises(OSError):
        write_ply(tmp_path / "m.ply", quad_mesh(None))
    assert (tmp_path / "m.ply").read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["m.ply"]


def test_crash_during_write_semantic_info_leaves_no_file(tmp_path, monkeypatch):
    _crash_midway(monkeypatch)
    with pytest.raises(OSError):
        write_semantic_info(tmp_path / "info_semantic.json", sample_info())
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------------------------- scene folder


def sample_info():
    return make_semantic_info([
        SemanticObject(id=5, class_id=20, class_name="chair", center=(1.0, 2.0, 0.5), sizes=(0.5, 0.5, 1.0),
                       rotation=(0.0, 0.0, 0.0, 1.0), node_id=226),
        SemanticObject(id=7, class_id=-1, class_name="undefined", node_id=3),
    ])


def sample_scene(tmp_path) -> ReplicaScene:
    return ReplicaScene(root=tmp_path, mesh=quad_mesh(None, alpha=ALPHA), semantic_mesh=quad_mesh(), info=sample_info())


def test_scene_round_trip(tmp_path):
    scene = sample_scene(tmp_path)
    write_replica_scene(tmp_path / "room_0", scene)
    loaded = load_replica_scene(tmp_path / "room_0")
    assert loaded.name == "room_0" and loaded.root == tmp_path / "room_0"
    assert_mesh_equal(loaded.mesh, scene.mesh)
    assert_mesh_equal(loaded.semantic_mesh, scene.semantic_mesh)
    assert loaded.info == scene.info
    mesh, info = load_semantic_mesh(tmp_path / "room_0")
    assert_mesh_equal(mesh, scene.semantic_mesh)
    assert info == scene.info


def test_written_info_semantic_json_layout(tmp_path):
    write_replica_scene(tmp_path, sample_scene(tmp_path))
    data = json.loads((tmp_path / "habitat" / "info_semantic.json").read_text())
    assert list(data) == ["classes", "objects", "id_to_label", "gravity_dir"]
    assert len(data["classes"]) == 101
    assert data["classes"][0] == {"id": 1, "name": "backpack", "children": [], "parents": []}
    assert data["classes"][19] == {"id": 20, "name": "chair", "children": [], "parents": []}
    assert data["objects"][0] == {
        "id": 5, "class_id": 20, "class_name": "chair", "node_id": 226,
        "oriented_bbox": {"abb": {"center": [1.0, 2.0, 0.5], "sizes": [0.5, 0.5, 1.0]},
                          "orientation": {"rotation": [0.0, 0.0, 0.0, 1.0], "translation": [0.0, 0.0, 0.0]}},
    }
    assert data["id_to_label"] == [-2, -1, -1, -1, -1, 20, -1, -1]
    assert data["gravity_dir"] == [0.0, 0.0, -1.0]
    # mesh.ply has no object_id, the semantic mesh does (as in Replica)
    assert b"object_id" not in (tmp_path / "mesh.ply").read_bytes().split(b"end_header")[0]
    assert b"property int object_id" in (tmp_path / "habitat" / "mesh_semantic.ply").read_bytes()[:400]
    assert replica_classes()[:2] == [(1, "backpack"), (2, "base-cabinet")] and len(replica_classes()) == 101


REAL_STYLE_JSON = """{"classes": [{"id": 20, "name": "chair", "children": [], "parents": []}],
 "objects": [{"id": 93, "class_id": 20, "class_name": "chair", "node_id": 226, "extra": "ignored",
   "oriented_bbox": {"abb": {"center": [0.5, -1, 0.25], "sizes": [1, 2, 3]},
                     "orientation": {"rotation": [0, 0, 0.7071067811865476, 0.7071067811865476],
                                     "translation": [1, 0, 0]}}}],
 "id_to_label": [-2, 20], "gravity_dir": [0.0, 0.0, -1.0]}"""


def test_read_real_style_info_and_fold_translation(tmp_path):
    path = write(tmp_path, "info_semantic.json", REAL_STYLE_JSON.encode())
    info = read_semantic_info(path)
    assert info.classes == [(20, "chair")] and info.id_to_label == [-2, 20]
    (obj,) = info.objects
    assert (obj.id, obj.class_id, obj.class_name, obj.node_id) == (93, 20, "chair", 226)
    # habitat-sim: world centre = R c + t with R = 90 deg about Z; we store c' with R c' = R c + t.
    rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)
    np.testing.assert_allclose(rz @ np.array(obj.center), rz @ [0.5, -1, 0.25] + np.array([1, 0, 0]), atol=1e-12)
    assert obj.sizes == (1.0, 2.0, 3.0)


def _bad_json_cases():
    good = json.loads(REAL_STYLE_JSON)
    no_bbox = json.loads(REAL_STYLE_JSON)
    del no_bbox["objects"][0]["oriented_bbox"]["abb"]["sizes"]
    bad_type = json.loads(REAL_STYLE_JSON)
    bad_type["objects"][0]["class_id"] = "20"
    dup = json.loads(REAL_STYLE_JSON)
    dup["objects"].append(dup["objects"][0])
    return {
        "malformed": ('{"classes": [1, 2,, 3]}', "line 1 column"),
        "truncated": (REAL_STYLE_JSON[:60], "malformed json"),
        "not_object": ("[1, 2]", "json object"),
        "missing_keys": (json.dumps({"classes": [], "objects": []}), "'id_to_label', 'gravity_dir'"),
        "missing_nested": (json.dumps(no_bbox), "objects[0].oriented_bbox.abb.sizes"),
        "wrong_type": (json.dumps(bad_type), "objects[0].class_id"),
        "duplicate_id": (json.dumps(dup), "same id 93"),
        "bad_gravity": (json.dumps({**good, "gravity_dir": [0, 0]}), "gravity_dir"),
    }


@pytest.mark.parametrize("case", sorted(_bad_json_cases()))
def test_bad_info_semantic_json(tmp_path, case):
    text, words = _bad_json_cases()[case]
    path = write(tmp_path, f"{case}.json", text.encode())
    with pytest.raises(SceneFormatError) as err:
        read_semantic_info(path)
    assert f"{case}.json" in str(err.value) and words in str(err.value).lower(), str(err.value)


def test_unknown_object_id_in_semantic_mesh_is_rejected(tmp_path):
    write_replica_scene(tmp_path, sample_scene(tmp_path))
    bad = quad_mesh(object_ids=np.array([9, 9]))
    write_ply(tmp_path / "habitat" / "mesh_semantic.ply", bad)
    with pytest.raises(SceneFormatError, match=r"mesh_semantic\.ply.*id 9 on 2 faces"):
        load_replica_scene(tmp_path)
    write_ply(tmp_path / "habitat" / "mesh_semantic.ply", quad_mesh(object_ids=np.array([0, 7])))  # 0 = void is fine
    assert load_replica_scene(tmp_path).semantic_mesh.object_ids.tolist() == [0, 7]


def test_semantic_mesh_without_object_id_is_rejected(tmp_path):
    write_replica_scene(tmp_path, sample_scene(tmp_path))
    write_ply(tmp_path / "habitat" / "mesh_semantic.ply", quad_mesh(None))
    with pytest.raises(SceneFormatError, match=r"mesh_semantic\.ply.*object_id"):
        load_semantic_mesh(tmp_path)


def test_missing_scene_files(tmp_path):
    with pytest.raises(SceneFormatError, match="scene folder not found"):
        load_replica_scene(tmp_path / "nope")
    write_replica_scene(tmp_path, sample_scene(tmp_path))
    (tmp_path / "mesh.ply").unlink()
    with pytest.raises(SceneFormatError, match=r"mesh\.ply.*not found"):
        load_replica_scene(tmp_path)
    (tmp_path / "habitat" / "info_semantic.json").unlink()
    with pytest.raises(SceneFormatError, match=r"info_semantic\.json.*not found"):
        load_semantic_mesh(tmp_path)


def test_write_scene_validates_before_writing(tmp_path):
    scene = sample_scene(tmp_path)
    scene.semantic_mesh.object_ids = np.array([5, 8])
    with pytest.raises(ValueError, match="id 8"):
        write_replica_scene(tmp_path / "a", scene)
    info = sample_info()
    info.id_to_label[5] = 3
    with pytest.raises(ValueError, match="id_to_label"):
        write_semantic_info(tmp_path / "info.json", info)
    bad_name = make_semantic_info([SemanticObject(id=1, class_id=20, class_name="sofa")])
    with pytest.raises(ValueError, match="not in info.classes"):
        write_semantic_info(tmp_path / "info.json", bad_name)
    assert list(tmp_path.iterdir()) == []
