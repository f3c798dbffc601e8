"""The dataset format: folder layout, view names and the JSON documents of a rendered scene, defined once.

``viewseg-render`` writes one folder per scene, ``OUT/<scene>/`` (:mod:`viewseg.data.writer`), and every reader
(:mod:`viewseg.data.scene`, :mod:`viewseg.data.pairs`, :mod:`viewseg.data.views`) reads it through this module::

    rgb/NNNNNN.png          8-bit RGB                                    (pixel encodings: viewseg.data.images)
    instance/NNNNNN.png     uint16 instance ids (the truth), 0 = nothing hit
    semantic/NNNNNN.png     uint8 class ids of the chosen label set, 255 = ignore
    depth/NNNNNN.png        uint16 planar depth, millimetres (``depth_scale`` in the manifest), 0 = nothing hit
    depth_float/NNNNNN.npy  float32 metres (with --float-depth)
    cameras.json            intrinsics + c2w_opencv per view, world frame named       (:func:`cameras_json`)
    pairs.json              target view -> 4 source views, with overlaps             (:func:`pairs_to_json`)
    info_semantic.json      copy of the scene's, so any label set can be derived from instance/
    transforms.json         nerfstudio (OpenGL c2w, depth_file_path)                 (:func:`transforms_json`)
    semantic_nerf/          Semantic-NeRF's layout (with --semantic-nerf)
    contact_sheet.png       a few views: RGB | semantic colours | depth
    manifest.json           renderer + versions, settings, label set, depth scale, state ('rendering' / 'complete')

View ``i`` is named :func:`view_name` ``(i)`` = ``f"{i:06d}"`` in every folder. Poses are ``c2w_opencv`` and depth
is planar z-depth (conventions of :mod:`viewseg.core.camera`).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from viewseg.core.camera import Intrinsics, c2w_opencv_to_gl
from viewseg.trajectories.pairs import Pair, PairConfig

#: Version of the scene folder layout (``manifest.json["format_version"]``).
FORMAT_VERSION = 1
#: Per-view image folders every view has, in this order.
VIEW_FOLDERS = ("rgb", "instance", "semantic", "depth")
#: Optional per-view float depth folder (``.npy``).
DEPTH_FLOAT_FOLDER = "depth_float"
MANIFEST = "manifest.json"
CAMERAS = "cameras.json"
PAIRS = "pairs.json"
INFO_SEMANTIC = "info_semantic.json"
TRANSFORMS = "transforms.json"
CONTACT_SHEET = "contact_sheet.png"

PAIRS_FORMAT = "viewseg-pairs"
PAIRS_VERSION = 1


class DatasetFolderError(ValueError):
    """A dataset or scene folder that cannot be read (missing, incomplete render, bad file); names the path."""


def view_name(i: int) -> str:
    """The file stem of view ``i`` in every per-view folder: ``000012``."""
    return f"{int(i):06d}"


def view_file(scene_dir: str | Path, folder: str, i: int) -> Path:
    """``scene_dir/<folder>/<view_name(i)>.png`` (``.npy`` in :data:`DEPTH_FLOAT_FOLDER`)."""
    ext = ".npy" if folder == DEPTH_FLOAT_FOLDER else ".png"
    return Path(scene_dir) / folder / f"{view_name(i)}{ext}"


def dumps_json(obj) -> str:
    """The text of every JSON document of the dataset (``indent=1``, trailing newline)."""
    return json.dumps(obj, indent=1) + "\n"


def read_json(path: Path, what: str) -> dict:
    """A scene's JSON document; DatasetFolderError naming the file when it is missing or unreadable."""
    if not path.is_file():
        raise DatasetFolderError(f"{path.parent}: no {path.name} ({what}); render the scene with viewseg-render")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DatasetFolderError(f"{path}: unreadable JSON ({e})") from None
    if not isinstance(doc, dict):
        raise DatasetFolderError(f"{path}: expected a JSON object at the top level, got {type(doc).__name__}")
    return doc


# ---------------------------------------------------------------------------------------------- cameras.json


