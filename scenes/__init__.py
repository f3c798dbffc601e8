"""Replica scene folders: in-memory types, PLY and ``info_semantic.json`` reading/writing.

World frame everywhere: Replica's own, Z-up (gravity -Z), metres.
"""

from .errors import SceneFormatError
from .replica_io import (
    load_replica_scene,
    load_semantic_mesh,
    make_semantic_info,
    read_ply,
    read_semantic_info,
    replica_classes,
    write_ply,
    write_replica_scene,
    write_semantic_info,
)
from .types import Mesh, ReplicaScene, SemanticInfo, SemanticObject

__all__ = [
    "Mesh",
    "ReplicaScene",
    "SceneFormatError",
    "SemanticInfo",
    "SemanticObject",
    "load_replica_scene",
    "load_semantic_mesh",
    "make_semantic_info",
    "read_ply",
    "read_semantic_info",
    "replica_classes",
    "write_ply",
    "write_replica_scene",
    "write_semantic_info",
]
