"""Single views of a rendered dataset (every view of every scene), for methods trained on images, not pairs.

The 2D segmentation network of the baselines trains on every rendered view of the training scenes, as the paper
trains its oracle's segmentation model on all training images. Views are loaded once, at one resolution, and kept
in memory compactly (RGB as uint8, classes as uint8, depth as float16).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from viewseg.data.layout import DatasetFolderError
from viewseg.data.scene import DatasetScene, open_scenes
from viewseg.labelmaps import get_label_set


@dataclass
class ViewBatch:
    """B single views at one resolution H x W."""

    rgb: torch.Tensor
    """(B, 3, H, W) float32 in [0, 1]."""
    semantic: torch.Tensor
    """(B, H, W) int64 class ids, 255 = ignore."""
    depth: torch.Tensor
    """(B, H, W) float32 planar depth, metres, 0 = nothing hit."""

    def to(self, device, non_blocking: bool = False) -> "ViewBatch":
        return ViewBatch(*(t.to(device, non_blocking=non_blocking) for t in (self.rgb, self.semantic, self.depth)))


class ViewDataset:
    """Every view of the scenes under ``root`` at ``width`` x ``height``; view ``i`` is (scene, view index).

    Args:
        root, scenes, label_set, release: as :class:`viewseg.data.pairs.PairDataset`.
        width, height: the resolution views are resized to (RGB area / bilinear, labels and depth nearest).
    """

    def __init__(self, root: str | Path, scenes: Sequence[str] | None, label_set: str, width: int, height: int,
                 release=None):
        self.label_set = get_label_set(label_set)
        self.width, self.height = int(width), int(height)
        self.scenes: list[DatasetScene] = open_scenes(root, scenes, self.label_set, release)
        self.index = [(si, v) for si, s in enumerate(self.scenes) for v in range(s.num_views)]
        if not self.index:
            raise DatasetFolderError(f"{root}: no views in {[s.name for s in self.scenes]}")
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.index)

    def view(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """rgb (H, W, 3) float32 [0, 1] (8-bit steps), classes (H, W) int64, depth (H, W) float32 metres."""
        if i not in self._cache:
            si, v = self.index[i]
            rgb, sem, depth, _ = self.scenes[si].load_view(v, (self.width, self.height))
            self._cache[i] = ((rgb * 255).round().astype(np.uint8), sem.astype(np.uint8), depth.astype(np.float16))
        rgb, sem, depth = self._cache[i]
        return rgb.astype(np.float32) / 255.0, sem.astype(np.int64), depth.astype(np.float32)

    def batch(self, ids) -> ViewBatch:
        """The views ``ids`` stacked."""
        views = [self.view(int(i)) for i in ids]
        rgb = torch.from_numpy(np.stack([v[0] for v in views]).transpose(0, 3, 1, 2).copy())  # (B, 3, H, W)
        return ViewBatch(rgb, torch.from_numpy(np.stack([v[1] for v in views])),
                         torch.from_numpy(np.stack([v[2] for v in views])))
