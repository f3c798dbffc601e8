"""The slow, obvious reference renderer: Open3D ray casting (Embree) through every pixel centre.

Same outputs as :class:`viewseg.render.egl.EGLRenderer`. One ray per pixel centre, built with
:func:`viewseg.core.camera.pixel_rays` and cast by :class:`viewseg.core.raycast.RaycastScene`, so that the hit
parameter *is* planar depth; the face hit gives the instance id, and the barycentric coordinates interpolate the
vertex colours (perspective-correct, as the rasteriser's). Used by the tests as the ground truth for the fast path,
and by ``--backend raycast``.
"""

from __future__ import annotations

import numpy as np

from viewseg.core.camera import Intrinsics, pixel_rays
from viewseg.core.raycast import RaycastScene, interpolate_barycentric
from viewseg.render.types import RenderedView, RenderMesh


class RaycastRenderer:
    """Ray-cast renderer with the same interface as :class:`EGLRenderer` (``set_mesh``, ``render``, ``close``)."""

    name = "open3d-raycast"

    def __init__(self, znear: float = 0.01, zfar: float = 100.0):
        self.znear, self.zfar = znear, zfar
        self._scene = None
        self._mesh: RenderMesh | None = None

    def set_mesh(self, mesh: RenderMesh) -> None:
        self._scene = RaycastScene(mesh.vertices, mesh.triangles)
        self._mesh = mesh

    def render(self, intr: Intrinsics, c2w_opencv: np.ndarray) -> RenderedView:
        if self._scene is None:
            raise RuntimeError("RaycastRenderer.render: call set_mesh first")
        origin, dirs = pixel_rays(intr, c2w_opencv)  # (3,), (H, W, 3) with camera-z component 1
        H, W = intr.height, intr.width
        hits = self._scene.cast(origin, dirs)  # (H, W): t is planar depth because dirs have unit camera z
        t = hits.t
        hit = hits.hit & (t >= self.znear) & (t <= self.zfar)
        prim = np.where(hit, hits.primitive, -1)
        depth = np.where(hit, t, 0.0).astype(np.float32)
        mesh = self._mesh
        rgb = np.zeros((H, W, 3), dtype=np.uint8)
        instance = np.zeros((H, W), dtype=np.uint32)
        if hit.any():
            p = prim[hit]
            col = interpolate_barycentric(mesh.colors.astype(np.float32), mesh.triangles, p, hits.uv[hit])  # (M, 3)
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
