"""What an object is made of: parts (a primitive + a material) and the surfaces other objects can stand on.

Object frame (used by every builder in :mod:`.furniture` and :mod:`.objects`): metres, Z up, origin at the
bottom-centre of the object's box; the object occupies ``[-sx/2, sx/2] x [-sy/2, sy/2] x [0, sz]`` for its size
``(sx, sy, sz)``; its front faces +Y and its back (-Y) goes against a wall. Placement (:mod:`.layout`) turns the
object about +Z by ``yaw`` and moves its origin to ``position``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .primitives import Box, QuadMesh, Shape, cylinder
from .texture import Material, albedo


@dataclass(frozen=True)
class Part:
    """One primitive of an object, in the object frame, with its material."""

    shape: Shape
    material: Material


@dataclass(frozen=True)
class Surface:
    """A flat place to put things, in the object frame.

    Fields:
        center:    (3,) centre of the surface rectangle, metres (z = its height).
        size:      (2,) extent along object X and Y, metres.
        clearance: free height above it, metres (e.g. up to the next shelf board).
    """

    center: tuple[float, float, float]
    size: tuple[float, float]
    clearance: float = 1.0


@dataclass
class Assembly:
    """An object's geometry: ``parts`` plus the ``surfaces`` children may be placed on."""

    parts: list[Part]
    surfaces: list[Surface] = field(default_factory=list)

    def face_count(self, cell: float) -> int:
        return sum(p.shape.face_count(cell) for p in self.parts)

    def build(self, cell: float) -> tuple[QuadMesh, np.ndarray, np.ndarray]:
        """Mesh and colour every part.

        Returns:
            mesh:     all parts, object frame.
            albedo:   (N, 3) sRGB [0, 1] per vertex.
            emissive: (N,) per vertex.
        """
        meshes, cols, emis = [], [], []
        for part in self.parts:
            m = part.shape.mesh(cell)
            meshes.append(m)
            cols.append(albedo(m.local, m.local_normals, part.material, cell))
            emis.append(np.full(len(m.vertices), part.material.emissive))
        return QuadMesh.concat(meshes), np.concatenate(cols), np.concatenate(emis)


# ------------------------------------------------------------------------------------------------ helpers


def box(mat: Material, x0: float, x1: float, y0: float, y1: float, z0: float, z1: float,
        open_faces: tuple[str, ...] = (), yaw: float = 0.0) -> Part:
    """Box part spanning ``[x0, x1] x [y0, y1] x [z0, z1]`` (object frame, metres)."""
    if not (x1 > x0 and y1 > y0 and z1 > z0):
        raise ValueError(f"empty box [{x0}, {x1}] x [{y0}, {y1}] x [{z0}, {z1}]")
    return Part(Box((x1 - x0, y1 - y0, z1 - z0), ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), yaw, open_faces),
                mat)


def cyl(mat: Material, x: float, y: float, z0: float, z1: float, r: float, top_r: float | None = None) -> Part:
    """Upright closed cylinder (or frustum) of radius ``r`` from ``z0`` to ``z1`` at ``(x, y)``."""
    return Part(cylinder(r, z1 - z0, (x, y, (z0 + z1) / 2), "z", top_r), mat)


def hcyl(mat: Material, center: tuple[float, float, float], length: float, r: float, axis: str = "x") -> Part:
    """Horizontal closed cylinder along ``axis`` ("x" or "y")."""
    return Part(cylinder(r, length, center, axis), mat)
