"""Source-target pairs of a rendered dataset, resized, with sampled target and source rays (training and evaluation).

One item per entry of each scene's ``pairs.json`` (:mod:`viewseg.data.layout`): the pair's source views (4) are the
inputs; rays are sampled on the target view (the novel-view loss) and on every source view (the source-view loss of
the paper). Views are read and resized by :class:`viewseg.data.scene.DatasetScene`.

Conventions (as everywhere in viewseg, :mod:`viewseg.core.camera`): poses are ``c2w_opencv``; pixel coordinates
``uv`` have their origin at the top-left image corner, so the centre of pixel (row i, column j) is
``(j + 0.5, i + 0.5)``; depth is planar z-depth in metres, 0 = nothing hit; class ids belong to the label set
chosen at load time, :data:`~viewseg.labelmaps.IGNORE_INDEX` (255) = ignore.

Pixel sampling is seeded by ``(seed, epoch, index)`` only: an item is the same whichever worker, rank or run
draws it, which makes resumed runs exact.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from torch.utils.data import Dataset

from viewseg.data.layout import DatasetFolderError
from viewseg.data.scene import DatasetScene, ViewImages, open_scenes
from viewseg.labelmaps import get_label_set


@dataclass
class PairSample:
    """One training item: a target view with its source views; sizes at the training resolution H x W.

    V = number of source views, R = target rays, Rs = rays per source view. With a batch (:func:`collate_pairs`)
    every tensor gets a leading B dimension and ``scene`` / ``target`` / ``sources`` become lists.
    """

    src_rgb: torch.Tensor
    """(V, 3, H, W) float32 source images in [0, 1]."""
    src_K: torch.Tensor
    """(V, 3, 3) float32 source intrinsics at H x W, pixels."""
    src_c2w: torch.Tensor
    """(V, 4, 4) float32 source poses, c2w_opencv."""
    tgt_K: torch.Tensor
    """(3, 3) float32 target intrinsics at H x W."""
    tgt_c2w: torch.Tensor
    """(4, 4) float32 target pose, c2w_opencv."""
    tgt_uv: torch.Tensor
    """(R, 2) float32 sampled target pixels (u, v), pixel centres (j + 0.5, i + 0.5)."""
    tgt_rgb: torch.Tensor
    """(R, 3) float32 true colour in [0, 1] at ``tgt_uv``."""
    tgt_sem: torch.Tensor
    """(R,) int64 true class id at ``tgt_uv``; 255 = ignore."""
    tgt_depth: torch.Tensor
    """(R,) float32 true planar depth in metres at ``tgt_uv``; 0 = nothing hit."""
    src_uv: torch.Tensor
    """(V * Rs, 2) float32 sampled source-view pixels, view-major: rows v*Rs .. (v+1)*Rs-1 lie in view v."""
    src_view: torch.Tensor
    """(V * Rs,) int64 index (0..V-1) of the source view each row of ``src_uv`` lies in."""
    src_ray_rgb: torch.Tensor
    """(V * Rs, 3) float32 true colour at ``src_uv``."""
    src_ray_sem: torch.Tensor
    """(V * Rs,) int64 true class id at ``src_uv``; 255 = ignore."""
    src_ray_depth: torch.Tensor
    """(V * Rs,) float32 true planar depth at ``src_uv``, metres."""
    tgt_rgb_full: torch.Tensor | None
    """(3, H, W) float32 whole target image in [0, 1] (only with ``include_full_target``, else None)."""
    tgt_sem_full: torch.Tensor | None
    """(H, W) int64 whole target class image, 255 = ignore (or None)."""
    tgt_depth_full: torch.Tensor | None
    """(H, W) float32 whole target planar depth, metres, 0 = nothing hit (or None)."""
    tgt_rgb_src: torch.Tensor | None
    """(3, Hs, Ws) float32 the target image at the SOURCE resolution (the oracle's input; or None)."""
    src_sem_full: torch.Tensor | None
    """(V, Hs, Ws) int64 true source class images, 255 = ignore (the baselines' upper bound; or None)."""
    src_depth_full: torch.Tensor | None
    """(V, Hs, Ws) float32 true source planar depth, metres (or None)."""
    scene: str
    """Scene folder name."""
    target: int
    """Target view index in the scene."""
    sources: tuple[int, ...]
    """Source view indices in the scene (V)."""

    def _map(self, fn) -> "PairSample":
        return PairSample(**{f.name: fn(v) if isinstance(v := getattr(self, f.name), torch.Tensor) else v
                             for f in fields(self)})

    def to(self, device: torch.device | str, non_blocking: bool = False) -> "PairSample":
        """A copy with every tensor on ``device``."""
        return self._map(lambda t: t.to(device, non_blocking=non_blocking))

    def pin_memory(self) -> "PairSample":
        """A copy in page-locked memory (the DataLoader calls it with ``pin_memory=True``)."""
        return self._map(lambda t: t.pin_memory())

    @property
    def num_sources(self) -> int:
        return int(self.src_rgb.shape[-4])


#: The optional whole-image fields (present with ``include_full_target``).
_WHOLE_IMAGES = ("tgt_rgb_full", "tgt_sem_full", "tgt_depth_full", "tgt_rgb_src", "src_sem_full", "src_depth_full")


def collate_pairs(items: Sequence[PairSample]) -> PairSample:
    """Stack items into a batch: every tensor gets a leading B; ``scene``, ``target``, ``sources`` become lists.

    All items must have the same sizes (one training resolution, one ray count); full targets must be
    present in all items or in none.
    """
    if not items:
        raise ValueError("collate_pairs: empty batch")
    out = {}
    for f in fields(PairSample):
        vals = [getattr(it, f.name) for it in items]
        if isinstance(vals[0], torch.Tensor):
            out[f.name] = torch.stack(vals)
        elif vals[0] is None and f.name in _WHOLE_IMAGES:
            if any(v is not None for v in vals):
                raise ValueError(f"collate_pairs: {f.name} present in some items only")
            out[f.name] = None
        else:
            out[f.name] = list(vals)
    return PairSample(**out)


def sample_pixels(rng: np.random.Generator, height: int, width: int, count: int) -> np.ndarray:
    """(count,) flat pixel indices, without replacement while ``count <= height * width``."""
    n = height * width
    return rng.choice(n, size=count, replace=count > n)


class PairDataset(Dataset):
    """Source-target pairs of the scenes under ``root``; items are :class:`PairSample`.

    Args:
        root: dataset folder (scene sub-folders as viewseg-render writes them), or one scene folder; or a folder
            of the official ViewSeg release holding ``cameras_{split}.pt``, or that file (:mod:`viewseg.data.release`).
        scenes: scene folder names under ``root``; None = every scene found (:func:`~viewseg.data.layout.find_scenes`).
        label_set: label set of the class ids (``replica``, ``nyu40``, ``nyu37``, ``nyu13``), derived from
            ``instance/`` and each scene's ``info_semantic.json`` at load time.
        image_size: training resolution (W, H); None = the stored resolution.
        source_size: resolution (W, H) of the SOURCE views (images, intrinsics, source rays) when it differs from
            the target's, e.g. evaluating a smaller target image from sources at the training resolution; None =
            ``image_size``.
        rays_per_image: target rays R sampled per item.
        source_rays_per_image: rays Rs sampled on each source view (0 = no source-view rays).
        seed: seed of the pixel sampling (with the epoch and the item index).
        include_full_target: also return the whole target images (for previews and evaluation).
        max_pairs: keep only the first ``max_pairs`` pairs (scene by scene, in file order); None = all.
        max_sources: give every pair only its first ``max_sources`` source views; None = all.
        release: how to read a release folder (:class:`viewseg.data.release.ReleaseOptions`: split, image root,
            depth units); None = its defaults (the train split).
    """

    def __init__(self, root: str | Path, scenes: Sequence[str] | None = None, label_set: str = "nyu40",
                 image_size: tuple[int, int] | None = None, rays_per_image: int = 1024,
                 source_rays_per_image: int = 256, seed: int = 0, include_full_target: bool = False,
                 max_pairs: int | None = None, source_size: tuple[int, int] | None = None,
                 max_sources: int | None = None, release=None):
        if rays_per_image < 1 or source_rays_per_image < 0:
            raise ValueError(f"rays_per_image must be >= 1 and source_rays_per_image >= 0, "
                             f"got {rays_per_image} and {source_rays_per_image}")
        self.label_set = get_label_set(label_set)
        self.rays_per_image = int(rays_per_image)
        self.source_rays_per_image = int(source_rays_per_image)
        self.seed = int(seed)
        self.include_full_target = bool(include_full_target)
        self.epoch = 0
        self.scenes: list[DatasetScene] = []  # or viewseg.data.release.ReleaseScene: the same interface
        self.items: list[tuple[int, int, tuple[int, ...]]] = []  # (scene index, target, sources)
        for scene in open_scenes(root, scenes, self.label_set, release):
            for p in scene.pairs:
                self.items.append((len(self.scenes), p.target, p.sources))
            self.scenes.append(scene)
        if max_pairs is not None:
            self.items = self.items[:max_pairs]
        if max_sources is not None:  # the input study: the first max_sources source views of every pair
            if max_sources < 1:
                raise ValueError(f"max_sources must be >= 1, got {max_sources}")
            self.items = [(si, t, src[:max_sources]) for si, t, src in self.items]
        if not self.items:
            raise DatasetFolderError(f"{root}: no source-target pairs in {[s.name for s in self.scenes]}")
        nsrc = {len(src) for _, _, src in self.items}
        if len(nsrc) != 1:
            raise DatasetFolderError(f"{root}: pairs have different numbers of source views {sorted(nsrc)}")
        first = self.scenes[0].intrinsics
        self.width, self.height = image_size if image_size is not None else (first.width, first.height)
        self.source_width, self.source_height = source_size if source_size is not None else (self.width, self.height)

    @property
    def num_classes(self) -> int:
        """Logits the model needs for the label set."""
        return self.label_set.num_classes

    @property
    def num_sources(self) -> int:
        return len(self.items[0][2])

    def __len__(self) -> int:
        return len(self.items)

    def set_epoch(self, epoch: int) -> None:
        """Epoch of the pixel sampling (call before iterating a DataLoader over this dataset)."""
        self.epoch = int(epoch)

    def load_view(self, scene: DatasetScene, view: int, size: tuple[int, int] | None = None) -> ViewImages:
        """One view of ``scene`` at the target resolution (or ``size`` = (W, H))."""
        return scene.load_view(view, size if size is not None else (self.width, self.height))

    def pair_scene(self, index: int) -> DatasetScene:
        """The scene item ``index`` belongs to."""
        return self.scenes[self.items[index][0]]

    def sample(self, index: int, epoch: int | None = None, include_full_target: bool | None = None) -> PairSample:
        """Item ``index`` with the pixels drawn for ``epoch`` (default: the dataset's current epoch)."""
        epoch = self.epoch if epoch is None else int(epoch)
        full = self.include_full_target if include_full_target is None else include_full_target
        si, target, sources = self.items[index]
        scene = self.scenes[si]
        rng = np.random.default_rng([self.seed, epoch, index])
        H, W = self.height, self.width

        t_rgb, t_sem, t_depth, t_intr = self.load_view(scene, target)
        pix = sample_pixels(rng, H, W, self.rays_per_image)  # (R,)
        tgt_uv = np.stack([pix % W + 0.5, pix // W + 0.5], -1)  # (R, 2)

        Ws, Hs = self.source_width, self.source_height
        views = [self.load_view(scene, s, (Ws, Hs)) for s in sources]
        Rs, V = self.source_rays_per_image, len(sources)
        s_uv, s_rgb, s_sem, s_depth = [], [], [], []
        for rgb, sem, depth, _ in views:
            p = sample_pixels(rng, Hs, Ws, Rs)  # (Rs,)
            s_uv.append(np.stack([p % Ws + 0.5, p // Ws + 0.5], -1))
            s_rgb.append(rgb.reshape(-1, 3)[p])
            s_sem.append(sem.reshape(-1)[p])
            s_depth.append(depth.reshape(-1)[p])

        def t(a, dtype=torch.float32):
            return torch.as_tensor(np.ascontiguousarray(a), dtype=dtype)

        return PairSample(
            src_rgb=t(np.stack([v[0] for v in views]).transpose(0, 3, 1, 2)),  # (V, 3, H, W)
            src_K=t(np.stack([v[3].K for v in views])),
            src_c2w=t(scene.c2w[list(sources)]),
            tgt_K=t(t_intr.K),
            tgt_c2w=t(scene.c2w[target]),
            tgt_uv=t(tgt_uv),
            tgt_rgb=t(t_rgb.reshape(-1, 3)[pix]),
            tgt_sem=t(t_sem.reshape(-1)[pix], torch.int64),
            tgt_depth=t(t_depth.reshape(-1)[pix]),
            src_uv=t(np.concatenate(s_uv).reshape(V * Rs, 2)),
            src_view=torch.arange(V).repeat_interleave(Rs),
            src_ray_rgb=t(np.concatenate(s_rgb).reshape(V * Rs, 3)),
            src_ray_sem=t(np.concatenate(s_sem).reshape(V * Rs), torch.int64),
            src_ray_depth=t(np.concatenate(s_depth).reshape(V * Rs)),
            tgt_rgb_full=t(t_rgb.transpose(2, 0, 1)) if full else None,
            tgt_sem_full=t(t_sem, torch.int64) if full else None,
            tgt_depth_full=t(t_depth) if full else None,
            tgt_rgb_src=t(self.load_view(scene, target, (Ws, Hs)).rgb.transpose(2, 0, 1)) if full else None,
            src_sem_full=t(np.stack([v[1] for v in views]), torch.int64) if full else None,
            src_depth_full=t(np.stack([v[2] for v in views])) if full else None,
            scene=scene.name,
            target=int(target),
            sources=tuple(int(s) for s in sources),
        )

    def __getitem__(self, index: int) -> PairSample:
        return self.sample(index)
