"""Quad-mesh primitives (boxes, rounded boxes, solids of revolution, ellipsoids, planar patches).

Every primitive is a small frozen dataclass in its *object* frame (metres, Z-up, see :mod:`.furniture`) with
two methods:

- ``face_count(cell) -> int``: how many quads ``mesh(cell)`` makes, without building it;
- ``mesh(cell) -> QuadMesh``: the surface as a grid of quads no larger than about ``cell`` metres.

All meshes are made of parametric grid patches ``P(i, j)``; quad ``[(i, j), (i+1, j), (i+1, j+1), (i, j+1)]`` is
counter-clockwise seen from the side its normal points to (normal = dP/di x dP/dj), so winding and normals
always agree. Closed solids have outward normals. Patches do not share vertices with each other (hard edges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Fewest segments per quarter turn of a round primitive (so a tiny cup still has 12 sides).
MIN_QUARTER_SEGMENTS = 3


@dataclass
class QuadMesh:
    """A quad mesh piece.

    Fields (N vertices, F quads):
        vertices: (N, 3) float64 positions, metres.
        normals:  (N, 3) float64 unit normals.
        faces:    (F, 4) int64 vertex indices, counter-clockwise around the normal.
        local:    (N, 3) float64 texture coordinates: the position in the primitive's own frame (centred,
                  unrotated), metres; procedural textures are evaluated on these.
        local_normals: (N, 3) float64 normals in that same frame.
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    local: np.ndarray
    local_normals: np.ndarray

    @property
    def num_faces(self) -> int:
        return int(self.faces.shape[0])

    @staticmethod
    def concat(meshes: list["QuadMesh"]) -> "QuadMesh":
        """All ``meshes`` as one (face indices shifted; order kept)."""
        if not meshes:
            z = np.zeros((0, 3))
            return QuadMesh(z, z.copy(), np.zeros((0, 4), np.int64), z.copy(), z.copy())
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        return QuadMesh(
            np.concatenate([m.vertices for m in meshes]),
            np.concatenate([m.normals for m in meshes]),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
            np.concatenate([m.local for m in meshes]),
            np.concatenate([m.local_normals for m in meshes]),
        )


def rotz(yaw: float) -> np.ndarray:
    """(3, 3) rotation by ``yaw`` radians about +Z (maps object axes to world axes)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def posed(mesh: QuadMesh, yaw: float, translation) -> QuadMesh:
    """``mesh`` rotated by ``yaw`` about +Z, then moved by ``translation`` (3,); ``local`` is kept."""
    r = rotz(yaw)
    return QuadMesh(mesh.vertices @ r.T + np.asarray(translation, float), mesh.normals @ r.T, mesh.faces,
                    mesh.local, mesh.local_normals)


def segments(length: float, cell: float, minimum: int = 1) -> int:
    """Number of grid cells along an edge of ``length`` metres for cells of about ``cell`` metres."""
    return max(minimum, int(math.ceil(length / cell - 1e-9)))


def _grid_faces(nu: int, nv: int) -> np.ndarray:
    """(nu * nv, 4) quads of a ``(nu + 1) x (nv + 1)`` vertex grid stored row-major (index ``i * (nv+1) + j``)."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = (i * (nv + 1) + j).ravel()
    return np.stack([a, a + nv + 1, a + nv + 2, a + 1], axis=1).astype(np.int64)


def grid_mesh(points: np.ndarray, normals: np.ndarray | None = None, local: np.ndarray | None = None) -> QuadMesh:
    """Quad mesh of a parametric grid.

    Args:
        points:  (nu + 1, nv + 1, 3) positions ``P(i, j)``.
        normals: (nu + 1, nv + 1, 3) or (3,) normals; None: from finite differences, ``dP/di x dP/dj``.
        local:   (nu + 1, nv + 1, 3) texture coordinates; None: ``points``.
    """
    nu, nv = points.shape[0] - 1, points.shape[1] - 1
    if normals is None:
        du = np.gradient(points, axis=0)
        dv = np.gradient(points, axis=1)
        normals = np.cross(du, dv)
    normals = np.broadcast_to(np.asarray(normals, float), points.shape)
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    normals = np.where(length > 1e-12, normals / np.maximum(length, 1e-12), np.array([0.0, 0.0, 1.0]))
    loc = points if local is None else local
    n = normals.reshape(-1, 3).copy()
    return QuadMesh(points.reshape(-1, 3).copy(), n, _grid_faces(nu, nv), loc.reshape(-1, 3).copy(), n.copy())


