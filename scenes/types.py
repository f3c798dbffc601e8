"""In-memory form of one Replica scene folder.

World frame: Replica's own, Z-up (gravity along -Z), metres. Nothing here changes axes.

A scene folder holds three files we use (see ``../shared/notes/replica-format.md``)::

    mesh.ply                     quad mesh, vertex colours          -> ReplicaScene.mesh
    habitat/mesh_semantic.ply    quad mesh, per-face object_id      -> ReplicaScene.semantic_mesh
    habitat/info_semantic.json   instance id -> class               -> ReplicaScene.info
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Mesh:
    """A polygon mesh as stored in a Replica PLY.

    Fields (N vertices, F faces, P = 3 or 4 corners per face):
        vertices:   (N, 3) float32, metres, Replica world (Z-up).
        normals:    (N, 3) float32 unit normals, or None when the file has none.
        colors:     (N, 3) uint8 RGB (alpha, if the file has it, is in ``alpha``).
        alpha:      (N,) uint8 or None.
        faces:      (F, P) int64 vertex indices; all faces of one mesh have the same corner count.
        object_ids: (F,) int64 instance id per face (only ``habitat/mesh_semantic.ply``), else None.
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
        """Split faces into triangles the way habitat-sim does.

        A quad ``[a, b, c, d]`` becomes ``[a, b, c], [a, c, d]``; both triangles keep the quad's object id.

        Returns:
            tris: (T, 3) int64 vertex indices, T = F (triangles) or 2F (quads); triangles ``2i, 2i+1`` come from quad i.
            tri_object_ids: (T,) int64, or None when the mesh has no object ids.
        """
        f = self.faces
        if f.shape[1] == 3:
            return f, self.object_ids
        tris = np.stack([f[:, [0, 1, 2]], f[:, [0, 2, 3]]], axis=1).reshape(-1, 3)  # (2F, 3)
        ids = None if self.object_ids is None else np.repeat(self.object_ids, 2)  # (2F,)
        return tris, ids


@dataclass(frozen=True)
class SemanticObject:
    """One entry of ``info_semantic.json``'s ``objects`` list.

    ``class_id`` is Replica's class id (1..101) or -1 for pseudo-objects, whose ``class_name`` is one of
    ``undefined``, ``non-plane``, ``plane``, ``anonymize_text``, ``anonymize_picture``.
    The oriented box is in the Replica world frame: ``center`` and ``sizes`` in metres, ``rotation`` a
    quaternion ``[x, y, z, w]``.
    """

    id: int
    class_id: int
    class_name: str
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sizes: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    node_id: int = 0


@dataclass
class SemanticInfo:
    """``habitat/info_semantic.json``.

    ``id_to_label[i]`` is the Replica class id of instance ``i`` (index 0 is -2, unlabeled/pseudo -1).
    ``classes`` is the list of (class id, class name), ids 1..101, the same in every scene.
    """

    classes: list[tuple[int, str]]
    objects: list[SemanticObject]
    id_to_label: list[int]
    gravity_dir: tuple[float, float, float] = (0.0, 0.0, -1.0)

    def class_name_by_instance(self) -> dict[int, str]:
        """instance id -> class name (pseudo-classes included)."""
        return {o.id: o.class_name for o in self.objects}


@dataclass
class ReplicaScene:
    """One scene folder loaded into memory (see module docstring for the files)."""

    root: Path
    mesh: Mesh
    semantic_mesh: Mesh
    info: SemanticInfo
    name: str = field(default="")
