"""The writer of a scene folder (layout in :mod:`viewseg.data.layout`); the render stage calls it.

Resumable: every file is written atomically (temp + rename, :mod:`viewseg.core.io`) and a view
counts as done when all its files exist, so rerunning after a kill writes only the missing views and ends with the
same files. The manifest's ``settings`` identify a render: a folder holding another render is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from viewseg.core.camera import Intrinsics
from viewseg.core.io import copy_file, write_npy, write_text
from viewseg.data import images, layout
from viewseg.labelmaps import IGNORE_INDEX, LabelSet
from viewseg.trajectories.pairs import Pair, PairConfig


class DatasetError(ValueError):
    """An output folder that cannot be used (e.g. it holds a render with other settings); names the folder."""


class SceneWriter:
    """Writes one scene folder ``out``; ``float_depth`` adds ``depth_float/NNNNNN.npy`` to every view."""

    def __init__(self, out: str | Path, float_depth: bool = False):
        self.out = Path(out)
        self.float_depth = bool(float_depth)

    # ------------------------------------------------------------------------------------------ state

    def existing_state(self, settings: dict) -> str | None:
        """State of a render already in the folder ('complete', 'rendering') or None; DatasetError when the
        folder holds something else (other settings, no manifest but files, an unreadable manifest)."""
        manifest = self.out / layout.MANIFEST
        if not manifest.exists():
            if self.out.exists() and any(self.out.iterdir()):
                raise DatasetError(f"{self.out}: folder exists, is not empty and has no manifest.json; "
                                   f"choose another --out")
            return None
        try:
            old = json.loads(manifest.read_text())
        except json.JSONDecodeError as e:
            raise DatasetError(f"{manifest}: unreadable manifest ({e}); delete the folder to render again") from e
        if old.get("settings") != settings:
            diff = ", ".join(k for k in settings if old.get("settings", {}).get(k) != settings[k])
            raise DatasetError(f"{self.out}: holds a render with other settings; use another --out or delete the "
                               f"folder (differences in: {diff})")
        return old.get("state")

    def view_files(self, i: int) -> list[Path]:
        """Every file of view ``i``."""
        folders = layout.VIEW_FOLDERS + ((layout.DEPTH_FLOAT_FOLDER,) if self.float_depth else ())
        return [layout.view_file(self.out, d, i) for d in folders]

    def view_done(self, i: int) -> bool:
        return all(p.exists() for p in self.view_files(i))

    # ------------------------------------------------------------------------------------------ writing

    def prepare(self) -> None:
        """Create the folder and its per-view sub-folders."""
        for d in layout.VIEW_FOLDERS + ((layout.DEPTH_FLOAT_FOLDER,) if self.float_depth else ()):
            (self.out / d).mkdir(parents=True, exist_ok=True)

    def write_json(self, name: str, doc: dict) -> None:
        write_text(self.out / name, layout.dumps_json(doc))

    def write_manifest(self, manifest: dict) -> None:
        self.write_json(layout.MANIFEST, manifest)

    def write_cameras(self, intr: Intrinsics, c2w_opencv: np.ndarray) -> None:
        self.write_json(layout.CAMERAS, layout.cameras_json(intr, c2w_opencv))

    def copy_info_semantic(self, src: Path) -> None:
        copy_file(src, self.out / layout.INFO_SEMANTIC)

    def write_view(self, i: int, rgb: np.ndarray, instance: np.ndarray, semantic: np.ndarray,
                   depth: np.ndarray) -> None:
        """(H, W, 3) uint8 RGB, (H, W) instance ids, (H, W) uint8 classes, (H, W) planar depth in metres."""
        images.write_rgb(layout.view_file(self.out, "rgb", i), rgb)
        images.write_label16(layout.view_file(self.out, "instance", i), instance)
        images.write_label8(layout.view_file(self.out, "semantic", i), semantic)
        images.write_depth(layout.view_file(self.out, "depth", i), depth)
        if self.float_depth:
            write_npy(layout.view_file(self.out, layout.DEPTH_FLOAT_FOLDER, i), depth)

    def read_depths(self, intr: Intrinsics, num_views: int) -> np.ndarray:
        """(N, H, W) planar depth in metres of every view, as stored (pairs are chosen from these)."""
        return np.stack([images.read_depth(layout.view_file(self.out, "depth", i), (intr.height, intr.width))
                         for i in range(num_views)])

    def write_pairs(self, pairs: list[Pair], cfg: PairConfig) -> None:
        write_text(self.out / layout.PAIRS, layout.pairs_to_json(pairs, cfg) + "\n")

    def write_transforms(self, intr: Intrinsics, c2w_opencv: np.ndarray) -> None:
        self.write_json(layout.TRANSFORMS, layout.transforms_json(intr, c2w_opencv, images.DEPTH_SCALE))

    def write_semantic_nerf(self, c2w_opencv: np.ndarray, label_set: LabelSet) -> None:
        """Semantic-NeRF's sequence layout in ``semantic_nerf/``; class ids with 0 = void (0-based sets shift by 1)."""
        sn = self.out / "semantic_nerf"
        shift = 1 if 0 in label_set.valid_ids else 0
        for sub in ("rgb", "depth", "semantic_class", "semantic_instance"):
            (sn / sub).mkdir(parents=True, exist_ok=True)
        for i in range(len(c2w_opencv)):
            for folder, dst in (("rgb", f"rgb/rgb_{i}.png"), ("depth", f"depth/depth_{i}.png"),
                                ("instance", f"semantic_instance/semantic_instance_{i}.png")):
                if not (sn / dst).exists():
                    copy_file(layout.view_file(self.out, folder, i), sn / dst, link=True)
            sem = images.read_label8(layout.view_file(self.out, "semantic", i)).astype(np.int64)
            sem = np.where(sem == IGNORE_INDEX, 0, sem + shift)
            images.write_label8(sn / "semantic_class" / f"semantic_class_{i}.png", sem)
        lines = "".join(" ".join(f"{v:.9g}" for v in c2w.reshape(-1)) + "\n" for c2w in c2w_opencv)
        write_text(sn / "traj_w_c.txt", lines)
