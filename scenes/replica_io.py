"""Read and write one Replica scene folder (Replica's Z-up world; no axis changes anywhere here).

Files (paths relative to the scene folder)::

    mesh.ply                     quad mesh, vertex colours, no object ids
    habitat/mesh_semantic.ply    quad mesh, per-face ``object_id`` (instance id)
    habitat/info_semantic.json   classes, objects (instance id -> class), id_to_label, gravity_dir

Reading raises :class:`SceneFormatError` (naming the file) for anything malformed or inconsistent; writing
raises ``ValueError`` for an inconsistent in-memory scene (a caller bug) before any file is touched. Every file
is written atomically (temp file in the same folder + ``os.replace``); the folder as a whole is not.

``info_semantic.json`` rules (checked on read):
    - top level is an object with ``classes``, ``objects``, ``id_to_label``, ``gravity_dir``;
    - ``classes[i]`` has int ``id`` and str ``name``;
    - ``objects[i]`` has int ``id`` (unique), int ``class_id``, str ``class_name``, optional int ``node_id``
      (0 if absent), and ``oriented_bbox.abb.center`` (3), ``.abb.sizes`` (3), ``.orientation.rotation``
      (4, ``[x, y, z, w]``), optional ``.orientation.translation`` (3). habitat-sim maps a box point ``p`` to
      ``R p + t``; a non-zero ``t`` is folded into the stored centre (``center + R^T t``), which keeps the box
      where habitat-sim puts it;
    - ``id_to_label`` a list of ints, ``gravity_dir`` 3 numbers.
A semantic mesh's face ``object_id`` must be 0 (void) or the id of an object in ``objects``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from viewseg.core.io import FileFormatError, write_text
from viewseg.core.mesh import Mesh
from viewseg.core.rotations import quat_to_matrix
from viewseg.core.ply import read_mesh, write_mesh
from viewseg.labelmaps.replica import REPLICA_CLASS_IDS, REPLICA_CLASSES, REPLICA_PSEUDO_CLASSES

from .errors import SceneFormatError
from .types import ReplicaScene, SemanticInfo, SemanticObject

#: Paths inside a scene folder.
MESH_PLY = Path("mesh.ply")
SEMANTIC_PLY = Path("habitat") / "mesh_semantic.ply"
SEMANTIC_INFO_JSON = Path("habitat") / "info_semantic.json"

#: The files a render reads (:func:`load_semantic_mesh`); :func:`render_inputs_digest` covers exactly these.
RENDER_INPUTS = (SEMANTIC_PLY, SEMANTIC_INFO_JSON)

#: Object ids must fit in 16 bits (habitat-sim's uint16 path, Semantic-NeRF's uint16 instance PNGs).
MAX_OBJECT_ID = 65535

_TOP_KEYS = ("classes", "objects", "id_to_label", "gravity_dir")


# ------------------------------------------------------------------------------------- PLY meshes


def read_ply(path: str | os.PathLike) -> Mesh:
    """Read a Replica PLY mesh (``mesh.ply``, ``habitat/mesh_semantic.ply``; what is accepted:
    :mod:`viewseg.core.ply`).

    Raises:
        SceneFormatError: the file is missing, not a PLY, malformed, truncated or inconsistent.
    """
    try:
        return read_mesh(path)
    except FileFormatError as e:
        raise SceneFormatError(e.path, e.problem) from None


def write_ply(path: str | os.PathLike, mesh: Mesh) -> None:
    """Write ``mesh`` the way Replica's files look, atomically (layout: :func:`viewseg.core.ply.write_mesh`;
    ``object_id`` only when ``mesh.object_ids`` is set, normals computed when ``mesh.normals`` is None).

    Raises:
        ValueError: the mesh is malformed (shapes, dtypes, indices out of range, non-finite vertices).
    """
    write_mesh(path, mesh.vertices, mesh.colors, mesh.faces, normals=mesh.normals, alpha=mesh.alpha,
               object_ids=mesh.object_ids)


# ------------------------------------------------------------------------------------- building info


def replica_classes() -> list[tuple[int, str]]:
    """Replica's 101 classes as ``(class id, name)``, ids 1..101, as every ``info_semantic.json`` lists them."""
    return [(REPLICA_CLASS_IDS[name], name) for name in REPLICA_CLASSES]


def make_semantic_info(
    objects: Iterable[SemanticObject], gravity_dir: tuple[float, float, float] = (0.0, 0.0, -1.0)
) -> SemanticInfo:
    """A :class:`SemanticInfo` with Replica's 101 classes and ``id_to_label`` built from ``objects``.

    ``id_to_label`` has ``max(id) + 1`` entries: index 0 is -2, each object's entry its ``class_id``
    (-1 for pseudo-objects), ids without an object -1.
    """
    objects = list(objects)
    id_to_label = [-1] * (max((o.id for o in objects), default=0) + 1)
    id_to_label[0] = -2
    for o in objects:
        id_to_label[o.id] = o.class_id
    return SemanticInfo(classes=replica_classes(), objects=objects, id_to_label=id_to_label,
                        gravity_dir=tuple(float(g) for g in gravity_dir))


