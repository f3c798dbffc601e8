"""Reference of :func:`viewseg.model.cloudseg.splat`: loop over points and footprint pixels, keep the strictly nearer."""

from __future__ import annotations

import numpy as np

from viewseg.core.camera import project_points
from viewseg.labelmaps import NO_PREDICTION
from viewseg.model.cloudseg import Splat


def splat_reference(points: np.ndarray, labels: np.ndarray, K: np.ndarray, c2w_opencv: np.ndarray, height: int,
                    width: int, radius: int = 1, near: float = 1e-3) -> Splat:
    """The slow obvious z-buffer (same arguments and result as :func:`~viewseg.model.cloudseg.splat`): one point at
    a time, projected with :func:`viewseg.core.camera.project_points`; a pixel takes a point only when it is strictly
    nearer than the one it holds, so ties go to the first point."""
    sem = np.full((height, width), NO_PREDICTION, dtype=np.int64)
    zbuf = np.full((height, width), np.inf)
    for n, X in enumerate(np.asarray(points, np.float64)):
        uv, z = project_points(X, K, c2w_opencv)  # (2,), ()
        if not z > near:
            continue
        u0, v0 = int(np.floor(uv[0])), int(np.floor(uv[1]))
        for dv in range(-radius, radius + 1):
            for du in range(-radius, radius + 1):
                uu, vv = u0 + du, v0 + dv
                if 0 <= uu < width and 0 <= vv < height and z < zbuf[vv, uu]:
                    zbuf[vv, uu] = z
                    sem[vv, uu] = int(labels[n])
    depth = np.where(np.isfinite(zbuf), zbuf, 0.0).astype(np.float32)
    return Splat(sem, depth)
