"""The writer of a scene folder (layout in :mod:`viewseg.data.layout`); the render stage calls it.

Resumable: every file is written atomically (temp + rename, :mod:`viewseg.core.io`) and a view counts as done
when all its files exist and decode (PNGs of the expected size and type, the ``.npy`` of the expected shape), so
rerunning after a kill writes only the missing or broken views and ends with the same files. Temporary files a
killed run left behind (``.NAME.XXXXXXXX.tmp``) are never output: :meth:`SceneWriter.remove_temp_files` deletes
them when a render starts or resumes. The manifest's ``settings`` and ``inputs`` (a digest of the scene files the
render read) identify a render: a folder holding a render with other settings, or of other scene content, is
refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from viewseg.core.camera import Intrinsics
from viewseg.core.io import (FileFormatError, copy_file, is_temp_file, read_npy, remove_stale_temp_files, write_npy,
                             write_text)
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

    def existing_state(self, settings: dict, inputs: dict | None = None) -> str | None:
        """State of a render already in the folder ('complete', 'rendering') or None (nothing there yet).

        ``inputs``: the digest of the scene files this render reads (``{relative path: {"bytes", "blake2b"}}``);
        when given, the folder's render must have been made from the same content.

        Raises:
            DatasetError: naming the folder, when it holds something else: files but no manifest.json, an
                unreadable manifest, a render with other settings, or one made from other content of the scene
                folder (``settings["source"]``), or a partial render that recorded no content digest. A render
                whose recorded digest equals ``inputs`` may name another ``source`` path: the scene folder (with
                the output folder, e.g. a copied benchmark folder) was moved or copied
                (:func:`viewseg.render.dataset.render_scene` then records the new path).
        """
        if self.out.exists() and not self.out.is_dir():
            raise DatasetError(f"{self.out}: exists and is not a folder; choose another --out")
        manifest = self.out / layout.MANIFEST
        if not manifest.exists():
            if self._has_output_files():
                raise DatasetError(f"{self.out}: folder exists, is not empty and has no manifest.json; "
                                   f"choose another --out")
            return None
        try:
            old = json.loads(manifest.read_text())
        except json.JSONDecodeError as e:
            raise DatasetError(f"{manifest}: unreadable manifest ({e}); delete the folder to render again") from e
        if not isinstance(old, dict):
            raise DatasetError(f"{manifest}: unreadable manifest (not a JSON object); delete the folder to render "
                               f"again")
        old_settings = old.get("settings")
        if isinstance(old_settings, dict) and inputs is not None and old.get("inputs") == inputs:
            # the same scene content (its digest) at another path: a moved or copied scene folder, the same render
            old_settings = {**old_settings, "source": settings.get("source")}
        if old_settings != settings:
            diff = ", ".join(k for k in settings if (old_settings or {}).get(k) != settings[k])
            raise DatasetError(f"{self.out}: holds a render with other settings; use another --out or delete the "
                               f"folder (differences in: {diff})")
        state = old.get("state")
        if inputs is not None:
            recorded = old.get("inputs")
            source = settings.get("source", "the scene folder")
            if recorded is None:
                if state != "complete":  # a partial render of unknown content: its views may be of another room
                    raise DatasetError(f"{self.out}: holds a partial render of {source} that recorded no digest of "
                                       f"the scene files (an older viewseg); delete the folder to render again")
            elif recorded != inputs:
                changed = sorted(set(recorded) | set(inputs))
                changed = [k for k in changed if recorded.get(k) != inputs.get(k)]
                raise DatasetError(f"{self.out}: holds a render of other content of the scene folder {source} "
                                   f"({', '.join(changed)} changed since); delete {self.out} or use another --out")
        return state

    def _has_output_files(self) -> bool:
        """Whether the folder holds any file other than an atomic writer's temporary file (empty sub-folders,
        as a run killed during its first write leaves them, do not count)."""
        return self.out.exists() and any(p.is_file() and not is_temp_file(p) for p in self.out.rglob("*"))

    def remove_temp_files(self) -> list[Path]:
        """Delete the temporary files a killed run left in the folder (call when a render starts or resumes:
        one writer per scene folder); returns them."""
        return remove_stale_temp_files(self.out)

    def view_files(self, i: int) -> list[Path]:
        """Every file of view ``i``."""
        folders = layout.VIEW_FOLDERS + ((layout.DEPTH_FLOAT_FOLDER,) if self.float_depth else ())
        return [layout.view_file(self.out, d, i) for d in folders]

    def view_done(self, i: int, shape: tuple[int, int]) -> bool:
        """Whether every file of view ``i`` exists and decodes as what it should be: (H, W) = ``shape`` PNGs of
        the folder's encoding (:mod:`viewseg.data.images`, decoded in full), and ``(H, W)`` float32 for
        ``depth_float``. A file cut short or damaged makes the view not done (it is rendered again)."""
        readers = {"rgb": images.read_rgb, "instance": images.read_label16, "semantic": images.read_label8,
                   "depth": images.read_label16}
        for path in self.view_files(i):
            if not path.is_file():
                return False
            try:
                if path.parent.name == layout.DEPTH_FLOAT_FOLDER:
                    read_npy(path, np.float32, tuple(shape))
                else:
                    readers[path.parent.name](path, tuple(shape))
            except FileFormatError:
                return False
        return True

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
