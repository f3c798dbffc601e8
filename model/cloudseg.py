"""CloudSeg-style explicit baseline: lift each source view's labels to 3D with depth, z-buffer them into the target.

The paper's CloudSeg (after SynSin) lifts every source pixel to a 3D point carrying its class, then renders the
union of the source point clouds from the target camera. Here (numpy, exact z-buffer, no learning)::

    X_world = c2w_src @ (depth * K_src^-1 [u, v, 1])     every source pixel with depth > 0   (OpenCV camera axes)
    [x, y, z] = w2c_tgt @ X_world,  kept when z > near;   (u', v') = K_tgt [x/z, y/z, 1]
    the point covers the target pixels within ``radius`` (a (2r+1)^2 square) around floor(u'), floor(v');
    each target pixel takes the class and z of its NEAREST covering point.

Target pixels no point covers are holes: their class is :data:`~viewseg.eval.metrics.NO_PREDICTION` (counted as
wrong by :class:`~viewseg.eval.metrics.SemanticConfusion`) and their depth 0 (an error of the whole true depth).
Ties in z go to the first point in (view, row, column, offset) order; ``splat_reference`` in
``tests/reference/cloudseg.py`` is the slow per-point loop that defines this and :func:`splat` must equal it.
Cameras follow :mod:`viewseg.core.camera` (lifting is :func:`~viewseg.core.camera.unproject_depth`, splatting
projects with :func:`~viewseg.core.camera.project_points`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from viewseg.core.camera import project_points, unproject_depth
from viewseg.labelmaps import IGNORE_INDEX, NO_PREDICTION
from viewseg.model.method import TargetPrediction
from viewseg.model.seg2d import Seg2DConfig, Seg2DNet


@dataclass(frozen=True)
class Splat:
    """The source points rendered into the target camera."""

    semantic: np.ndarray
    """(H, W) int64 class of the nearest point, NO_PREDICTION (-1) where no point lands."""
    depth: np.ndarray
    """(H, W) float32 planar depth (target camera z) of that point, metres; 0 in holes."""

    @property
    def hole(self) -> np.ndarray:
        """(H, W) bool: pixels without a point."""
        return self.semantic == NO_PREDICTION


def lift_points(labels: np.ndarray, depth: np.ndarray, K: np.ndarray, c2w_opencv: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Source views -> world points and their labels, in (view, row, column) order.

    Args:
        labels: (V, H, W) integer class ids; depth: (V, H, W) planar metres (<= 0 or non-finite: no point);
        K: (V, 3, 3); c2w_opencv: (V, 4, 4).
    Returns:
        points (N, 3) float64 world, labels (N,) int64.
    """
    pts, labs = [], []
    for v in range(depth.shape[0]):
        p, valid = unproject_depth(depth[v], K[v], c2w_opencv[v])  # (n, 3) world, (H, W) which pixels
        pts.append(p)
        labs.append(np.asarray(labels[v])[valid].astype(np.int64))
    return np.concatenate(pts), np.concatenate(labs)


def _project(points: np.ndarray, K: np.ndarray, c2w_opencv: np.ndarray, near: float):
    """World points -> (target pixel column, row, z) of those in front of the camera, and their indices."""
    uv, z = project_points(points, K, c2w_opencv)  # (N, 2), (N,)
    front = z > near
    idx = np.flatnonzero(front)
    u = np.floor(uv[front, 0]).astype(np.int64)
    v = np.floor(uv[front, 1]).astype(np.int64)
    return u, v, z[front], idx


def _offsets(radius: int) -> np.ndarray:
    r = np.arange(-radius, radius + 1)
    dv, du = np.meshgrid(r, r, indexing="ij")
    return np.stack([du.ravel(), dv.ravel()], -1)  # (O, 2) row-major over (dv, du)


