"""One Open3D ray-casting wrapper (``RaycastingScene``, Embree) for every stage that casts rays at a triangle mesh.

A ray is ``origin + t * dir`` with ``t >= 0`` in units of ``|dir|``: with the directions of
:func:`viewseg.core.camera.pixel_rays` (camera-frame z = 1) the hit parameter *is* planar depth. Open3D works in
float32: origins and directions are rounded to float32 before casting, and ``t`` comes back as float32.

Hits (:class:`RayHits`) carry the triangle index and the barycentric coordinates ``(b1, b2)`` of the hit point
with respect to the triangle's vertices 1 and 2 (vertex 0 gets ``1 - b1 - b2``): :func:`interpolate_barycentric`
turns them into per-hit vertex attributes (colours). Open3D is imported when a scene is built, not with this module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viewseg.core.camera import Intrinsics, pixel_rays

#: Rays per Open3D call: bounds the memory of one call at about 150 MB.
CHUNK_RAYS = 2_000_000


@dataclass(frozen=True)
class RayHits:
    """The first hit of each ray of a cast, in the rays' own leading shape (...)."""

    t: np.ndarray
    """(...,) float32 hit parameter in units of ``|dir|``; ``inf`` where nothing is hit."""
    primitive: np.ndarray
    """(...,) int64 index of the triangle hit; -1 where nothing is hit."""
    uv: np.ndarray
    """(..., 2) float32 barycentric coordinates (b1, b2) of the hit (of vertices 1 and 2); meaningless on a miss."""

    @property
    def hit(self) -> np.ndarray:
        """(...,) bool: the ray hit a triangle."""
        return self.primitive >= 0


@dataclass(frozen=True)
class AllHits:
    """Every intersection of a set of rays with the mesh (``RaycastScene.all_hits``), flat, in Open3D's order."""

    ray: np.ndarray
    """(I,) int64 index of the ray (into the flattened rays)."""
    t: np.ndarray
    """(I,) float32 hit parameter."""
    primitive: np.ndarray
    """(I,) int64 index of the triangle."""


