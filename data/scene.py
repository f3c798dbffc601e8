"""One rendered scene folder, loaded for reading: its cameras, pairs, label table, and its views at any resolution.

Resizing to a training resolution: RGB with area averaging (downscaling) or bilinear (upscaling); instance ids
and depth with nearest-neighbour lookup at the pixel centres (no label or depth is invented by interpolation);
intrinsics through :meth:`Intrinsics.resized`, which keeps a 3D point at the same relative image position.
Class ids are derived at load time from ``instance/`` and the scene's ``info_semantic.json`` for any label set.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Sequence

import cv2
import numpy as np

from viewseg.core.camera import Intrinsics
from viewseg.data import images, layout
from viewseg.data.layout import DatasetFolderError, find_scenes
from viewseg.labelmaps import LabelSet, classes_from_instances, instance_to_class_table
from viewseg.scenes.errors import SceneFormatError
from viewseg.scenes.replica_io import read_semantic_info
from viewseg.trajectories.pairs import Pair


class ViewImages(NamedTuple):
    """One view at a chosen resolution H x W (unpacks as ``rgb, semantic, depth, intrinsics``)."""

    rgb: np.ndarray
    """(H, W, 3) float32 in [0, 1]."""
    semantic: np.ndarray
    """(H, W) int64 class ids of the label set, 255 = ignore."""
    depth: np.ndarray
    """(H, W) float32 planar depth, metres, 0 = nothing hit."""
    intrinsics: Intrinsics
    """The camera at H x W."""


def nearest_resize(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """Nearest-neighbour resize sampling the source pixel under each destination pixel centre."""
    h, w = img.shape[:2]
    if (w, h) == (width, height):
        return img
    rows = np.minimum(((np.arange(height) + 0.5) * (h / height)).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * (w / width)).astype(np.int64), w - 1)
    return img[rows[:, None], cols[None, :]]


def resize_rgb(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """Area averaging when shrinking both sides, bilinear otherwise."""
    h, w = img.shape[:2]
    if (w, h) == (width, height):
        return img
    interp = cv2.INTER_AREA if width < w and height < h else cv2.INTER_LINEAR
    return cv2.resize(img, (width, height), interpolation=interp)


@dataclass(frozen=True)
class DatasetScene:
    """A complete scene folder of a rendered dataset (:mod:`viewseg.data.layout`)."""

    name: str
    folder: Path
    intrinsics: Intrinsics
    """Native intrinsics of the stored images."""
    c2w: np.ndarray
    """(N, 4, 4) float64 c2w_opencv of every view."""
    class_table: np.ndarray
    """(M + 1,) uint8 instance id -> class id of the chosen label set."""
    depth_scale: float
    """Metres per unit of the depth PNGs."""
    pairs: tuple[Pair, ...]
    """The scene's source-target pairs (``pairs.json``)."""

    @property
    def num_views(self) -> int:
        return len(self.c2w)

    def load_view(self, view: int, size: tuple[int, int] | None = None) -> ViewImages:
        """View ``view`` resized to ``size`` = (W, H) (None = as stored)."""
        intr = self.intrinsics
        shape = (intr.height, intr.width)
        rgb = images.read_rgb(layout.view_file(self.folder, "rgb", view), shape)
        inst = images.read_label16(layout.view_file(self.folder, "instance", view), shape)
        depth = images.read_depth(layout.view_file(self.folder, "depth", view), shape, self.depth_scale)
        w, h = size if size is not None else (intr.width, intr.height)
        rgb = resize_rgb(rgb, w, h).astype(np.float32) / 255.0
        sem = classes_from_instances(nearest_resize(inst, w, h), self.class_table).astype(np.int64)
        return ViewImages(rgb, sem, nearest_resize(depth, w, h), intr.resized(w, h))


def load_scene(folder: Path, label_set: LabelSet) -> DatasetScene:
    """Read a complete scene folder; DatasetFolderError naming the folder or file for anything unusable.

    Only the JSON documents are read here; the view images are read (and checked) by :meth:`DatasetScene.load_view`,
    which raises :class:`viewseg.data.images.ImageFileError` naming the image."""
    manifest = layout.read_manifest(folder)
    pairs = layout.read_pairs(folder / layout.PAIRS)
    intr, c2w = layout.read_cameras(folder / layout.CAMERAS)
    info_path = folder / layout.INFO_SEMANTIC
    if not info_path.is_file():
        raise DatasetFolderError(f"{folder}: no {layout.INFO_SEMANTIC} (needed to map instance/ to the label set)")
    try:
        table = instance_to_class_table(read_semantic_info(info_path), label_set)
    except SceneFormatError as e:
        raise DatasetFolderError(str(e)) from None
    n = len(c2w)
    for p in pairs:
        if not all(0 <= i < n for i in (p.target, *p.sources)):
            raise DatasetFolderError(f"{folder}: {layout.PAIRS} names view {p.target} / {p.sources}, "
                                     f"{layout.CAMERAS} has {n} views")
    scale = float(manifest.get("depth_scale", images.DEPTH_SCALE))
    return DatasetScene(folder.name, folder, intr, c2w, table, scale, tuple(pairs))


def open_scenes(root: str | Path, scenes: Sequence[str] | None, label_set: LabelSet, release=None) -> list:
    """The scenes of a dataset root in either source format, each with :class:`DatasetScene`'s interface.

    ``root`` holding ``cameras_{split}.pt`` (or being such a file) is the official ViewSeg release
    (:mod:`viewseg.data.release`, read with ``release``, a :class:`~viewseg.data.release.ReleaseOptions`, default
    the train split); anything else is a dataset written by viewseg-render (:func:`~viewseg.data.layout.find_scenes`,
    :func:`load_scene`)."""
    from viewseg.data.release import is_release_root, load_release_scenes

    if is_release_root(root):
        return load_release_scenes(root, scenes, label_set, release)
    return [load_scene(f, label_set) for f in find_scenes(root, scenes)]
