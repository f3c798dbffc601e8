"""The one polygon-mesh record (:class:`Mesh`, as a Replica PLY stores it) and its triangulation and normals.

Read and written by :mod:`viewseg.core.ply`; re-exported as :class:`viewseg.scenes.types.Mesh` for scene folders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Mesh:
    """A polygon mesh as stored in a Replica PLY.

    Fields (N vertices, F faces, P = 3 or 4 corners per face):
        vertices:   (N, 3) float32, metres (a scene's: Replica world, Z-up).
        colors:     (N, 3) uint8 RGB (alpha, if the file has it, is in ``alpha``).
        faces:      (F, P) int64 vertex indices; all faces of one mesh have the same corner count.
        normals:    (N, 3) float32 unit normals, or None when the file has none.
        alpha:      (N,) uint8 or None.
        object_ids: (F,) int64 instance id per face (``habitat/mesh_semantic.ply``'s ``object_id``), else None.
    """

    vertices: np.ndarray
    colors: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    alpha: np.ndarray | None = None
    object_ids: np.ndarray | None = None

    @property
    def num_faces(self) -> int:
        return int(self.faces.shape[0])

    def triangles(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Split faces into triangles the way habitat-sim does (:func:`triangulate`); both triangles of a quad keep
        its object id.

        Returns:
            tris: (T, 3) int64 vertex indices, T = F (triangles) or 2F (quads); triangles ``2i, 2i+1`` come from quad i.
            tri_object_ids: (T,) int64, or None when the mesh has no object ids.
        """
        if self.faces.shape[1] == 3:
            return self.faces, self.object_ids
        ids = None if self.object_ids is None else np.repeat(self.object_ids, 2)  # (2F,)
        return triangulate(self.faces), ids


def triangulate(faces: np.ndarray) -> np.ndarray:
    """(F, 3) triangles as they are, (F, 4) quads ``[a, b, c, d]`` as ``[a, b, c], [a, c, d]`` (habitat-sim's split):
    (2F, 3), triangles ``2i, 2i+1`` from quad i."""
    faces = np.asarray(faces)
    if faces.shape[1] == 3:
        return faces
    return np.stack([faces[:, [0, 1, 2]], faces[:, [0, 2, 3]]], axis=1).reshape(-1, 3)  # (2F, 3)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3) float32; vertices on no face (or degenerate ones) get 0.

    Quads count as their two triangles (:func:`triangulate`).
    """
    faces = triangulate(faces)
    v = np.asarray(vertices, np.float64)
    fn = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])  # (T, 3), |fn| = 2 * area
    acc = np.zeros_like(v)
    for corner in range(3):
        np.add.at(acc, faces[:, corner], fn)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0).astype(np.float32)