@dataclass(frozen=True)
class Patch:
    """A planar quadrilateral ``corners = (c00, c10, c11, c01)`` (4, 3), bilinearly gridded.

    The normal is ``(c10 - c00) x (c01 - c00)`` normalised. Vertices on an edge are computed from that edge's two
    corners only, so two patches given bit-identical shared corners meet without a crack.
    """

    corners: tuple[tuple[float, float, float], ...]

    def _counts(self, cell: float) -> tuple[int, int]:
        c = np.asarray(self.corners, float)
        lu = max(np.linalg.norm(c[1] - c[0]), np.linalg.norm(c[2] - c[3]))
        lv = max(np.linalg.norm(c[3] - c[0]), np.linalg.norm(c[2] - c[1]))
        return segments(lu, cell), segments(lv, cell)

    def face_count(self, cell: float) -> int:
        nu, nv = self._counts(cell)
        return nu * nv

    def mesh(self, cell: float) -> QuadMesh:
        c00, c10, c11, c01 = (np.asarray(c, float) for c in self.corners)
        nu, nv = self._counts(cell)
        s = np.linspace(0.0, 1.0, nu + 1)[:, None, None]
        t = np.linspace(0.0, 1.0, nv + 1)[None, :, None]
        pts = (c00 * (1 - s) + c10 * s) * (1 - t) + (c01 * (1 - s) + c11 * s) * t  # (nu+1, nv+1, 3)
        n = np.cross(c10 - c00, c01 - c00)
        return grid_mesh(pts, n / np.linalg.norm(n))


# Unit-cube faces as (axis of the normal, sign, u axis, v axis) with u x v = sign * e_axis.
_CUBE_FACES = ((0, 1, 1, 2), (0, -1, 2, 1), (1, 1, 2, 0), (1, -1, 0, 2), (2, 1, 0, 1), (2, -1, 1, 0))


def _cube_face_grid(half: np.ndarray, face: tuple[int, int, int, int], nu: int, nv: int) -> np.ndarray:
    """(nu+1, nv+1, 3) points of one face of the box ``[-half, half]``."""
    axis, sign, ua, va = face
    pts = np.zeros((nu + 1, nv + 1, 3))
    pts[..., axis] = sign * half[axis]
    pts[..., ua] = np.linspace(-half[ua], half[ua], nu + 1)[:, None]
    pts[..., va] = np.linspace(-half[va], half[va], nv + 1)[None, :]
    return pts


@dataclass(frozen=True)
class Box:
    """Axis-aligned box of ``size`` (3,) metres centred at ``center`` (3,), turned by ``yaw`` about +Z.

    ``open_faces`` lists faces left out, as ``"+x" "-x" "+y" "-y" "+z" "-z"`` (e.g. a hidden bottom).
    """

    size: tuple[float, float, float]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    open_faces: tuple[str, ...] = ()

    def _faces(self):
        names = ("+x", "-x", "+y", "-y", "+z", "-z")
        return [f for f, name in zip(_CUBE_FACES, names) if name not in self.open_faces]

    def face_count(self, cell: float) -> int:
        s = self.size
        return sum(segments(s[f[2]], cell) * segments(s[f[3]], cell) for f in self._faces())

    def mesh(self, cell: float) -> QuadMesh:
        half = np.asarray(self.size, float) / 2
        parts = []
        for f in self._faces():
            nu, nv = segments(2 * half[f[2]], cell), segments(2 * half[f[3]], cell)
            n = np.zeros(3)
            n[f[0]] = f[1]
            parts.append(grid_mesh(_cube_face_grid(half, f, nu, nv), n))
        return posed(QuadMesh.concat(parts), self.yaw, self.center)


@dataclass(frozen=True)
class RoundedBox:
    """Box of ``size`` (3,) with edges rounded by ``radius`` (m), optionally puffed like a pillow.

    ``bulge`` (m) pushes the middle of the two faces across the thinnest axis outward by up to that much.
    Centre ``center`` (3,), turned by ``yaw`` about +Z.
    """

    size: tuple[float, float, float]
    radius: float
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    bulge: float = 0.0

    def _counts(self, f, cell: float) -> tuple[int, int]:
        s = self.size
        return segments(s[f[2]], cell, 4), segments(s[f[3]], cell, 4)

    def face_count(self, cell: float) -> int:
        return sum(a * b for a, b in (self._counts(f, cell) for f in _CUBE_FACES))

    def mesh(self, cell: float) -> QuadMesh:
        half = np.asarray(self.size, float) / 2
        thin = int(np.argmin(half))
        if self.bulge:  # keep the puffed faces inside ``size``
            half[thin] = max(half[thin] - self.bulge, half[thin] * 0.3)
        r = min(self.radius, float(half.min()) * 0.999)
        inner = half - r
        parts = []
        for f in _CUBE_FACES:
            nu, nv = self._counts(f, cell)
            p = _cube_face_grid(half, f, nu, nv)  # (nu+1, nv+1, 3)
            q = np.clip(p, -inner, inner)
            d = p - q
            dn = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
            pts = q + r * dn
            if self.bulge:
                across = [a for a in range(3) if a != thin]
                w = np.prod(1 - (p[..., across] / half[across]) ** 2, axis=-1)  # 1 in the middle, 0 at the rim
                pts[..., thin] += np.sign(p[..., thin]) * (self.size[thin] / 2 - half[thin]) * w
            normals = None if self.bulge else dn
            parts.append(grid_mesh(pts, normals, local=p))
        return posed(QuadMesh.concat(parts), self.yaw, self.center)