def _rays(origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    """Broadcast (..., 3) origins and directions -> (R, 6) float32 rays and the leading shape (...)."""
    o, d = np.broadcast_arrays(np.asarray(origins), np.asarray(dirs))
    if o.shape[-1:] != (3,):
        raise ValueError(f"ray origins and directions must be (..., 3), got {np.shape(origins)} and {np.shape(dirs)}")
    shape = o.shape[:-1]
    return np.concatenate([o.reshape(-1, 3), d.reshape(-1, 3)], axis=1).astype(np.float32), shape  # (R, 6)


class RaycastScene:
    """A triangle mesh ready for ray queries.

    Args:
        vertices: (N, 3) float positions, metres (stored as float32).
        triangles: (T, 3) int vertex indices (stored as uint32); at least one.
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray):
        import open3d as o3d

        V = np.ascontiguousarray(vertices, dtype=np.float32)
        T = np.ascontiguousarray(triangles, dtype=np.uint32)
        if V.ndim != 2 or V.shape[1] != 3 or T.ndim != 2 or T.shape[1] != 3:
            raise ValueError(f"a ray-cast scene needs (N, 3) vertices and (T, 3) triangles, got {V.shape} and {T.shape}")
        if len(T) == 0:
            raise ValueError("a ray-cast scene needs at least one triangle, the mesh has none")
        if int(T.max()) >= len(V):
            raise ValueError(f"triangle index {int(T.max())} but only {len(V)} vertices")
        self.vertices, self.triangles = V, T
        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(V), o3d.core.Tensor(T))

    def cast(self, origins: np.ndarray, dirs: np.ndarray) -> RayHits:
        """First hits of the rays ``origin + t * dir``; origins and dirs (..., 3), broadcast against each other."""
        rays, shape = _rays(origins, dirs)
        n = len(rays)
        t = np.empty(n, np.float32)
        prim = np.empty(n, np.int64)
        uv = np.empty((n, 2), np.float32)
        for s in range(0, n, CHUNK_RAYS):
            out = self._scene.cast_rays(self._o3d.core.Tensor(rays[s : s + CHUNK_RAYS]))
            t[s : s + CHUNK_RAYS] = out["t_hit"].numpy()
            prim[s : s + CHUNK_RAYS] = out["primitive_ids"].numpy()  # 0xFFFFFFFF on a miss, replaced below
            uv[s : s + CHUNK_RAYS] = out["primitive_uvs"].numpy()
        prim[~np.isfinite(t)] = -1
        return RayHits(t.reshape(shape), prim.reshape(shape), uv.reshape(shape + (2,)))

    def occluded(self, origins: np.ndarray, segments: np.ndarray) -> np.ndarray:
        """(...,) bool: something lies on the segment from ``origin`` to ``origin + segment`` (t in [0, 1])."""
        rays, shape = _rays(origins, segments)
        out = np.empty(len(rays), bool)
        for s in range(0, len(rays), CHUNK_RAYS):
            hit = self._scene.test_occlusions(self._o3d.core.Tensor(rays[s : s + CHUNK_RAYS]), tnear=0.0, tfar=1.0)
            out[s : s + CHUNK_RAYS] = hit.numpy()
        return out.reshape(shape)

    def all_hits(self, origins: np.ndarray, dirs: np.ndarray) -> AllHits:
        """Every intersection of each ray (not only the first), for rays (..., 3) (flattened in ``AllHits.ray``)."""
        rays, _ = _rays(origins, dirs)
        out = self._scene.list_intersections(self._o3d.core.Tensor(rays))
        return AllHits(
            ray=out["ray_ids"].numpy().astype(np.int64),
            t=out["t_hit"].numpy(),
            primitive=out["primitive_ids"].numpy().astype(np.int64),
        )

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(M,) float64 unsigned distance (metres) from each of the (..., 3) points (flattened) to the mesh."""
        p = np.ascontiguousarray(np.asarray(points).reshape(-1, 3), dtype=np.float32)
        return self._scene.compute_distance(self._o3d.core.Tensor(p)).numpy().astype(np.float64)

    def planar_depth(self, intr: Intrinsics, c2w_opencv: np.ndarray) -> np.ndarray:
        """(..., H, W) float32 planar depth of (..., 4, 4) c2w_opencv cameras at ``intr``'s size; 0 = no hit."""
        origins, dirs = pixel_rays(intr, c2w_opencv)  # (..., 3), (..., H, W, 3)
        t = self.cast(origins[..., None, None, :], dirs).t  # (..., H, W), planar depth because of the unit z
        return np.where(np.isfinite(t), t, np.float32(0.0))


def interpolate_barycentric(values: np.ndarray, triangles: np.ndarray, primitive: np.ndarray,
                            uv: np.ndarray) -> np.ndarray:
    """Per-vertex values at hit points: ``(1 - b1 - b2) * values[v0] + b1 * values[v1] + b2 * values[v2]``.

    Args:
        values: (N, C) per-vertex values (e.g. colours); the result has their dtype promoted with ``uv``'s.
        triangles: (T, 3) vertex indices; primitive: (M,) triangle of each hit (valid indices only).
        uv: (M, 2) barycentric coordinates (b1, b2) of the hits (:attr:`RayHits.uv`).
    Returns:
        (M, C) interpolated values (weights computed in ``uv``'s dtype).
    """
    corners = np.asarray(triangles)[np.asarray(primitive)].astype(np.int64)  # (M, 3)
    b1, b2 = uv[:, 0:1], uv[:, 1:2]  # (M, 1)
    return (1 - b1 - b2) * values[corners[:, 0]] + b1 * values[corners[:, 1]] + b2 * values[corners[:, 2]]
