"""Procedural Replica-format rooms: plan (room + layout), build (mesh, colours, lighting), write.

Pipeline for one scene::

    plan_scene(seed, index)   -> ScenePlan     room shell + placed objects + lights (no geometry yet)
    choose_cell(plan, faces)  -> cell size     so the scene has about ``faces`` quads (>= faces)
    build_scene(plan, cell)   -> ReplicaScene  quad mesh, vertex colours with baked lighting, info_semantic

Determinism: every random draw comes from ``numpy.random.default_rng([seed, index])``; nothing depends on time,
dict order of inputs or hashing, so the same ``(seed, index)`` gives byte-identical files.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from viewseg.core.io import write_json
from viewseg.core.mesh import Mesh
from viewseg.labelmaps.replica import REPLICA_CLASS_IDS
from viewseg.scenes.preview import write_preview
from viewseg.scenes.replica_io import make_semantic_info, write_replica_scene
from viewseg.scenes.types import ReplicaScene, SemanticObject

from . import materials as mt
from .assembly import Assembly
from .layout import OBB, Layout, PlacedObject, opening_box
from .primitives import QuadMesh, posed, rotz
from .decor import furnish_extras, furnish_fixtures, furnish_windows
from .programs import PROGRAMS, ROOM_SHAPES
from .room import RoomSpec, ceiling_assembly, floor_assembly, opening_assembly, sample_room, wall_assembly, wall_frame
from .shading import Light, bake_lighting

#: Room types, in the order scenes cycle through them.
ROOM_TYPES: tuple[str, ...] = tuple(PROGRAMS)

#: Default mesh cell size on large surfaces, metres (about 100-300 k quads per room).
DEFAULT_CELL = 0.035

#: Coarsest cell :func:`choose_cell` goes to, metres (a low ``faces_target`` cannot make a scene coarser).
MAX_CELL = 0.5

#: Version of the generator's output; bump when the same seed starts giving different scenes.
GENERATOR_VERSION = 1


@dataclass
class ScenePlan:
    """Everything about a scene except its geometry.

    Fields:
        name:      scene folder name, ``synth_{index:03d}``.
        room_type: one of :data:`ROOM_TYPES`.
        seed, index: what the scene was generated from.
        room:      the shell.
        objects:   shell pieces first (floor, ceiling, walls, doors, windows), then furniture in placement order;
                   object ``i`` gets instance id ``i + 1``.
        lights:    lights used for the baked shading.
    """

    name: str
    room_type: str
    seed: int
    index: int
    room: RoomSpec
    objects: list[PlacedObject]
    lights: list[Light]


def scene_rng(seed: int, index: int) -> np.random.Generator:
    """The one generator of scene ``index`` of a dataset with ``seed``."""
    return np.random.default_rng([int(seed), int(index)])


def room_type_for(seed: int, index: int, room_types: tuple[str, ...] = ROOM_TYPES) -> str:
    """Room type of scene ``index``: cycles through ``room_types`` starting at ``seed``, so any
    ``len(room_types)`` consecutive scenes (or seeds) cover every type."""
    return room_types[(int(seed) + int(index)) % len(room_types)]


def _shell_object(kind: str, assembly: Assembly, bbox_yaw: float = 0.0, obb: OBB | None = None) -> PlacedObject:
    return PlacedObject(kind, kind, assembly, (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0), "shell", world=True,
                        bbox_yaw=bbox_yaw, obb_world=obb)


def plan_scene(seed: int, index: int, room_type: str | None = None) -> ScenePlan:
    """Room, layout and lights of scene ``index`` of the dataset ``seed`` (see :func:`room_type_for`)."""
    rng = scene_rng(seed, index)
    room_type = room_type or room_type_for(seed, index)
    if room_type not in PROGRAMS:
        raise ValueError(f"unknown room type {room_type!r}; valid: {', '.join(ROOM_TYPES)}")
    size_range, l_chance = ROOM_SHAPES[room_type]
    room = sample_room(rng, room_type, size_range, l_chance)
    lay = Layout(room, rng)
    tiled = room_type in ("kitchen", "bathroom")
    floor_m = mt.floor_tiles(rng) if tiled or rng.random() < 0.1 else mt.floor_boards(rng)
    lay.add(_shell_object("floor", floor_assembly(room, floor_m)))
    lay.add(_shell_object("ceiling", ceiling_assembly(room, mt.ceiling_paint(rng))))
    wall_m = mt.bathroom_wall(rng) if room_type == "bathroom" else mt.wall_paint(rng)
    accent = int(rng.integers(len(room.walls))) if rng.random() < 0.25 and room_type != "bathroom" else -1
    accent_m = mt.wall_paint(rng, accent=True)
    for i in range(len(room.walls)):
        wall = wall_assembly(room, i, accent_m if i == accent else wall_m)
        lay.add(_shell_object("wall", wall, wall_frame(room, i)[1]))
    for o in room.openings:
        lay.add(_shell_object(o.kind, opening_assembly(room, o, rng), room.walls[o.wall].yaw, opening_box(room, o)))
    # keep a column at the room's centre free for the cameras (z 1.3-2.1 m, above beds and tables)
    cx, cy = _centroid(room)
    lay.keepouts.append(OBB((cx, cy, 1.7), (0.45, 0.45, 0.4), 0.0))
    furnish_windows(lay)
    PROGRAMS[room_type](lay)
    furnish_extras(lay)
    furnish_fixtures(lay)
    return ScenePlan(f"synth_{index:03d}", room_type, int(seed), int(index), room, lay.objects, _lights(lay))


def _centroid(room: RoomSpec) -> tuple[float, float]:
    a = np.array([(x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in room.rects])
    c = np.array([((x0 + x1) / 2, (y0 + y1) / 2) for x0, y0, x1, y1 in room.rects])
    m = (a[:, None] * c).sum(0) / a.sum()
    return float(m[0]), float(m[1])


def _lights(lay: Layout) -> list[Light]:
    lamps = [o for o in lay.objects if o.kind in ("ceiling_light", "pendant_light")]
    power = 1.1 if len(lamps) <= 1 else 0.85
    lights = [Light((o.position[0], o.position[1], o.position[2] - 0.08), power, 0.2) for o in lamps]
    if not lights:
        x, y = _centroid(lay.room)
        lights.append(Light((x, y, lay.room.height - 0.2), power, 0.2))
    for o in lay.room.openings:
        if o.kind == "window":
            w = lay.room.walls[o.wall]
            p = w.point((o.u0 + o.u1) / 2) + w.normal * 0.3
            lights.append(Light((float(p[0]), float(p[1]), (o.z0 + o.z1) / 2), 0.35, 0.3))
    return lights


# ------------------------------------------------------------------------------------------------ geometry


def object_cell(obj: PlacedObject, cell: float) -> float:
    """Cell size used for one object: ``cell``, finer for small objects (at least ~6 cells across)."""
    if obj.world:
        return cell
    return min(cell, max(obj.size) / 6.0)


def count_faces(plan: ScenePlan, cell: float) -> int:
    """Number of quads :func:`build_scene` makes at ``cell`` (without building anything)."""
    return sum(o.assembly.face_count(object_cell(o, cell)) for o in plan.objects)


def choose_cell(plan: ScenePlan, faces_target: int | None) -> float:
    """Cell size giving at least ``faces_target`` quads (within about 8 % above it); the default if None."""
    if not faces_target:
        return DEFAULT_CELL
    c = DEFAULT_CELL
    f = count_faces(plan, c)
    for _ in range(10):
        if faces_target <= f <= 1.08 * faces_target:
            return c
        c = min(MAX_CELL, c * math.sqrt(f / faces_target) * (0.985 if f < faces_target else 1.0))
        f = count_faces(plan, c)
        if c == MAX_CELL and f >= faces_target:  # small objects alone exceed the target: as coarse as allowed
            return c
    while f < faces_target:
        c *= 0.97
        f = count_faces(plan, c)
    return c


def _oriented_bbox(vertices: np.ndarray, yaw: float) -> tuple[tuple, tuple, tuple]:
    """Centre (3,), sizes (3,) and quaternion [x, y, z, w] of the box around ``vertices`` in a frame turned ``yaw``."""
    r = rotz(yaw)
    loc = vertices @ r  # world -> box frame
    lo, hi = loc.min(axis=0), loc.max(axis=0)
    c = r @ ((lo + hi) / 2)
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    return tuple(round(float(v), 6) + 0.0 for v in c), tuple(round(float(v), 6) + 0.0 for v in hi - lo), q


def build_scene(plan: ScenePlan, cell: float, root: Path | None = None) -> ReplicaScene:
    """Mesh, texture and light ``plan`` at ``cell`` metres.

    Returns a :class:`ReplicaScene` whose ``mesh`` and ``semantic_mesh`` share geometry and colours; the semantic
    mesh carries per-face instance ids (object ``i`` of the plan -> id ``i + 1``).
    """
    meshes: list[QuadMesh] = []
    cols, emis, ids, objects = [], [], [], []
    for i, o in enumerate(plan.objects):
        mesh, col, em = o.assembly.build(object_cell(o, cell))
        if not o.world:
            mesh = posed(mesh, o.yaw, o.position)
        oid = i + 1
        if mesh.num_faces:
            center, sizes, rot = _oriented_bbox(mesh.vertices, o.bbox_yaw if o.world else o.yaw)
        else:
            center, sizes, rot = tuple(o.position), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)
        objects.append(SemanticObject(oid, REPLICA_CLASS_IDS[o.class_name], o.class_name, center, sizes, rot, oid))
        meshes.append(mesh)
        cols.append(col)
        emis.append(em)
        ids.append(np.full(mesh.num_faces, oid, np.int64))
    m = QuadMesh.concat(meshes)
    tris = np.concatenate([m.faces[:, [0, 1, 2]], m.faces[:, [0, 2, 3]]])
    colors = bake_lighting(m.vertices, m.normals, np.concatenate(cols), np.concatenate(emis), tris, plan.lights)
    verts = m.vertices.astype(np.float32)
    normals = (m.normals / np.linalg.norm(m.normals, axis=1, keepdims=True)).astype(np.float32)
    faces = m.faces.astype(np.int64)
    mesh = Mesh(vertices=verts, colors=colors, faces=faces, normals=normals)
    semantic = Mesh(vertices=verts, colors=colors, faces=faces, normals=normals, object_ids=np.concatenate(ids))
    return ReplicaScene(root=root or Path(plan.name), mesh=mesh, semantic_mesh=semantic,
                        info=make_semantic_info(objects), name=plan.name)


def generate_scene(seed: int, index: int, room_type: str | None = None,
                   faces_target: int | None = None) -> ReplicaScene:
    """Scene ``index`` of the dataset ``seed``, in memory.

    Args:
        seed, index:  what determines the scene (same pair -> identical scene).
        room_type:    one of :data:`ROOM_TYPES`; None: :func:`room_type_for` ``(seed, index)``.
        faces_target: at least this many quads (finer subdivision); None: :data:`DEFAULT_CELL`.
    """
    plan = plan_scene(seed, index, room_type)
    return build_scene(plan, choose_cell(plan, faces_target))


# ------------------------------------------------------------------------------------------------ datasets


@dataclass
class SceneRecord:
    """One line of ``scenes.json``.

    Fields:
        name: folder name; room_type; seed, index: generator inputs;
        size: [x, y, z] bounding box of the room, metres;
        center: [x, y] centroid of the floor, metres (kept free of furniture 1.3-2.1 m up, for cameras);
        num_faces: quads; num_vertices;
        num_objects: instances (shell included); classes: sorted Replica class names present;
        seconds: generation time (not written to ``scenes.json``, which must not depend on the clock).
    """

    name: str
    room_type: str
    seed: int
    index: int
    size: list[float]
    center: list[float]
    num_faces: int
    num_vertices: int
    num_objects: int
    classes: list[str]
    seconds: float = 0.0

    def to_json(self) -> dict:
        d = asdict(self)
        d.pop("seconds")
        return d


def scene_record(scene: ReplicaScene, room_type: str, seed: int, index: int) -> SceneRecord:
    v = scene.mesh.vertices
    size = [round(float(s), 4) for s in v.max(axis=0) - v.min(axis=0)]
    floor = {o.id for o in scene.info.objects if o.class_name == "floor"}
    quads = v[scene.mesh.faces[np.isin(scene.semantic_mesh.object_ids, list(floor))]].astype(np.float64)  # (F, 4, 3)
    area = np.linalg.norm(np.cross(quads[:, 2] - quads[:, 0], quads[:, 3] - quads[:, 1]), axis=1) / 2
    center = (quads.mean(axis=1)[:, :2] * area[:, None]).sum(axis=0) / area.sum()
    return SceneRecord(scene.name, room_type, int(seed), int(index), size, [round(float(c), 4) for c in center],
                       scene.mesh.num_faces, len(v), len(scene.info.objects),
                       sorted({o.class_name for o in scene.info.objects}))


def generate_dataset(out: str | os.PathLike, num_scenes: int, seed: int = 0, faces_target: int | None = None,
                     room_types: tuple[str, ...] | None = None, preview: bool = True,
                     progress: bool = True) -> list[SceneRecord]:
    """Write ``num_scenes`` Replica scene folders ``out/synth_000 ...`` and ``out/scenes.json``.

    Args:
        out:          output folder (created).
        num_scenes:   how many rooms.
        seed:         dataset seed; scene ``i`` uses ``(seed, i)``.
        faces_target: quads per scene (at least); None: default density.
        room_types:   restrict to these types (cycled); None: all of :data:`ROOM_TYPES`.
        preview:      also write ``out/synth_XXX/preview.png``.
        progress:     show a tqdm bar.
    """
    types = tuple(room_types) if room_types else ROOM_TYPES
    bad = [t for t in types if t not in PROGRAMS]
    if bad:
        raise ValueError(f"unknown room type(s) {bad}; valid: {', '.join(ROOM_TYPES)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records = []
    for index in tqdm(range(num_scenes), desc="rooms", unit="room", disable=not progress):
        t0 = time.perf_counter()
        rt = room_type_for(seed, index, types)
        scene = generate_scene(seed, index, rt, faces_target)
        write_replica_scene(out / scene.name, scene)
        if preview:
            write_preview(scene, out / scene.name / "preview.png")
        rec = scene_record(scene, rt, seed, index)
        rec.seconds = time.perf_counter() - t0
        records.append(rec)
    index_doc = {"generator": "viewseg.scenes.synth", "version": GENERATOR_VERSION, "seed": int(seed),
                 "faces_target": faces_target, "scenes": [r.to_json() for r in records]}
    write_json(out / "scenes.json", index_doc, indent=2)
    return records
