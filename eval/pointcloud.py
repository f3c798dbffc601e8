"""A semantic point cloud of the learned field: query the implicit function on a 3D grid in the space the sources see.

Nothing here uses ground truth: the grid is placed from the source cameras and the model's own predictions.

1. **Depth limit** ``max_depth``: given, or estimated as the 95th percentile of the model's own rendered depth
   at a coarse grid of pixels of every source view (about 16 columns per view; :func:`estimate_max_depth`),
   clipped to [2 near, far] of the model.
2. **Box**: the axis-aligned bounds of the source cameras' frusta between planar depth ``near`` (the model's)
   and ``max_depth`` (:func:`frustum_bounds`).
3. **Grid**: a regular grid with ``grid`` points along the box's longest side and the same spacing along the
   others (:func:`grid_points`).
4. **In view**: keep the grid points that lie in at least one source frustum: in front of the camera with
   planar depth in [near, max_depth] and projecting inside its image [0, W] x [0, H] (:func:`in_view_mask`).
5. **Query** the fine implicit function (the coarse one when ``n_fine == 0``) at those points, ``chunk`` points
   at a time. The viewing direction of a point is the unit vector from the mean source-camera centre to it
   (the field's colour and density depend on it slightly; one direction per point keeps the cost at one query).
6. **Keep** the points whose density sigma exceeds ``threshold``, or by default the densest ``keep_fraction``
   of the in-view points (the field's scale of sigma differs between checkpoints; a fraction does not).
7. **Colour** by the argmax class (over all logits, as :func:`viewseg.model.render_image`) with the label set's
   palette (:func:`viewseg.labelmaps.colorize`: ids the set never produces are black).

:func:`write_point_cloud_ply` writes binary little-endian PLY (x y z float, red green blue uchar, class uchar,
density float), readable by Open3D and plyfile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from viewseg.core.camera import project_points, unproject
from viewseg.core.camera_torch import rays_for_pixels
from viewseg.labelmaps import colorize, get_label_set
from viewseg.core.ply import write_vertex_ply

#: Percentile of the model's predicted source-view depth used as the default depth limit.
DEPTH_PERCENTILE = 95.0


@dataclass(frozen=True)
class PointCloud:
    """Kept grid points of the learned field, world frame (Replica Z-up, metres), in grid order."""

    points: np.ndarray
    """(N, 3) float32 world positions, metres."""
    classes: np.ndarray
    """(N,) int64 argmax class id of the label set."""
    colors: np.ndarray
    """(N, 3) uint8 palette colour of ``classes``."""
    density: np.ndarray
    """(N,) float32 density sigma, 1/metre."""
    bounds: np.ndarray
    """(2, 3) float64 lower and upper corner of the grid's box."""
    spacing: float
    """Grid spacing, metres."""
    max_depth: float
    """Planar depth limit of the source frusta, metres."""
    num_in_view: int
    """Grid points inside at least one source frustum (the candidates that were queried)."""
    label_set: str


def frustum_bounds(src_K: np.ndarray, src_c2w: np.ndarray, width: int, height: int, near: float,
                   max_depth: float) -> np.ndarray:
    """(2, 3) axis-aligned bounds of the source frusta between planar depths ``near`` and ``max_depth``.

    Args:
        src_K: (V, 3, 3) intrinsics at (width, height); src_c2w: (V, 4, 4) c2w_opencv.
    """
    corners_uv = np.array([[0, 0], [width, 0], [0, height], [width, height]], np.float64)  # (4, 2) image corners
    pts = []
    for K, c2w in zip(np.asarray(src_K, np.float64), np.asarray(src_c2w, np.float64)):
        for d in (near, max_depth):
            pts.append(unproject(corners_uv, d, K, c2w))  # (4, 3) world
    pts = np.concatenate(pts)  # (V * 8, 3)
    return np.stack([pts.min(0), pts.max(0)])


def grid_points(bounds: np.ndarray, grid: int) -> tuple[np.ndarray, float]:
    """Regular grid in ``bounds`` (2, 3): ``grid`` points along the longest side, the same spacing elsewhere.

    Returns (M, 3) float64 points (x slowest, z fastest) and the spacing in metres.
    """
    if grid < 2:
        raise ValueError(f"grid must be >= 2, got {grid}")
    lo, hi = np.asarray(bounds, np.float64)
    extent = hi - lo  # (3,)
    spacing = float(extent.max()) / (grid - 1)
    if not spacing > 0:
        raise ValueError(f"empty grid box {lo} .. {hi}")
    axes = [lo[a] + spacing * np.arange(int(math.floor(extent[a] / spacing + 1e-9)) + 1) for a in range(3)]
    mesh = np.meshgrid(*axes, indexing="ij")  # 3 x (nx, ny, nz)
    return np.stack(mesh, axis=-1).reshape(-1, 3), spacing


