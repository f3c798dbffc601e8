"""The slow, obvious reference renderer: Open3D ray casting (Embree) through every pixel centre.

Same outputs as :class:`viewseg.render.egl.EGLRenderer`. One ray per pixel centre, built with
:func:`viewseg.trajectories.camera.pixel_rays` so that the hit parameter *is* planar depth; the face hit gives
the instance id, and the barycentric coordinates interpolate the vertex colours (perspective-correct, as the
rasteriser's). Used by the tests as the ground truth for the fast path, and by ``--backend raycast``.
"""

from __future__ import annotations

import numpy as np

from viewseg.render.types import RenderedView, RenderMesh
from viewseg.trajectories.camera import Intrinsics, pixel_rays


class RaycastRenderer:
    """Ray-cast renderer with the same interface as :class:`EGLRenderer` (``set_mesh``, ``render``, ``close``)."""

    name = "open3d-raycast"

    def __init__(self, znear: float = 0.01, zfar: float = 100.0):
        self.znear, self.zfar = znear, zfar
        self._scene = None
        self._mesh: RenderMesh | None = None

    def set_mesh(self, mesh: RenderMesh) -> None:
        import open3d as o3d

        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(mesh.triangles, dtype=np.uint32)),
        )
        self._mesh = mesh

    def render(self, intr: Intrinsics, c2w_opencv: np.ndarray) -> RenderedView:
        import open3d as o3d

        if self._scene is None:
            raise RuntimeError("RaycastRenderer.render: call set_mesh first")
        origin, dirs = pixel_rays(intr, c2w_opencv)  # (3,), (H, W, 3) with camera-z component 1
        H, W = intr.height, intr.width
        rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=-1).astype(np.float32)  # (H, W, 6)
        out = self._scene.cast_rays(o3d.core.Tensor(rays))
        t = out["t_hit"].numpy()  # (H, W) planar depth because dirs have unit camera z
        prim = out["primitive_ids"].numpy().astype(np.int64)  # (H, W), 0xFFFFFFFF where missed
        uvs = out["primitive_uvs"].numpy()  # (H, W, 2) barycentrics of vertices 1 and 2
        hit = np.isfinite(t) & (t >= self.znear) & (t <= self.zfar)
        prim = np.where(hit, prim, -1)
        depth = np.where(hit, t, 0.0).astype(np.float32)
        mesh = self._mesh
        rgb = np.zeros((H, W, 3), dtype=np.uint8)
        instance = np.zeros((H, W), dtype=np.uint32)
        if hit.any():
            p = prim[hit]
            corners = mesh.triangles[p].astype(np.int64)  # (M, 3)
            b1, b2 = uvs[hit][:, 0:1], uvs[hit][:, 1:2]
            c = mesh.colors.astype(np.float32)
            col = (1.0 - b1 - b2) * c[corners[:, 0]] + b1 * c[corners[:, 1]] + b2 * c[corners[:, 2]]  # (M, 3)
            rgb[hit] = np.clip(np.rint(col), 0, 255).astype(np.uint8)
            instance[hit] = mesh.tri_instance[p]
        return RenderedView(rgb=rgb, instance=instance, depth=depth, triangle=prim)

    def close(self) -> None:
        self._scene = None
        self._mesh = None

    def __enter__(self) -> "RaycastRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
