"""CloudSeg-style explicit baseline: lift each source view's labels to 3D with depth, z-buffer them into the target.

The paper's CloudSeg (after SynSin) lifts every source pixel to a 3D point carrying its class, then renders the
union of the source point clouds from the target camera. Here (numpy, exact z-buffer, no learning)::

    X_world = c2w_src @ (depth * K_src^-1 [u, v, 1])     every source pixel with depth > 0   (OpenCV camera axes)
    [x, y, z] = w2c_tgt @ X_world,  kept when z > near;   (u', v') = K_tgt [x/z, y/z, 1]
    the point covers the target pixels within ``radius`` (a (2r+1)^2 square) around floor(u'), floor(v');
    each target pixel takes the class and z of its NEAREST covering point.

Target pixels no point covers are holes: their class is :data:`~viewseg.eval.metrics.NO_PREDICTION` (counted as
wrong by :class:`~viewseg.eval.metrics.SemanticConfusion`) and their depth 0 (an error of the whole true depth).
Ties in z go to the first point in (view, row, column, offset) order; :func:`splat_reference` is the slow
per-point loop that defines this and :func:`splat` must equal it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viewseg.eval.metrics import NO_PREDICTION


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
    V, H, W = depth.shape
    j, i = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)  # pixel centres, (H, W)
    pts, labs = [], []
    for v in range(V):
        d = depth[v].astype(np.float64)
        ok = np.isfinite(d) & (d > 0)
        uv1 = np.stack([j[ok], i[ok], np.ones(int(ok.sum()))], -1)  # (n, 3)
        cam = (uv1 @ np.linalg.inv(K[v]).T) * d[ok][:, None]  # (n, 3) camera frame
        pts.append(cam @ c2w_opencv[v][:3, :3].T + c2w_opencv[v][:3, 3])
        labs.append(np.asarray(labels[v])[ok].astype(np.int64))
    return np.concatenate(pts), np.concatenate(labs)


def _project(points: np.ndarray, K: np.ndarray, c2w_opencv: np.ndarray, near: float):
    """World points -> (target pixel column, row, z) of those in front of the camera, and their indices."""
    R, t = c2w_opencv[:3, :3], c2w_opencv[:3, 3]
    cam = (points - t) @ R  # (N, 3) = R^T (X - t)
    front = cam[:, 2] > near
    idx = np.flatnonzero(front)
    cam = cam[front]
    uvw = cam @ K.T
    u = np.floor(uvw[:, 0] / uvw[:, 2]).astype(np.int64)
    v = np.floor(uvw[:, 1] / uvw[:, 2]).astype(np.int64)
    return u, v, cam[:, 2], idx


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


def splat_reference(points: np.ndarray, labels: np.ndarray, K: np.ndarray, c2w_opencv: np.ndarray, height: int,
                    width: int, radius: int = 1, near: float = 1e-3) -> Splat:
    """The slow obvious z-buffer: loop over points and footprint pixels, keep the strictly nearer point."""
    sem = np.full((height, width), NO_PREDICTION, dtype=np.int64)
    zbuf = np.full((height, width), np.inf)
    R, t = np.asarray(c2w_opencv)[:3, :3], np.asarray(c2w_opencv)[:3, 3]
    for n, X in enumerate(np.asarray(points, np.float64)):
        x, y, z = R.T @ (X - t)
        if not z > near:
            continue
        p = K @ np.array([x / z, y / z, 1.0])
        u0, v0 = int(np.floor(p[0] / p[2])), int(np.floor(p[1] / p[2]))
        for dv in range(-radius, radius + 1):
            for du in range(-radius, radius + 1):
                uu, vv = u0 + du, v0 + dv
                if 0 <= uu < width and 0 <= vv < height and z < zbuf[vv, uu]:
                    zbuf[vv, uu] = z
                    sem[vv, uu] = int(labels[n])
    depth = np.where(np.isfinite(zbuf), zbuf, 0.0).astype(np.float32)
    return Splat(sem, depth)


def cloudseg_predict(src_labels: np.ndarray, src_depth: np.ndarray, src_K: np.ndarray, src_c2w: np.ndarray,
                     tgt_K: np.ndarray, tgt_c2w: np.ndarray, height: int, width: int, radius: int = 1) -> Splat:
    """Lift the V source views ((V, H, W) labels and depth, (V, 3, 3) K, (V, 4, 4) c2w_opencv) and splat them."""
    pts, labs = lift_points(src_labels, src_depth, src_K, src_c2w)
    return splat(pts, labs, tgt_K, tgt_c2w, height, width, radius)
