"""A PNG contact sheet of one scene, ray-cast with Open3D (no OpenGL needed).

Layout of the image::

    +------------------------+------------------------+---------+
    | top-down cutaway (RGB) | top-down (classes)     | legend  |
    +------------------------+------------------------+         |
    | corner view at 1.5 m   | corner view (classes)  |         |
    +------------------------+------------------------+---------+

The top-down view is orthographic from above with the ceiling (and whatever hangs from it) removed; the corner
view is a 60-degree pinhole camera in a free corner of the room, 1.5 m above the floor, looking at the room's
centre. RGB is the mesh's vertex colour interpolated with the hit's barycentric coordinates; classes are the
Replica classes of :mod:`viewseg.labelmaps` in its palette. World frame: Replica's Z-up, metres.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from viewseg import labelmaps as lm
from viewseg.core.camera import Intrinsics, look_at_opencv, pixel_rays
from viewseg.core.io import write_pil_png
from viewseg.core.raycast import RayHits, RaycastScene, interpolate_barycentric
from viewseg.core.rotations import quat_to_matrix

from .replica_io import load_replica_scene
from .types import ReplicaScene

_BACKGROUND = (245, 245, 245)
_TILE = 480
_VIEW_H = 360


def _shade(hits: RayHits, tris: np.ndarray, colors: np.ndarray, tri_class: np.ndarray, label_set) -> tuple:
    """(H, W, 3) RGB, (H, W, 3) class colours and (H, W) class ids of a cast over ``tris``."""
    hit = hits.hit
    h, w = hit.shape
    rgb = np.empty((h, w, 3), np.uint8)
    rgb[:] = _BACKGROUND
    cls = np.full((h, w), lm.IGNORE_INDEX, np.uint8)
    p = hits.primitive[hit]
    col = interpolate_barycentric(colors.astype(np.float64), tris, p, hits.uv[hit])  # (M, 3)
    rgb[hit] = np.clip(col, 0, 255).astype(np.uint8)
    cls[hit] = tri_class[p]
    sem = lm.colorize(cls, label_set)
    sem[~hit] = _BACKGROUND
    return rgb, sem, cls


def _top_down(scene: ReplicaScene, tris, tri_ids, keep: np.ndarray, tri_class, label_set):
    v = scene.mesh.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1])) * 1.04
    px = span / _TILE
    cx, cy = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
    j, i = np.meshgrid(np.arange(_TILE), np.arange(_TILE))
    x = cx - span / 2 + (j + 0.5) * px
    y = cy + span / 2 - (i + 0.5) * px  # image up = +Y
    origins = np.stack([x, y, np.full(x.shape, hi[2] + 1.0)], axis=-1)  # (T, T, 3) above the mesh
    sub = tris[keep]
    hits = RaycastScene(v, sub).cast(origins, np.array([0.0, 0.0, -1.0]))  # straight down
    return _shade(hits, sub, scene.mesh.colors, tri_class[keep], label_set)


def _inside_objects(scene: ReplicaScene, p: np.ndarray, skip: set[str]) -> bool:
    for o in scene.info.objects:
        if o.class_name in skip:
            continue
        r = quat_to_matrix(o.rotation)
        loc = r.T @ (p - np.asarray(o.center))
        if np.all(np.abs(loc) <= np.asarray(o.sizes) / 2 + 0.2):
            return True
    return False


def _corner_camera(scene: ReplicaScene, rc, floor_z: float, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eye (3,) in the freest corner at 1.5 m, and the point it looks at."""
    v = scene.mesh.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    target = np.array([centre[0], centre[1], floor_z + 0.9])
    best, best_score = None, -1.0
    shell = {"wall", "floor", "ceiling", "door", "window"}
    for fx in (0.12, 0.88):
        for fy in (0.12, 0.88):
            eye = np.array([lo[0] + fx * (hi[0] - lo[0]), lo[1] + fy * (hi[1] - lo[1]), floor_z + 1.5])
            d = target - eye
            dist = float(np.linalg.norm(d))
            t = float(rc.cast(eye, d / dist).t)
            score = min(t / dist, 1.0) - (0.5 if _inside_objects(scene, eye, shell) else 0.0)
            t_down = float(rc.cast(eye, np.array([0.0, 0.0, -1.0])).t)  # must stand above the floor, i.e. inside the room
            if not np.isfinite(t_down):
                score -= 2.0
            if score > best_score:
                best, best_score = eye, score
    return best, target