def _squircle(m: int) -> np.ndarray:
    """(m+1, m+1, 2) the square grid ``[-1, 1]^2`` mapped onto the unit disc (boundary exactly on the circle)."""
    x = np.linspace(-1.0, 1.0, m + 1)[:, None]
    y = np.linspace(-1.0, 1.0, m + 1)[None, :]
    return np.stack(np.broadcast_arrays(x * np.sqrt(1 - y**2 / 2), y * np.sqrt(1 - x**2 / 2)), axis=-1)


def _ring_order(m: int) -> np.ndarray:
    """(4m, 2) grid indices (a, b) of the square's boundary, counter-clockwise seen from +Z, no repeats."""
    right = [(m, b) for b in range(0, m)]
    top = [(a, m) for a in range(m, 0, -1)]
    left = [(0, b) for b in range(m, 0, -1)]
    bottom = [(a, 0) for a in range(0, m)]
    return np.array(right + top + left + bottom)


@dataclass(frozen=True)
class Lathe:
    """Solid of revolution about the local Z axis.

    ``profile``: ((r, z), ...) metres, traversed so that the surface's outside is on the right when walking
    up the profile in the (r, z) half-plane (outer walls go up, inner walls of a cup come down).
    ``caps``: (bottom, top) cap at the first / last profile point: +1 (normal +Z), -1 (normal -Z) or 0 (none);
    a capped end needs r > 0. The axis runs along ``axis`` ("x", "y" or "z") through ``center`` (3,).
    """

    profile: tuple[tuple[float, float], ...]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    caps: tuple[int, int] = (0, 0)
    axis: str = "z"

    def _counts(self, cell: float) -> tuple[int, list[int]]:
        prof = np.asarray(self.profile, float)
        rmax = float(prof[:, 0].max())
        m = segments(0.5 * math.pi * rmax, cell, MIN_QUARTER_SEGMENTS)
        seg = [segments(float(np.hypot(*(b - a))), cell) for a, b in zip(prof[:-1], prof[1:])]
        return m, seg

    def face_count(self, cell: float) -> int:
        m, seg = self._counts(cell)
        caps = sum(1 for c in self.caps if c) * m * m
        return 4 * m * sum(seg) + caps

    def mesh(self, cell: float) -> QuadMesh:
        prof = np.asarray(self.profile, float)
        m, seg = self._counts(cell)
        disc = _squircle(m)  # (m+1, m+1, 2)
        ring_idx = _ring_order(m)
        ring = disc[ring_idx[:, 0], ring_idx[:, 1]]  # (4m, 2) unit circle, CCW
        # Densified profile with per-point (r, z) normals (averaged at interior points).
        pts, nrm = [], []
        for k, (a, b) in enumerate(zip(prof[:-1], prof[1:])):
            t = np.linspace(0, 1, seg[k] + 1)[:, None]
            tang = b - a
            n = np.array([tang[1], -tang[0]]) / max(np.hypot(*tang), 1e-12)
            sub = a * (1 - t) + b * t
            pts.append(sub if k == 0 else sub[1:])
            nrm.append(np.repeat(n[None], len(sub) if k == 0 else len(sub) - 1, axis=0))
        p2 = np.concatenate(pts)  # (K, 2)
        n2 = np.concatenate(nrm)
        # average normals at segment joints so shading is smooth along the profile
        joint = np.cumsum([0] + seg)[1:-1]
        for j in joint:
            avg = n2[j] + n2[j + 1] if j + 1 < len(n2) else n2[j]
            n2[j] = avg / max(np.linalg.norm(avg), 1e-12)
        ring_c = np.concatenate([ring, ring[:1]])  # closed ring (4m+1, 2)
        side_p = np.zeros((len(ring_c), len(p2), 3))
        side_p[..., :2] = ring_c[:, None, :] * p2[None, :, 0:1]
        side_p[..., 2] = p2[None, :, 1]
        side_n = np.zeros_like(side_p)
        side_n[..., :2] = ring_c[:, None, :] * n2[None, :, 0:1]
        side_n[..., 2] = n2[None, :, 1]
        parts = [grid_mesh(side_p, side_n)]
        for end, sign in ((0, self.caps[0]), (-1, self.caps[1])):
            if not sign:
                continue
            r, z = p2[end]
            cap = np.zeros((m + 1, m + 1, 3))
            cap[..., :2] = disc * r
            cap[..., 2] = z
            cm = grid_mesh(cap, np.array([0.0, 0.0, 1.0]))
            if sign < 0:
                cm.faces = cm.faces[:, ::-1].copy()
                cm.normals = -cm.normals
                cm.local_normals = -cm.local_normals
            parts.append(cm)
        mesh = QuadMesh.concat(parts)
        perm = {"z": [0, 1, 2], "x": [2, 0, 1], "y": [1, 2, 0]}[self.axis]  # cyclic: a rotation, winding kept
        v, n = mesh.vertices[:, perm], mesh.normals[:, perm]
        return QuadMesh(v + np.asarray(self.center, float), n, mesh.faces, mesh.local, mesh.local_normals)


