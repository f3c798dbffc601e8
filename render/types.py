"""What the renderers take and give: a triangle mesh ready for rendering and one rendered view."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viewseg.core.mesh import Mesh

#: Instance id of pixels where no face is seen (Replica never gives an object id 0 to a real object).
NO_HIT_INSTANCE = 0


@dataclass
class RenderMesh:
    """Triangles with per-vertex colour and per-triangle instance id, Replica world (Z-up, metres).

    Fields (N vertices, T triangles):
        vertices: (N, 3) float32.
        colors: (N, 3) uint8 RGB.
        triangles: (T, 3) uint32 vertex indices.
        tri_instance: (T,) uint32 instance (object) id of each triangle, never 0.
    """

    vertices: np.ndarray
    colors: np.ndarray
    triangles: np.ndarray
    tri_instance: np.ndarray

    @classmethod
    def from_mesh(cls, mesh: Mesh) -> "RenderMesh":
        """From a Replica semantic mesh (``habitat/mesh_semantic.ply``); quads split as habitat-sim does."""
        tris, ids = mesh.triangles()
        if ids is None:
            raise ValueError("RenderMesh.from_mesh needs a mesh with per-face object ids (habitat/mesh_semantic.ply)")
        return cls(
            vertices=np.ascontiguousarray(mesh.vertices, dtype=np.float32),
            colors=np.ascontiguousarray(mesh.colors[:, :3], dtype=np.uint8),
            triangles=np.ascontiguousarray(tris, dtype=np.uint32),
            tri_instance=np.ascontiguousarray(ids, dtype=np.uint32),
        )

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])


@dataclass
class RenderedView:
    """One rendered camera view (H x W pixels).

    Fields:
        rgb: (H, W, 3) uint8, unlit vertex colours (habitat's vertex-colour render).
        instance: (H, W) uint32 instance id of the face seen at each pixel centre; 0 (:data:`NO_HIT_INSTANCE`)
            where nothing is hit. Exact: never a blend of two faces.
        depth: (H, W) float32 planar z-depth in metres (distance to the image plane); 0 where nothing is hit.
        triangle: (H, W) int64 index into ``RenderMesh.triangles`` of the face seen, -1 where nothing is hit.
    """

    rgb: np.ndarray
    instance: np.ndarray
    depth: np.ndarray
    triangle: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(H, W) bool, True where a face is seen."""
        return self.triangle >= 0