def in_view_mask(points: np.ndarray, src_K: np.ndarray, src_c2w: np.ndarray, width: int, height: int,
                 near: float, max_depth: float) -> np.ndarray:
    """(M,) bool: the (M, 3) world point lies in at least one source frustum (planar depth in [near, max_depth],
    projection inside [0, W] x [0, H])."""
    p = np.asarray(points, np.float64)
    out = np.zeros(len(p), bool)
    for K, c2w in zip(np.asarray(src_K, np.float64), np.asarray(src_c2w, np.float64)):
        uv, z = project_points(p, K, c2w)  # (M, 2), (M,)
        front = (z >= near) & (z <= max_depth)
        u, v = uv[:, 0], uv[:, 1]
        out |= front & (u >= 0) & (u <= width) & (v >= 0) & (v <= height)
    return out


def _device_and_dtype(model) -> tuple[torch.device, torch.dtype]:
    p = next(model.parameters())
    return p.device, p.dtype


def estimate_max_depth(model, feats, src_K: torch.Tensor, src_c2w: torch.Tensor, height: int, width: int,
                       columns: int = 16, percentile: float = DEPTH_PERCENTILE) -> float:
    """``percentile`` of the model's rendered depth at a grid of about ``columns`` x ``columns * H / W`` pixels of
    every source view, clipped to [2 near, far]. Call in eval mode under ``no_grad``.

    Args:
        feats: ``model.encode(src_rgb[None])``; src_K: (1, V, 3, 3); src_c2w: (1, V, 4, 4) on the model's device.
    """
    from viewseg.model.types import Rays

    step = max(1, width // columns)
    us = torch.arange(step / 2, width, step, dtype=src_K.dtype, device=src_K.device)
    vs = torch.arange(step / 2, height, step, dtype=src_K.dtype, device=src_K.device)
    vv, uu = torch.meshgrid(vs, us, indexing="ij")
    uv = torch.stack([uu, vv], -1).reshape(1, -1, 2)  # (1, P, 2)
    v = src_K.shape[1]
    rays = [Rays(*rays_for_pixels(src_K[:, j], src_c2w[:, j], uv)) for j in range(v)]
    depth = model.render_rays(feats, src_K, src_c2w, Rays.cat(rays), perturb=False).final.depth  # (1, V * P)
    d = float(np.percentile(depth.float().cpu().numpy(), percentile))
    return float(np.clip(d, 2 * model.cfg.near, model.cfg.far))


def query_field(model, feats, src_K: torch.Tensor, src_c2w: torch.Tensor, points: np.ndarray, viewdirs: np.ndarray,
                chunk: int = 16384, progress: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The implicit function at (M, 3) world points with (M, 3) unit viewing directions, ``chunk`` at a time.

    Uses the fine pass's function when the model has one. Call in eval mode under ``no_grad``.
    Returns sigma (M,) float32 and semantic logits (M, K) float32.
    """
    from tqdm import tqdm

    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    device, dtype = _device_and_dtype(model)
    fine = model.cfg.n_fine > 0
    sig, logit = [], []
    for start in tqdm(range(0, len(points), chunk), desc="query field", unit="chunk", disable=not progress,
                      leave=False):
        p = torch.as_tensor(points[start:start + chunk], dtype=dtype, device=device)[None, :, None]  # (1, R, 1, 3)
        d = torch.as_tensor(viewdirs[start:start + chunk], dtype=dtype, device=device)[None]  # (1, R, 3)
        out = model.query_points(feats, src_K, src_c2w, p, d, fine=fine)
        sig.append(out.sigma[0, :, 0].float().cpu().numpy())  # (R,)
        logit.append(out.semantic_logits[0, :, 0].float().cpu().numpy())  # (R, K)
    k = model.cfg.num_classes
    if not sig:
        return np.zeros(0, np.float32), np.zeros((0, k), np.float32)
    return np.concatenate(sig), np.concatenate(logit)


def viewing_directions(points: np.ndarray, src_c2w: np.ndarray) -> np.ndarray:
    """(M, 3) unit directions from the mean source-camera centre to each point (the mean forward axis for a point
    at the centre)."""
    c2w = np.asarray(src_c2w, np.float64)
    d = np.asarray(points, np.float64) - c2w[:, :3, 3].mean(0)  # (M, 3)
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    forward = c2w[:, :3, 2].mean(0)
    forward /= max(np.linalg.norm(forward), 1e-12)
    return np.where(n > 1e-9, d / np.maximum(n, 1e-12), forward)


def semantic_point_cloud(model, sample, label_set, grid: int = 48, keep_fraction: float = 0.05,
                         threshold: float | None = None, max_depth: float | None = None, chunk: int = 16384,
                         progress: bool = False) -> PointCloud:
    """The learned field of one pair's source views as a semantic point cloud (steps in the module docstring).

    Args:
        model: a :class:`viewseg.model.ViewSeg`; run in eval mode under ``no_grad`` (its mode is restored).
        sample: a :class:`viewseg.data.pairs.PairSample`; only its source views are used (src_rgb (V, 3, H, W),
            src_K (V, 3, 3), src_c2w (V, 4, 4)).
        label_set: the label set of the model's classes (palette).
        grid: grid points along the longest side of the box (memory and time grow as ``grid ** 3``).
        keep_fraction: without ``threshold``, keep the densest fraction (0, 1] of the in-view points (>= 1 point).
        threshold: keep points with sigma > threshold (1/m) instead.
        max_depth: planar depth limit of the frusta, metres; None = estimated from the model's own depth.
        chunk: points per query.
    """
    if threshold is None and not 0.0 < keep_fraction <= 1.0:
        raise ValueError(f"keep_fraction must be in (0, 1], got {keep_fraction}")
    ls = get_label_set(label_set)
    device, dtype = _device_and_dtype(model)
    _, _, height, width = sample.src_rgb.shape
    K_np, c2w_np = sample.src_K.double().cpu().numpy(), sample.src_c2w.double().cpu().numpy()  # (V, 3|4, 3|4)
    near = float(model.cfg.near)
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            feats = model.encode(sample.src_rgb[None].to(device, dtype))
            src_K, src_c2w = sample.src_K[None].to(device, dtype), sample.src_c2w[None].to(device, dtype)
            if max_depth is None:
                max_depth = estimate_max_depth(model, feats, src_K, src_c2w, height, width)
            if not max_depth > near:
                raise ValueError(f"max_depth must exceed the model's near plane {near} m, got {max_depth}")
            bounds = frustum_bounds(K_np, c2w_np, width, height, near, max_depth)
            pts, spacing = grid_points(bounds, grid)  # (M, 3)
            pts = pts[in_view_mask(pts, K_np, c2w_np, width, height, near, max_depth)]  # (M', 3)
            sigma, logits = query_field(model, feats, src_K, src_c2w, pts, viewing_directions(pts, c2w_np), chunk,
                                        progress)
    finally:
        model.train(was_training)
    if threshold is not None:
        keep = np.flatnonzero(sigma > threshold)
    elif len(sigma):
        k = max(1, int(math.ceil(keep_fraction * len(sigma))))
        keep = np.sort(np.argsort(-sigma, kind="stable")[:k])
    else:
        keep = np.zeros(0, np.int64)
    classes = logits[keep].argmax(-1).astype(np.int64) if len(keep) else np.zeros(0, np.int64)
    return PointCloud(points=pts[keep].astype(np.float32), classes=classes, colors=colorize(classes, ls),
                      density=sigma[keep].astype(np.float32), bounds=bounds, spacing=spacing,
                      max_depth=float(max_depth), num_in_view=len(pts), label_set=ls.name)


#: PLY vertex layout of :func:`write_point_cloud_ply` (binary little-endian, packed).
PLY_VERTEX_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"),
                             ("blue", "u1"), ("class", "u1"), ("density", "<f4")])


def write_point_cloud_ply(path: str | Path, cloud: PointCloud) -> Path:
    """Write ``cloud`` as a binary little-endian PLY (vertex x y z float, red green blue uchar, class uchar,
    density float), atomically; returns the path. Class ids must fit in a uchar (0..255)."""
    n = len(cloud.points)
    if cloud.classes.size and (cloud.classes.min() < 0 or cloud.classes.max() > 255):
        raise ValueError(f"class ids must lie in 0..255 for the PLY's uchar, got {cloud.classes.min()}.."
                         f"{cloud.classes.max()}")
    v = np.empty(n, PLY_VERTEX_DTYPE)
    v["x"], v["y"], v["z"] = cloud.points[:, 0], cloud.points[:, 1], cloud.points[:, 2]
    v["red"], v["green"], v["blue"] = cloud.colors[:, 0], cloud.colors[:, 1], cloud.colors[:, 2]
    v["class"], v["density"] = cloud.classes, cloud.density
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_vertex_ply(path, v, comments=[
        f"viewseg semantic point cloud, label set {cloud.label_set}, density = sigma in 1/m"])
    return path