def cylinder(radius: float, height: float, center=(0.0, 0.0, 0.0), axis: str = "z", top_radius: float | None = None,
             caps: tuple[int, int] = (-1, 1)) -> Lathe:
    """Closed cylinder (frustum if ``top_radius`` is given), ``height`` m along ``axis``, centred at ``center``."""
    rt = radius if top_radius is None else top_radius
    return Lathe(((radius, -height / 2), (rt, height / 2)), center, caps, axis)


@dataclass(frozen=True)
class Ellipsoid:
    """Ellipsoid with semi-axes ``radii`` (3,) m centred at ``center`` (a cube sphere: quads only, no poles)."""

    radii: tuple[float, float, float]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _n(self, cell: float) -> int:
        return segments(0.5 * math.pi * max(self.radii), cell, MIN_QUARTER_SEGMENTS)

    def face_count(self, cell: float) -> int:
        return 6 * self._n(cell) ** 2

    def mesh(self, cell: float) -> QuadMesh:
        n = self._n(cell)
        radii = np.asarray(self.radii, float)
        parts = []
        for f in _CUBE_FACES:
            p = _cube_face_grid(np.ones(3), f, n, n)
            # equal-angle cube map: tan warp spreads quads evenly over the sphere
            w = np.tan(p * (math.pi / 4))
            w[..., f[0]] = p[..., f[0]]
            s = w / np.linalg.norm(w, axis=-1, keepdims=True)
            parts.append(grid_mesh(s * radii, s / radii, local=s * radii))
        mesh = QuadMesh.concat(parts)
        mesh.vertices = mesh.vertices + np.asarray(self.center, float)
        return mesh


@dataclass(frozen=True)
class Drape:
    """A hanging sheet with vertical folds (a curtain), facing +Y: ``width`` x ``height`` m in the local X-Z plane.

    The sheet's Y offset is ``amplitude * sin(2 pi x / period)`` (m); ``center`` (3,) is its bottom-centre on the
    fold's mid-plane; turned by ``yaw`` about +Z. One-sided (nothing sees behind a curtain).
    """

    width: float
    height: float
    amplitude: float
    period: float
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0

    def _counts(self, cell: float) -> tuple[int, int]:
        folds = int(math.ceil(self.width / self.period))
        return segments(self.height, cell), segments(self.width * 1.3, cell, 6 * folds)

    def face_count(self, cell: float) -> int:
        a, b = self._counts(cell)
        return a * b

    def mesh(self, cell: float) -> QuadMesh:
        nz, nx = self._counts(cell)
        z = np.linspace(0.0, self.height, nz + 1)[:, None]
        x = np.linspace(-self.width / 2, self.width / 2, nx + 1)[None, :]
        ph = 2 * math.pi * x / self.period
        pts = np.stack(np.broadcast_arrays(x, self.amplitude * np.sin(ph), z), axis=-1)  # (nz+1, nx+1, 3)
        slope = self.amplitude * 2 * math.pi / self.period * np.cos(ph)
        normals = np.stack(np.broadcast_arrays(-slope, np.ones_like(slope), np.zeros_like(z)), axis=-1)
        return posed(grid_mesh(pts, normals), self.yaw, self.center)


#: Any primitive (all have ``face_count(cell)`` and ``mesh(cell)``).
Shape = Patch | Box | RoundedBox | Lathe | Ellipsoid | Drape