def cameras_json(intr: Intrinsics, c2w_opencv: np.ndarray) -> dict:
    """``cameras.json``: the conventions in words, the intrinsics and every view's ``c2w_opencv`` (N, 4, 4)."""
    return {
        "world": "replica (Z-up, metres)",
        "camera_axes": "opencv (x right, y down, z forward)",
        "pose": "c2w_opencv: camera-to-world 4x4, row-major",
        "pixel_convention": "pixel (row i, col j) centre at (u, v) = (j + 0.5, i + 0.5)",
        "intrinsics": intr.to_dict(),
        "frames": [{"index": i, "name": view_name(i), "c2w_opencv": c2w.tolist()} for i, c2w in enumerate(c2w_opencv)],
    }


def read_cameras(path: Path) -> tuple[Intrinsics, np.ndarray]:
    """Inverse of :func:`cameras_json`: the intrinsics and (N, 4, 4) float64 c2w_opencv, views in index order.

    Checked: ``intrinsics`` present and valid (:class:`Intrinsics` rejects non-positive or non-finite focal
    lengths and a principal point outside the image), ``frames`` a list of ``{"index": int, "c2w_opencv":
    4x4}`` with the indices 0..N-1, every pose finite with the bottom row (0, 0, 0, 1). DatasetFolderError
    names the file and the problem.
    """
    cams = read_json(path, "intrinsics and poses")

    def bad(problem: str) -> DatasetFolderError:
        return DatasetFolderError(f"{path}: {problem}")

    if not isinstance(cams.get("intrinsics"), dict):
        raise bad("no 'intrinsics' object (width, height, fx, fy, cx, cy)" if "intrinsics" not in cams
                  else f"'intrinsics' must be an object, got {type(cams['intrinsics']).__name__}")
    try:
        intr = Intrinsics.from_dict(cams["intrinsics"])
    except KeyError as e:
        raise bad(f"intrinsics: missing field {e.args[0]!r}") from None
    except (TypeError, ValueError) as e:
        raise bad(f"intrinsics: {e}") from None
    frames = cams.get("frames")
    if not isinstance(frames, list) or not frames:
        raise bad("no 'frames' list (one entry per view)" if frames is None else "'frames' must be a non-empty list")
    poses = {}
    for k, f in enumerate(frames):
        if not isinstance(f, dict) or "index" not in f or "c2w_opencv" not in f:
            raise bad(f"frames[{k}]: expected an object with 'index' and 'c2w_opencv'")
        index = f["index"]
        if not isinstance(index, int) or isinstance(index, bool):
            raise bad(f"frames[{k}].index: expected an integer, got {index!r}")
        if index in poses:
            raise bad(f"frames[{k}].index: view {index} appears twice")
        try:
            c2w = np.asarray(f["c2w_opencv"], dtype=np.float64)
        except (TypeError, ValueError):
            c2w = None
        if c2w is None or c2w.shape != (4, 4):
            raise bad(f"frames[{k}].c2w_opencv: expected a 4x4 matrix of numbers (view {index})")
        if not np.isfinite(c2w).all():
            raise bad(f"frames[{k}].c2w_opencv: {int((~np.isfinite(c2w)).sum())} NaN/inf entries (view {index})")
        if not np.allclose(c2w[3], (0.0, 0.0, 0.0, 1.0), atol=1e-6):
            raise bad(f"frames[{k}].c2w_opencv: bottom row is {c2w[3].tolist()}, not [0, 0, 0, 1] (view {index})")
        poses[index] = c2w
    if sorted(poses) != list(range(len(poses))):
        got = sorted(poses)
        raise bad(f"frame indices are not 0..{len(poses) - 1} (got {got[:8]}{' ...' if len(got) > 8 else ''})")
    return intr, np.stack([poses[i] for i in range(len(poses))])  # (N, 4, 4)