# ------------------------------------------------------------------------------------- info_semantic.json


class _Reader:
    """Typed access to parsed JSON with errors that name the file and the key path."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, problem: str) -> SceneFormatError:
        return SceneFormatError(self.path, problem)

    def get(self, obj: Any, key: str, where: str) -> Any:
        if not isinstance(obj, dict):
            raise self.fail(f"{where} must be a JSON object, got {type(obj).__name__}")
        if key not in obj:
            raise self.fail(f"missing key {where}.{key}")
        return obj[key]

    def int(self, value: Any, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{where} must be an integer, got {value!r}")
        return value

    def str(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise self.fail(f"{where} must be a string, got {value!r}")
        return value

    def list(self, value: Any, where: str) -> list:
        if not isinstance(value, list):
            raise self.fail(f"{where} must be a list, got {type(value).__name__}")
        return value

    def vec(self, value: Any, n: int, where: str) -> tuple[float, ...]:
        if (not isinstance(value, list) or len(value) != n
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise self.fail(f"{where} must be a list of {n} numbers, got {value!r}")
        if not all(math.isfinite(v) for v in value):
            raise self.fail(f"{where} has non-finite values {value!r}")
        return tuple(float(v) for v in value)


def _parse_object(r: _Reader, obj: Any, where: str) -> SemanticObject:
    obb = r.get(obj, "oriented_bbox", where)
    abb = r.get(obb, "abb", f"{where}.oriented_bbox")
    orientation = r.get(obb, "orientation", f"{where}.oriented_bbox")
    center = r.vec(r.get(abb, "center", f"{where}.oriented_bbox.abb"), 3, f"{where}.oriented_bbox.abb.center")
    sizes = r.vec(r.get(abb, "sizes", f"{where}.oriented_bbox.abb"), 3, f"{where}.oriented_bbox.abb.sizes")
    rot_where = f"{where}.oriented_bbox.orientation.rotation"
    rotation = r.vec(r.get(orientation, "rotation", f"{where}.oriented_bbox.orientation"), 4, rot_where)
    if not any(rotation):
        raise r.fail(f"{rot_where} is the zero quaternion")
    translation = (0.0, 0.0, 0.0)
    if "translation" in orientation:
        translation = r.vec(orientation["translation"], 3, f"{where}.oriented_bbox.orientation.translation")
    if any(translation):  # habitat-sim: world point = R p + t; keep the box there with t = 0
        center = tuple(float(c) for c in np.asarray(center) + quat_to_matrix(rotation).T @ np.asarray(translation))
    node_id = r.int(obj["node_id"], f"{where}.node_id") if isinstance(obj, dict) and "node_id" in obj else 0
    return SemanticObject(
        id=r.int(r.get(obj, "id", where), f"{where}.id"),
        class_id=r.int(r.get(obj, "class_id", where), f"{where}.class_id"),
        class_name=r.str(r.get(obj, "class_name", where), f"{where}.class_name"),
        center=center, sizes=sizes, rotation=rotation, node_id=node_id,
    )


def read_semantic_info(path: str | os.PathLike) -> SemanticInfo:
    """Read ``habitat/info_semantic.json`` (rules in the module docstring).

    Raises:
        SceneFormatError: missing file, malformed JSON (with line/column), missing keys or wrong types.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneFormatError(path, "file not found")
    r = _Reader(path)
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as e:
        raise r.fail(f"not UTF-8 text (byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise r.fail(f"malformed JSON at line {e.lineno} column {e.colno} (char {e.pos}): {e.msg}") from None
    if not isinstance(data, dict):
        raise r.fail(f"top level must be a JSON object, got {type(data).__name__}")
    missing = [k for k in _TOP_KEYS if k not in data]
    if missing:
        raise r.fail("missing key(s) " + ", ".join(repr(k) for k in missing))

    classes = []
    for i, c in enumerate(r.list(data["classes"], "classes")):
        classes.append((r.int(r.get(c, "id", f"classes[{i}]"), f"classes[{i}].id"),
                        r.str(r.get(c, "name", f"classes[{i}]"), f"classes[{i}].name")))
    objects = [_parse_object(r, o, f"objects[{i}]") for i, o in enumerate(r.list(data["objects"], "objects"))]
    seen: dict[int, int] = {}
    for i, o in enumerate(objects):
        if o.id in seen:
            raise r.fail(f"objects[{i}] and objects[{seen[o.id]}] have the same id {o.id}")
        seen[o.id] = i
    id_to_label = [r.int(v, f"id_to_label[{i}]") for i, v in enumerate(r.list(data["id_to_label"], "id_to_label"))]
    gravity_dir = r.vec(data["gravity_dir"], 3, "gravity_dir")
    return SemanticInfo(classes=classes, objects=objects, id_to_label=id_to_label, gravity_dir=gravity_dir)


def _check_info_for_writing(info: SemanticInfo) -> None:
    """Raise ValueError unless ``info`` is what a consistent Replica ``info_semantic.json`` holds."""
    class_ids = [c for c, _ in info.classes]
    if len(set(class_ids)) != len(class_ids):
        raise ValueError("info.classes has duplicate class ids")
    classes = dict(info.classes)
    ids = [o.id for o in info.objects]
    if len(set(ids)) != len(ids):
        raise ValueError("info.objects has duplicate object ids")
    for o in info.objects:
        if not 1 <= o.id <= MAX_OBJECT_ID:
            raise ValueError(f"object id {o.id} outside 1..{MAX_OBJECT_ID} (0 is void)")
        if o.class_id == -1:
            if o.class_name not in REPLICA_PSEUDO_CLASSES:
                raise ValueError(f"object {o.id}: class_id -1 needs a pseudo-class name {REPLICA_PSEUDO_CLASSES}, "
                                 f"got {o.class_name!r}")
        elif classes.get(o.class_id) != o.class_name:
            raise ValueError(f"object {o.id}: (class_id {o.class_id}, {o.class_name!r}) is not in info.classes")
        if o.id >= len(info.id_to_label) or info.id_to_label[o.id] != o.class_id:
            raise ValueError(f"object {o.id}: id_to_label[{o.id}] must equal its class_id {o.class_id}")
    if not info.id_to_label or info.id_to_label[0] != -2:
        raise ValueError("id_to_label[0] must be -2")
    if len(info.gravity_dir) != 3:
        raise ValueError("gravity_dir must have 3 components")


def _info_to_json(info: SemanticInfo) -> dict:
    def floats(v):
        return [float(x) for x in v]

    return {
        "classes": [{"id": int(c), "name": n, "children": [], "parents": []} for c, n in info.classes],
        "objects": [
            {
                "id": int(o.id), "class_id": int(o.class_id), "class_name": o.class_name, "node_id": int(o.node_id),
                "oriented_bbox": {
                    "abb": {"center": floats(o.center), "sizes": floats(o.sizes)},
                    "orientation": {"rotation": floats(o.rotation), "translation": [0.0, 0.0, 0.0]},
                },
            }
            for o in info.objects
        ],
        "id_to_label": [int(v) for v in info.id_to_label],
        "gravity_dir": floats(info.gravity_dir),
    }


def write_semantic_info(path: str | os.PathLike, info: SemanticInfo) -> None:
    """Write ``info`` as Replica's ``info_semantic.json``, atomically.

    Layout: ``classes`` = ``[{"id", "name", "children": [], "parents": []}]``; ``objects`` =
    ``[{"id", "class_id", "class_name", "node_id", "oriented_bbox": {"abb": {"center", "sizes"},
    "orientation": {"rotation", "translation": [0, 0, 0]}}}]``; ``id_to_label``; ``gravity_dir``.

    Raises:
        ValueError: ``info`` is inconsistent: duplicate ids, object id outside 1..65535, a (class_id,
            class_name) pair not in ``info.classes`` (or a pseudo-object whose name is not a pseudo-class),
            ``id_to_label[id] != class_id``, or ``id_to_label[0] != -2``.
    """
    _check_info_for_writing(info)
    write_text(path, json.dumps(_info_to_json(info), indent=2) + "\n")


# ------------------------------------------------------------------------------------- scene folder


def _unknown_ids(object_ids: np.ndarray, info: SemanticInfo) -> list[tuple[int, int]]:
    """``(id, face count)`` for every face object id that is neither 0 nor an object of ``info``."""
    ids, counts = np.unique(object_ids, return_counts=True)
    known = np.array([0] + [o.id for o in info.objects], np.int64)
    bad = ~np.isin(ids, known)
    return [(int(i), int(c)) for i, c in zip(ids[bad], counts[bad])]


def _describe_unknown(unknown: list[tuple[int, int]]) -> str:
    listed = ", ".join(f"id {i} on {c} faces" for i, c in unknown[:5])
    more = f" and {len(unknown) - 5} more ids" if len(unknown) > 5 else ""
    total = sum(c for _, c in unknown)
    return (f"{len(unknown)} face object_id value(s) are neither 0 nor an object in info_semantic.json "
            f"({total} faces): {listed}{more}")


def _scene_root(root: str | os.PathLike) -> Path:
    root = Path(root)
    if not root.is_dir():
        raise SceneFormatError(root, "scene folder not found" if not root.exists() else "not a folder")
    return root


def load_semantic_mesh(root: str | os.PathLike) -> tuple[Mesh, SemanticInfo]:
    """Load only ``habitat/mesh_semantic.ply`` and ``habitat/info_semantic.json`` (what renderers need).

    Returns the semantic mesh (``object_ids`` set, faces as stored: quads for Replica) and the info.

    Raises:
        SceneFormatError: either file is missing or malformed, the mesh has no ``object_id``, or a face's
            object id is neither 0 nor an object in the info.
    """
    root = _scene_root(root)
    info = read_semantic_info(root / SEMANTIC_INFO_JSON)
    ply_path = root / SEMANTIC_PLY
    mesh = read_ply(ply_path)
    if mesh.object_ids is None:
        raise SceneFormatError(ply_path, "semantic mesh has no face property 'object_id'")
    unknown = _unknown_ids(mesh.object_ids, info)
    if unknown:
        raise SceneFormatError(ply_path, _describe_unknown(unknown))
    return mesh, info


def file_digest(path: str | os.PathLike, chunk: int = 1 << 20) -> dict:
    """``{"bytes": size, "blake2b": hex digest}`` of a file, read in 1 MB chunks (about 1 GB/s).

    Raises:
        SceneFormatError: the file is missing or unreadable.
    """
    path = Path(path)
    h = hashlib.blake2b(digest_size=32)
    try:
        with open(path, "rb") as f:
            while block := f.read(chunk):
                h.update(block)
    except FileNotFoundError:
        raise SceneFormatError(path, "file not found") from None
    except OSError as e:
        raise SceneFormatError(path, f"unreadable ({e.strerror or e})") from None
    return {"bytes": path.stat().st_size, "blake2b": h.hexdigest()}


def render_inputs_digest(root: str | os.PathLike) -> dict[str, dict]:
    """``{relative path: file_digest}`` of the :data:`RENDER_INPUTS` of a scene folder (what a render reads).

    A render records it, and a resume compares it: other content at the same path is another scene.

    Raises:
        SceneFormatError: the folder or one of the files is missing.
    """
    root = _scene_root(root)
    return {p.as_posix(): file_digest(root / p) for p in RENDER_INPUTS}


def load_replica_scene(root: str | os.PathLike, name: str | None = None) -> ReplicaScene:
    """Load a Replica scene folder: ``mesh.ply``, ``habitat/mesh_semantic.ply``, ``habitat/info_semantic.json``.

    ``name`` defaults to the folder name. Other files in the folder (textures, navmesh...) are not read.

    Raises:
        SceneFormatError: a file is missing, malformed or inconsistent (see :func:`load_semantic_mesh`).
    """
    root = _scene_root(root)
    semantic_mesh, info = load_semantic_mesh(root)
    mesh = read_ply(root / MESH_PLY)
    return ReplicaScene(root=root, mesh=mesh, semantic_mesh=semantic_mesh, info=info,
                        name=root.name if name is None else name)


def write_replica_scene(root: str | os.PathLike, scene: ReplicaScene) -> Path:
    """Write ``scene`` as a Replica folder at ``root`` (created if needed); returns ``root``.

    Writes ``mesh.ply`` (without object ids, as Replica has it, even if ``scene.mesh.object_ids`` is set),
    ``habitat/mesh_semantic.ply`` (with ``object_id``) and ``habitat/info_semantic.json``, each atomically.
    ``scene.root`` is not used. Everything is validated before the first file is written.

    Raises:
        ValueError: the semantic mesh has no object ids, a face's object id is neither 0 nor an object of
            ``scene.info``, or ``scene.info`` is inconsistent (see :func:`write_semantic_info`).
    """
    root = Path(root)
    _check_info_for_writing(scene.info)
    if scene.semantic_mesh.object_ids is None:
        raise ValueError("scene.semantic_mesh.object_ids is None; the semantic mesh needs per-face object ids")
    unknown = _unknown_ids(np.asarray(scene.semantic_mesh.object_ids), scene.info)
    if unknown:
        raise ValueError(f"scene.semantic_mesh: {_describe_unknown(unknown)}")
    (root / SEMANTIC_PLY).parent.mkdir(parents=True, exist_ok=True)
    write_ply(root / MESH_PLY, dataclasses.replace(scene.mesh, object_ids=None))
    write_ply(root / SEMANTIC_PLY, scene.semantic_mesh)
    write_semantic_info(root / SEMANTIC_INFO_JSON, scene.info)
    return root
