"""The official ViewSeg release's pair data as a second dataset source, beside viewseg-render's format.

The release (facebookresearch/viewseg) describes each split of a dataset by one file in the dataset folder
(``DATA_ROOT/hypersim/``, ``DATA_ROOT/replica/``)::

    cameras_{split}.pt      split = train | val | test; torch.save of a list of entries
    entry                   {"source": [view, ...], "target": [view], "pair_id": ...}
    view                    {"R": (3, 3), "T": (3,), "focal_length": one number or (fx, fy),
                             "img_path", "sem_path", "depth_path": paths relative to the image root,
                             "camera_idx", "scene_id", "meters_per_asset"}

``R``, ``T`` and ``focal_length`` are a PyTorch3D ``PerspectiveCameras`` (row-vector world-to-view, view axes x
left, y up; focal length in NDC units, principal point at the image centre unless a view has a
``principal_point``, also NDC). They become ``c2w_opencv`` and pixel intrinsics only through
:func:`viewseg.core.camera.pytorch3d_to_c2w_opencv` and :func:`viewseg.core.camera.intrinsics_from_ndc`, the
latter with each view's own image size (read from its image).

The per-view files, decided by their extension (as the release's own reader does):

=========================  =========================================================================
``img_path`` (PNG / JPG)   8-bit RGB
``sem_path`` ``.hdf5``     Hypersim: array ``"dataset"`` of NYU-40 ids 1..40, 0 or negative = unlabeled;
                           mapped to the chosen label set (``nyu37``: the release's own ``id - 1``
                           with 37, 38, 39 and negatives ignored, i.e. NYU-40 1..37 -> 0..36)
``sem_path`` ``.npy``      Replica: ids of the release's 37 classes (= ``nyu37`` ids 0..36), negative = ignore
``depth_path`` ``.hdf5``   Hypersim: array ``"dataset"``, the DISTANCE from the camera centre along each pixel's
                           ray; turned into planar depth with the view's own intrinsics
                           (:func:`viewseg.core.camera.ray_distance_to_planar_depth`); NaN = no hit
``depth_path`` ``.npy``    Replica: planar z-depth (assumed, as the release's reader uses it unconverted)
=========================  =========================================================================

Depth units: Hypersim names its files ``depth_meters`` and the release's reader never scales depth, so depth is
read as metres (:attr:`ReleaseOptions.depth_units` ``"metres"``); ``"asset"`` multiplies every depth by the view's
``meters_per_asset`` instead, for files found to hold asset units. Poses are used as stored (their world units
are the release's; viewseg does not rescale them). A view without ``sem_path`` / ``depth_path`` (None) reads as
all-ignore / all-no-hit (0).

The image root (the folder the per-view paths are relative to): the release reads Hypersim's files under
``DATA_ROOT/hypersim_renderings`` and Replica's under ``DATA_ROOT``. :attr:`ReleaseOptions.image_root` names it;
"" tries the dataset folder, then its sibling ``hypersim_renderings``, then its parent (``DATA_ROOT``), and takes
the first that holds the first view's image.

Scenes are the entries' ``scene_id`` (in order of first appearance); a scene's views are its distinct views (same
files and camera) in order of first appearance; each entry is one :class:`viewseg.trajectories.pairs.Pair` of
view indices (``overlaps`` NaN: the release does not store them). :class:`ReleaseScene` has the interface of
:class:`viewseg.data.scene.DatasetScene` that :class:`viewseg.data.pairs.PairDataset` and
:class:`viewseg.data.views.ViewDataset` use, so training, evaluation and the studies read either source.

Safety: the split file is read with ``torch.load(weights_only=True)`` only: plain containers, numbers, strings
and tensors. A file that pickles anything else is refused (:class:`~viewseg.data.layout.DatasetFolderError`);
code stored in it never runs.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from viewseg.core.camera import Intrinsics, intrinsics_from_ndc, pytorch3d_to_c2w_opencv, ray_distance_to_planar_depth
from viewseg.core.rotations import rotation_angle_deg
from viewseg.data import images
from viewseg.core.io import FileFormatError, read_npy
from viewseg.data.images import ImageFileError
from viewseg.data.layout import DatasetFolderError
from viewseg.data.scene import ViewImages, nearest_resize, resize_rgb
from viewseg.labelmaps import IGNORE_INDEX, LabelSet, conversion_table
from viewseg.trajectories.pairs import Pair

#: The splits of a release dataset folder, one ``cameras_{split}.pt`` each.
SPLITS = ("train", "val", "test")
#: Units of the stored depth: ``metres`` as read, or ``asset`` (times the view's ``meters_per_asset``).
DEPTH_UNITS = ("metres", "asset")
#: The sibling folder of the dataset folder that holds Hypersim's images in the release.
HYPERSIM_RENDERINGS = "hypersim_renderings"
#: Per-view semantic file extension -> (the label set its ids belong to, the largest valid id).
_SEMANTIC_VOCAB = {".hdf5": ("nyu40", 40), ".npy": ("nyu37", 36)}
_DEPTH_EXTS = (".hdf5", ".npy")
_VIEW_KEYS = ("R", "T", "focal_length", "img_path", "sem_path", "depth_path", "scene_id")


@dataclass(frozen=True)
class ReleaseOptions:
    """How to read a release dataset folder (ignored for datasets written by viewseg-render)."""

    split: str = "train"
    """Which ``cameras_{split}.pt`` to read (:data:`SPLITS`); a ``cameras_*.pt`` file given as the root wins."""
    image_root: str = ""
    """Folder the per-view paths are relative to; "" = the first of the dataset folder, its sibling
    ``hypersim_renderings`` and its parent that holds the first view's image."""
    depth_units: str = "metres"
    """``metres``: depth files hold metres; ``asset``: asset units, multiplied by ``meters_per_asset``."""

    def __post_init__(self):
        if self.split not in SPLITS:
            raise ValueError(f"release split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if self.depth_units not in DEPTH_UNITS:
            raise ValueError(f"release depth units must be one of {', '.join(DEPTH_UNITS)}, got {self.depth_units!r}")


def cameras_file(folder: str | Path, split: str) -> Path:
    """``folder/cameras_{split}.pt``."""
    return Path(folder) / f"cameras_{split}.pt"


def is_release_root(root: str | Path) -> bool:
    """True for a ``cameras_{split}.pt`` file or a folder holding one (the release's format)."""
    root = Path(root)
    if root.is_file():
        return re.fullmatch(r"cameras_\w+\.pt", root.name) is not None
    return root.is_dir() and any(cameras_file(root, s).is_file() for s in SPLITS)


def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def read_entries(path: Path) -> list:
    """The split file's entries, loaded with ``torch.load(weights_only=True)`` and nothing else.

    Raises :class:`DatasetFolderError` naming the file when it is missing, is not a torch-saved file, or pickles
    objects other than plain data (the restricted unpickler refuses them before anything runs)."""
    if not path.is_file():
        have = [cameras_file(path.parent, s).name for s in SPLITS if cameras_file(path.parent, s).is_file()]
        raise DatasetFolderError(f"{path}: no such split file (the folder has {have or 'no cameras_*.pt'})")
    try:
        entries = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - every way the restricted unpickler or the reader can fail
        text = str(e)
        found = re.search(r"Unsupported global: GLOBAL ([\w.]+)", text)
        detail = re.search(r"WeightsUnpickler error:\s*(\S[^\n]*)", text)
        if found:
            why = (f"it pickles {found.group(1)}, which is not plain data (tensors, lists, dicts, numbers, strings); "
                   f"viewseg reads this file only as plain data and never runs code stored in it")
        elif detail:
            why = (f"the restricted unpickler stops at {detail.group(1).strip()!r}: not a file written by torch.save, "
                   f"or one that pickles objects other than plain data (viewseg never runs code stored in it)")
        else:
            first = text.splitlines()[0][:200] if text else ""
            note = f": {first}" if first and "weights" not in first.lower() else ""
            why = f"not a file written by torch.save ({type(e).__name__}{note})"
        raise DatasetFolderError(f"{path}: cannot read the release's entries: {why}") from None
    if not isinstance(entries, (list, tuple)):
        raise DatasetFolderError(f"{path}: expected a list of entries, got {type(entries).__name__}")
    return list(entries)


def _numbers(value, sizes: tuple[int, ...], what: str) -> np.ndarray:
    """``value`` (tensor, array, list or number) as a flat float64 array of one of ``sizes`` numbers (any shape,
    e.g. a (1, 3, 3) R); ValueError naming ``what``."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().double().numpy()
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be numbers, got {_short(value)}") from None
    if a.size not in sizes:
        raise ValueError(f"{what} must hold {' or '.join(map(str, sizes))} numbers, got shape {np.shape(value)}")
    if not np.isfinite(a).all():
        raise ValueError(f"{what} has NaN/inf entries")
    return a


@dataclass(frozen=True)
class ReleaseView:
    """One distinct view of a release scene, its files resolved."""

    img: Path
    sem: Path | None
    depth: Path | None
    focal_ndc: tuple[float, float]
    """(fx, fy) NDC units (:func:`viewseg.core.camera.intrinsics_from_ndc`)."""
    principal_point_ndc: tuple[float, float] | None
    """(px, py) NDC units, or None = the image centre."""
    meters_per_asset: float | None
    where: str
    """Where the split file names it first, for messages: ``cameras_train.pt entry 3 (pair_id 'x') target view``."""

    def intrinsics(self, width: int, height: int) -> Intrinsics:
        """The view's pixel intrinsics for its stored image size."""
        return intrinsics_from_ndc(self.focal_ndc, width, height, self.principal_point_ndc)


def _check_present(path: Path, view: ReleaseView, key: str, root: Path) -> None:
    if not path.is_file():
        rel = path.relative_to(root) if path.is_relative_to(root) else path
        raise ImageFileError(path, f"missing: {view.where} has {key} {str(rel)!r} (relative to the image root {root}; "
                                   f"set data.release_image_root if the paths are relative to another folder)")


def _read_array(path: Path) -> np.ndarray:
    """The array of a per-view ``.hdf5`` (key ``"dataset"``; h5py imported here, only when needed) or ``.npy``."""
    if path.suffix == ".npy":
        try:
            return read_npy(path)
        except FileFormatError as e:
            raise ImageFileError(e.path, e.problem) from None
    try:
        import h5py
    except ImportError:
        raise ImageFileError(path, "reading .hdf5 files needs h5py (pip install h5py)") from None
    try:
        with h5py.File(path, "r") as f:
            if "dataset" not in f:
                raise ImageFileError(path, f"no array 'dataset' in the HDF5 file (keys {sorted(f.keys())})")
            return np.asarray(f["dataset"])
    except OSError as e:
        raise ImageFileError(path, f"not a readable HDF5 file ({e})") from None


@dataclass(frozen=True)
class ReleaseScene:
    """One ``scene_id`` of a release split file, with the interface of :class:`viewseg.data.scene.DatasetScene`."""

    name: str
    """The entries' ``scene_id``."""
    folder: Path
    """The dataset folder holding the split file."""
    source: Path
    """The split file (``cameras_{split}.pt``)."""
    image_root: Path
    """The folder the views' paths are relative to."""
    intrinsics: Intrinsics
    """The first view's intrinsics at its stored size (views may differ: :meth:`load_view` gives each its own)."""
    c2w: np.ndarray
    """(N, 4, 4) float64 c2w_opencv of every view."""
    views: tuple[ReleaseView, ...]
    """The N distinct views."""
    pairs: tuple[Pair, ...]
    """One pair per entry of the scene (view indices)."""
    label_set: LabelSet
    """The label set class ids are mapped to."""
    depth_units: str
    """:data:`DEPTH_UNITS`."""

    @property
    def num_views(self) -> int:
        return len(self.c2w)

    def load_view(self, view: int, size: tuple[int, int] | None = None) -> ViewImages:
        """View ``view`` resized to ``size`` = (W, H) (None = as stored); RGB area / bilinear, labels and depth
        nearest (as :meth:`viewseg.data.scene.DatasetScene.load_view`). ImageFileError names a missing or bad
        file (and, when missing, the entry that names it)."""
        v = self.views[view]
        _check_present(v.img, v, "img_path", self.image_root)
        rgb = images.read_rgb(v.img)  # (H, W, 3) uint8; cv2 reads PNG and JPG
        H, W = rgb.shape[:2]
        intr = v.intrinsics(W, H)
        sem = np.full((H, W), IGNORE_INDEX, dtype=np.uint8)
        if v.sem is not None:
            _check_present(v.sem, v, "sem_path", self.image_root)
            sem = self._semantic(_read_array(v.sem), v.sem, (H, W))
        depth = np.zeros((H, W), dtype=np.float32)
        if v.depth is not None:
            _check_present(v.depth, v, "depth_path", self.image_root)
            depth = self._depth(_read_array(v.depth), v, intr)
        w, h = size if size is not None else (W, H)
        rgb = resize_rgb(rgb, w, h).astype(np.float32) / 255.0
        return ViewImages(rgb, nearest_resize(sem, w, h).astype(np.int64), nearest_resize(depth, w, h),
                          intr.resized(w, h))

    def _semantic(self, ids: np.ndarray, path: Path, shape: tuple[int, int]) -> np.ndarray:
        """(H, W) uint8 ids of the label set from the file's ids (:data:`_SEMANTIC_VOCAB`)."""
        vocab, top = _SEMANTIC_VOCAB[path.suffix]
        ids = np.squeeze(ids)
        if ids.shape != shape:
            raise ImageFileError(path, f"semantic array is {ids.shape}, its image is {shape}")
        if not np.issubdtype(ids.dtype, np.integer):
            if not np.issubdtype(ids.dtype, np.floating) or not np.all(ids == np.round(ids)):
                raise ImageFileError(path, f"semantic ids must be integers, got dtype {ids.dtype}")
        ids = ids.astype(np.int64)
        if ids.size and ids.max() > top:
            raise ImageFileError(path, f"{vocab} ids must be <= {top} (negative = unlabeled), got {ids.max()}")
        table = conversion_table(vocab, self.label_set)  # (256,) uint8
        return np.where(ids >= 0, table[np.clip(ids, 0, 255)], IGNORE_INDEX).astype(np.uint8)

    def _depth(self, stored: np.ndarray, view: ReleaseView, intr: Intrinsics) -> np.ndarray:
        """(H, W) float32 planar metres, 0 = no hit, from the stored distance (.hdf5) or planar depth (.npy)."""
        path = view.depth
        stored = np.squeeze(stored)
        if stored.shape != (intr.height, intr.width) or not np.issubdtype(stored.dtype, np.number):
            raise ImageFileError(path, f"depth must be a {intr.width}x{intr.height} array of numbers, got "
                                       f"shape {stored.shape} dtype {stored.dtype}")
        stored = stored.astype(np.float64)
        if self.depth_units == "asset":
            if view.meters_per_asset is None:
                raise ImageFileError(path, f"depth units 'asset' need meters_per_asset, which {view.where} lacks")
            stored = stored * view.meters_per_asset
        if path.suffix == ".hdf5":
            return ray_distance_to_planar_depth(stored, intr)
        valid = np.isfinite(stored) & (stored > 0)
        return np.where(valid, stored, 0.0).astype(np.float32)


def _view_record(view, where: str, root: Path, ctx: str) -> tuple[str, tuple, dict]:
    """(scene name, identity key, parsed fields) of one view dict; DatasetFolderError naming ``ctx``."""
    if not isinstance(view, dict):
        raise DatasetFolderError(f"{ctx}: expected a view dict, got {type(view).__name__}")
    missing = [k for k in _VIEW_KEYS if k not in view]
    if missing:
        raise DatasetFolderError(f"{ctx}: view lacks {missing} (has {sorted(map(str, view))})")
    try:
        R = _numbers(view["R"], (9,), "R").reshape(3, 3)
        T = _numbers(view["T"], (3,), "T")
        f = _numbers(view["focal_length"], (1, 2), "focal_length")
        pp = view.get("principal_point")
        pp = None if pp is None else tuple(float(x) for x in _numbers(pp, (2,), "principal_point"))
        mpa = view.get("meters_per_asset")
        mpa = None if mpa is None else float(_numbers(mpa, (1,), "meters_per_asset")[0])
    except ValueError as e:
        raise DatasetFolderError(f"{ctx}: {e}") from None
    if f.min() <= 0:
        raise DatasetFolderError(f"{ctx}: focal_length must be positive (NDC units), got {f.tolist()}")
    focal = (float(f[0]), float(f[-1]))
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-4 or np.linalg.det(R) < 0:
        raise DatasetFolderError(f"{ctx}: R is not a rotation matrix (R^T R != I or det < 0): {R.tolist()}")
    paths = {}
    for key in ("img_path", "sem_path", "depth_path"):
        rel = view[key]
        if rel is None and key != "img_path":
            paths[key] = None
            continue
        if not isinstance(rel, str) or not rel:
            raise DatasetFolderError(f"{ctx}: {key} must be a relative path string, got {_short(rel)}")
        ext = Path(rel).suffix
        if key == "sem_path" and ext not in _SEMANTIC_VOCAB or key == "depth_path" and ext not in _DEPTH_EXTS:
            known = list(_SEMANTIC_VOCAB) if key == "sem_path" else list(_DEPTH_EXTS)
            raise DatasetFolderError(f"{ctx}: {key} {rel!r}: unknown file type (expected one of {known})")
        paths[key] = root / rel
    name = str(view["scene_id"])
    if not name or name in (".", "..") or "/" in name or "\\" in name:
        raise DatasetFolderError(f"{ctx}: scene_id {name!r} cannot name a scene (used as a folder name)")
    key = (view["img_path"], view["sem_path"], view["depth_path"], tuple(R.ravel()), tuple(T), focal, pp)
    return name, key, dict(img=paths["img_path"], sem=paths["sem_path"], depth=paths["depth_path"], focal_ndc=focal,
                           principal_point_ndc=pp, meters_per_asset=mpa, where=where, R=R, T=T)


def _image_root(folder: Path, entries: list, options: ReleaseOptions, path: Path) -> Path:
    """The folder the per-view paths are relative to (:attr:`ReleaseOptions.image_root`, or found)."""
    view = entries[0]["target"][0] if entries else None
    first = view.get("img_path") if isinstance(view, dict) else None
    if options.image_root:
        root = Path(options.image_root)
        if not root.is_dir():
            raise DatasetFolderError(f"{root}: image root (data.release_image_root) not found")
        return root
    candidates = [folder, folder.parent / HYPERSIM_RENDERINGS, folder.parent]
    for root in candidates:
        if isinstance(first, str) and (root / first).is_file():
            return root
    raise DatasetFolderError(f"{path}: entry 0's target image {first!r} is under none of "
                             f"{[str(c) for c in candidates]}; set data.release_image_root to the folder the "
                             f"release's paths are relative to")


def load_release_scenes(root: str | Path, scenes: Sequence[str] | None, label_set: LabelSet,
                        options: ReleaseOptions | None = None) -> list[ReleaseScene]:
    """The scenes of a release split (``root`` = the dataset folder, or a ``cameras_*.pt`` file, which then
    decides the split), optionally only those named ``scenes``; DatasetFolderError naming the file and entry."""
    options = options or ReleaseOptions()
    root = Path(root)
    path = root if root.is_file() else cameras_file(root, options.split)
    folder = path.parent
    entries = read_entries(path)
    for k, e in enumerate(entries):
        if not (isinstance(e, dict) and isinstance(e.get("source"), (list, tuple)) and e["source"]
                and isinstance(e.get("target"), (list, tuple)) and len(e["target"]) == 1):
            raise DatasetFolderError(f"{path}: entry {k}: expected a dict with a non-empty 'source' list of views "
                                     f"and a 'target' list of one view, got {_short(e)}")
    image_root = _image_root(folder, entries, options, path)
    views: dict[str, dict[tuple, int]] = {}  # scene -> view key -> view index
    records: dict[str, list[dict]] = {}  # scene -> parsed views in index order
    pair_ids: dict[str, list[tuple[int, tuple[int, ...]]]] = {}
    for k, e in enumerate(entries):
        pid = _short(e.get("pair_id"), 40)
        ids, scene_names = [], set()
        for role, j, view in [("source", j, v) for j, v in enumerate(e["source"])] + [("target", 0, e["target"][0])]:
            where = f"{path.name} entry {k} (pair_id {pid}) {role} view {j}"
            name, key, rec = _view_record(view, where, image_root, f"{path}: entry {k} {role} view {j}")
            scene_names.add(name)
            index = views.setdefault(name, {}).setdefault(key, len(views[name]))
            if index == len(records.setdefault(name, [])):
                records[name].append(rec)
            ids.append(index)
        if len(scene_names) != 1:
            raise DatasetFolderError(f"{path}: entry {k}: its views come from several scenes {sorted(scene_names)}")
        pair_ids.setdefault(scene_names.pop(), []).append((ids[-1], tuple(ids[:-1])))
    if scenes:
        unknown = [s for s in scenes if s not in records]
        if unknown:
            raise DatasetFolderError(f"{path}: no scene {unknown} (scenes: {list(records)})")
        names = list(scenes)
    else:
        names = list(records)
    if not names:
        raise DatasetFolderError(f"{path}: no entries")
    for ext in {r["sem"].suffix for n in names for r in records[n] if r["sem"] is not None}:
        try:
            conversion_table(_SEMANTIC_VOCAB[ext][0], label_set)
        except ValueError as e:
            raise DatasetFolderError(f"{path}: the {ext} semantics hold {_SEMANTIC_VOCAB[ext][0]} ids: {e}") from None
    out = []
    for name in names:
        recs = records[name]
        c2w = pytorch3d_to_c2w_opencv(np.stack([r["R"] for r in recs]), np.stack([r["T"] for r in recs]))  # (N, 4, 4)
        rviews = tuple(ReleaseView(**{k: v for k, v in r.items() if k not in ("R", "T")}) for r in recs)
        first = rviews[0]
        _check_present(first.img, first, "img_path", image_root)
        try:
            from PIL import Image

            with Image.open(first.img) as im:  # reads the header only
                width, height = im.size
        except OSError as e:
            raise ImageFileError(first.img, f"not a readable image ({e})") from None
        pairs = tuple(
            Pair(target=t, sources=src, overlaps=tuple(math.nan for _ in src),
                 translations=tuple(float(np.linalg.norm(c2w[t, :3, 3] - c2w[s, :3, 3])) for s in src),
                 rotations_deg=tuple(float(rotation_angle_deg(c2w[t], c2w[s])) for s in src))
            for t, src in pair_ids[name])
        out.append(ReleaseScene(name, folder, path, image_root, first.intrinsics(width, height), c2w, rviews, pairs,
                                label_set, options.depth_units))
    return out