def _perspective(scene: ReplicaScene, tris, tri_class, label_set, rc, centre):
    floor_z = float(scene.mesh.vertices[:, 2].min())
    eye, target = _corner_camera(scene, rc, floor_z, centre)
    origin, dirs = pixel_rays(Intrinsics.from_hfov(_TILE, _VIEW_H, 60.0), look_at_opencv(eye, target))  # (H, W, 3)
    return _shade(rc.cast(origin, dirs), tris, scene.mesh.colors, tri_class, label_set)


def _font(size: int):
    try:
        return ImageFont.load_default(size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def render_preview(scene: ReplicaScene, label_set: str = "replica") -> Image.Image:
    """The contact sheet of ``scene`` (see the module docstring) as a PIL image."""
    ls = lm.get_label_set(label_set)
    mesh = scene.semantic_mesh
    tris, tri_ids = mesh.triangles()
    table = lm.instance_to_class_table(scene.info, ls)
    tri_class = lm.classes_from_instances(tri_ids, table)
    height = float(mesh.vertices[:, 2].max())
    # the ceiling and whatever hangs from it (lights, ceiling vents) would hide the room from above
    drop = {o.id for o in scene.info.objects if o.class_name == "ceiling" or
            (o.center[2] + o.sizes[2] / 2 >= height - 0.01 and o.center[2] - o.sizes[2] / 2 > 1.2)}
    keep = ~np.isin(tri_ids, list(drop))
    top_rgb, top_sem, top_cls = _top_down(scene, tris, tri_ids, keep, tri_class, ls)
    rc = RaycastScene(mesh.vertices, tris)
    floor_ids = [o.id for o in scene.info.objects if o.class_name == "floor"]
    fv = mesh.vertices[np.unique(mesh.faces[np.isin(mesh.object_ids, floor_ids)])] if floor_ids else mesh.vertices
    centre = fv[:, :2].mean(axis=0)
    per_rgb, per_sem, per_cls = _perspective(scene, tris, tri_class, ls, rc, centre)

    legend_w, title_h, pad = 230, 28, 6
    width = 2 * _TILE + 3 * pad + legend_w
    height_px = title_h + _TILE + _VIEW_H + 3 * pad
    sheet = Image.new("RGB", (width, height_px), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    ext = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    title = (f"{scene.name or Path(scene.root).name}   {ext[0]:.2f} x {ext[1]:.2f} x {ext[2]:.2f} m   "
             f"{mesh.num_faces:,} faces   {len(scene.info.objects)} objects")
    draw.text((pad, 6), title, fill=(0, 0, 0), font=_font(16))
    y0 = title_h
    sheet.paste(Image.fromarray(top_rgb), (pad, y0))
    sheet.paste(Image.fromarray(top_sem), (2 * pad + _TILE, y0))
    sheet.paste(Image.fromarray(per_rgb), (pad, y0 + _TILE + pad))
    sheet.paste(Image.fromarray(per_sem), (2 * pad + _TILE, y0 + _TILE + pad))
    # legend: classes seen in either view, most pixels first
    counts = np.bincount(np.concatenate([top_cls.ravel(), per_cls.ravel()]), minlength=256)
    counts[lm.IGNORE_INDEX] = 0
    seen = [c for c in np.argsort(-counts, kind="stable") if counts[c] > 0]
    x0 = 3 * pad + 2 * _TILE
    font = _font(12)
    row = 14
    max_rows = (height_px - y0) // row
    for k, c in enumerate(seen[:max_rows]):
        yy = y0 + k * row
        draw.rectangle([x0, yy + 2, x0 + 11, yy + 12], fill=tuple(int(v) for v in ls.palette[c]))
        draw.text((x0 + 16, yy), ls.class_name(int(c)), fill=(0, 0, 0), font=font)
    return sheet


def write_preview(scene_or_dir: ReplicaScene | str | os.PathLike, png_path: str | os.PathLike,
                  label_set: str = "replica") -> Path:
    """Write the contact sheet of a scene (in memory, or a Replica folder to load) to ``png_path``."""
    scene = scene_or_dir if isinstance(scene_or_dir, ReplicaScene) else load_replica_scene(scene_or_dir)
    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    write_pil_png(png_path, render_preview(scene, label_set))
    return png_path