def splat(points: np.ndarray, labels: np.ndarray, K: np.ndarray, c2w_opencv: np.ndarray, height: int, width: int,
          radius: int = 1, near: float = 1e-3) -> Splat:
    """Z-buffer labelled world points (N, 3) into a (height, width) target camera (K (3, 3), c2w_opencv (4, 4))."""
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    u, v, z, idx = _project(np.asarray(points, np.float64), K, c2w_opencv, near)
    off = _offsets(radius)  # (O, 2)
    uu = (u[:, None] + off[None, :, 0]).ravel()  # (n * O,) point-major, offset-minor
    vv = (v[:, None] + off[None, :, 1]).ravel()
    zz = np.repeat(z, len(off))
    src = np.repeat(idx, len(off))
    inside = (uu >= 0) & (uu < width) & (vv >= 0) & (vv < height)
    pix, zz, src = vv[inside] * width + uu[inside], zz[inside], src[inside]
    order = np.lexsort((zz, pix))  # by pixel, then z; stable: equal z keeps the loop order
    pix, zz, src = pix[order], zz[order], src[order]
    first = np.ones(len(pix), dtype=bool)
    first[1:] = pix[1:] != pix[:-1]
    sem = np.full(height * width, NO_PREDICTION, dtype=np.int64)
    depth = np.zeros(height * width, dtype=np.float32)
    sem[pix[first]] = np.asarray(labels, np.int64)[src[first]]
    depth[pix[first]] = zz[first]
    return Splat(sem.reshape(height, width), depth.reshape(height, width))


def cloudseg_predict(src_labels: np.ndarray, src_depth: np.ndarray, src_K: np.ndarray, src_c2w: np.ndarray,
                     tgt_K: np.ndarray, tgt_c2w: np.ndarray, height: int, width: int, radius: int = 1) -> Splat:
    """Lift the V source views ((V, H, W) labels and depth, (V, 3, 3) K, (V, 4, 4) c2w_opencv) and splat them."""
    pts, labs = lift_points(src_labels, src_depth, src_K, src_c2w)
    return splat(pts, labs, tgt_K, tgt_c2w, height, width, radius)


# ---------------------------------------------------------------------------------------------- the method

#: Where CloudSeg takes the source labels / depth it lifts from: the 2D network ("net") or the truth ("true").
SOURCES = ("net", "true")


@dataclass
class CloudSegConfig(Seg2DConfig):
    """The 2D network (:class:`viewseg.model.seg2d.Seg2DConfig`) and what CloudSeg lifts with it."""

    label_source: str = field(default="net", metadata={"choices": SOURCES})
    """Source-view labels lifted: the 2D network's ("net") or the true ones ("true", an upper bound)."""
    depth_source: str = field(default="net", metadata={"choices": SOURCES})
    """Source-view depth they are lifted with: the 2D network's ("net") or the true depth ("true")."""
    radius: int = 1
    """Splat radius in target pixels ((2r+1)^2 footprint per point)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.label_source not in SOURCES or self.depth_source not in SOURCES or self.radius < 0:
            raise ValueError(f"need label_source and depth_source in {SOURCES} and radius >= 0, got "
                             f"{self.label_source!r}, {self.depth_source!r}, {self.radius}")


class CloudSeg(Seg2DNet):
    """CloudSeg as a method: the 2D network on every source view, its labels lifted with depth and z-buffered
    into the target camera (:func:`cloudseg_predict`). It trains as the 2D network does, and is built from a
    ``seg2d`` checkpoint. With the true labels (``label_source="true"``), ignored source pixels are not lifted."""

    config_cls = CloudSegConfig

    def predict(self, sample, src_c2w, height: int, width: int) -> TargetPrediction:
        cfg = self.cfg
        labels = depth = None
        if cfg.label_source == "net" or cfg.depth_source == "net":
            out = self.segment(sample.src_rgb.to(next(self.parameters()).device))
            labels, depth = out.semantic.cpu().numpy(), out.depth.float().cpu().numpy()  # (V, Hs, Ws)
        if cfg.label_source == "true":
            labels = sample.src_sem_full.numpy()  # (V, Hs, Ws), 255 = ignore
        if cfg.depth_source == "true":
            depth = sample.src_depth_full.numpy()
        if cfg.label_source == "true":  # ignored source pixels are not lifted (no label to carry)
            depth = np.where(labels == IGNORE_INDEX, 0.0, depth)
        sp = cloudseg_predict(labels, depth, sample.src_K.double().numpy(), np.asarray(src_c2w, np.float64),
                              sample.tgt_K.double().numpy(), sample.tgt_c2w.double().numpy(), height, width,
                              cfg.radius)
        return TargetPrediction(sp.semantic, sp.depth)
