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

from viewseg.core.mesh import Mesh

__all__ = ["Mesh", "ReplicaScene", "SemanticInfo", "SemanticObject"]  # Mesh: the one mesh record, from core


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