def transforms_json(intr: Intrinsics, c2w_opencv: np.ndarray, depth_scale: float) -> dict:
    """nerfstudio's ``transforms.json``: OpenGL camera-to-world, depth PNGs in units of ``depth_scale`` metres."""
    return {
        "camera_model": "OPENCV",
        "fl_x": intr.fx, "fl_y": intr.fy, "cx": intr.cx, "cy": intr.cy, "w": intr.width, "h": intr.height,
        "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        "depth_unit_scale_factor": depth_scale,
        "frames": [
            {
                "file_path": f"rgb/{view_name(i)}.png",
                "depth_file_path": f"depth/{view_name(i)}.png",
                "transform_matrix": c2w_opencv_to_gl(c2w).tolist(),
            }
            for i, c2w in enumerate(c2w_opencv)
        ],
    }


# ---------------------------------------------------------------------------------------------- pairs.json


def pairs_to_json(pairs: list[Pair], cfg: PairConfig | None = None) -> str:
    """The text of ``pairs.json``: ``{"format", "version", "config" (the rules used, or null), "pairs": [...]}``,
    each pair ``{"target", "sources", "overlaps", "translations", "rotations_deg"}``."""
    doc = {
        "format": PAIRS_FORMAT,
        "version": PAIRS_VERSION,
        "config": None if cfg is None else dataclasses.asdict(cfg),
        "pairs": [dataclasses.asdict(p) for p in pairs],
    }
    return json.dumps(doc, indent=1)


def pairs_from_json(text: str) -> list[Pair]:
    """Inverse of :func:`pairs_to_json`; ``ValueError`` for anything else."""
    doc = json.loads(text)
    if not isinstance(doc, dict) or doc.get("format") != PAIRS_FORMAT or doc.get("version") != PAIRS_VERSION:
        raise ValueError(f"not a {PAIRS_FORMAT} version {PAIRS_VERSION} document")
    out = []
    for i, p in enumerate(doc["pairs"]):
        n = len(p["sources"])
        if any(len(p[key]) != n for key in ("overlaps", "translations", "rotations_deg")):
            raise ValueError(f"pairs[{i}]: sources, overlaps, translations and rotations_deg differ in length")
        out.append(
            Pair(
                target=int(p["target"]),
                sources=tuple(int(s) for s in p["sources"]),
                overlaps=tuple(float(x) for x in p["overlaps"]),
                translations=tuple(float(x) for x in p["translations"]),
                rotations_deg=tuple(float(x) for x in p["rotations_deg"]),
            )
        )
    return out


def read_pairs(path: Path) -> list[Pair]:
    """A scene's ``pairs.json``; DatasetFolderError naming the file when it is missing or malformed."""
    if not path.is_file():
        raise DatasetFolderError(f"{path.parent}: no {path.name}; rerun viewseg-render on it")
    try:
        return pairs_from_json(path.read_text())
    except (ValueError, KeyError) as e:
        raise DatasetFolderError(f"{path}: {e}") from e


# ---------------------------------------------------------------------------------------------- manifest.json


def read_manifest(scene_dir: Path, complete: bool = True) -> dict:
    """A scene's ``manifest.json``; with ``complete``, DatasetFolderError unless its render has finished."""
    manifest = read_json(scene_dir / MANIFEST, "the render's manifest")
    if complete and manifest.get("state") != "complete":
        raise DatasetFolderError(f"{scene_dir}: render is not complete (manifest state {manifest.get('state')!r}); "
                                 f"rerun viewseg-render on it to finish")
    return manifest


def find_scenes(root: str | Path, scenes=None) -> list[Path]:
    """Scene folders of a dataset: the named ones under ``root``, or every sub-folder holding a manifest.json.

    ``root`` may also be one scene folder itself (it holds manifest.json). Raises :class:`DatasetFolderError`
    naming the folder when a named scene is missing or nothing is found.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetFolderError(f"{root}: dataset folder not found")
    if scenes:
        out = []
        for name in scenes:
            folder = root / name
            if not folder.is_dir():
                have = sorted(p.name for p in root.iterdir() if (p / MANIFEST).is_file())
                raise DatasetFolderError(f"{folder}: scene folder not found (scenes under {root}: {have})")
            out.append(folder)
        return out
    if (root / MANIFEST).is_file():
        return [root]
    out = sorted(p for p in root.iterdir() if p.is_dir() and (p / MANIFEST).is_file())
    if not out:
        raise DatasetFolderError(f"{root}: no scene folder (a sub-folder with manifest.json) found")
    return out
