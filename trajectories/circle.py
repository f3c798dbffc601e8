"""Habitat-style circling-agent trajectories with free-space checks.

World: Replica's, Z-up, metres. Poses are ``c2w_opencv`` (see :mod:`viewseg.core.camera`); depth is
planar z-depth.

Free space (:class:`FreeSpace`)
-------------------------------
A point ``p`` is *free* when both hold:

1. **clearance**: its unsigned distance to the nearest triangle (Open3D ``compute_distance``) is
   ``>= min_clearance``;
2. **inside the room, outside every object**: each of the :data:`PROBE_DIRECTIONS` (20 fixed unit vectors
   on a Fibonacci sphere, none parallel to a coordinate plane, so rays never run exactly along the faces of
   axis-aligned boxes) cast from ``p`` *hits* a triangle whose geometric normal faces the ray,
   ``dot(n, d) < 0`` (a front face). The geometric normal is the winding normal
   ``n = (v1 - v0) x (v2 - v0)``, never the PLY's vertex normals.

The rule relies on Replica's orientation, which is also what back-face culling needs: the room shell (floor,
walls, ceiling) is wound so that its normals point *into* the room, and every object's faces point *out of*
the object. Then from a free point every ray first meets either the shell from the inside or an object from
the outside: a front face. From inside a closed object the first hit is the object's inner side (a back
face); from behind a wall, the shell's back. A ray that hits nothing means ``p`` sees out of the room
(outside the shell, or through a hole in it): ``p`` is not free. ``max_bad_rays`` (default 0) tolerates a
few such rays for scanned meshes with holes.

The circle (:func:`circle_trajectory`)
--------------------------------------
- floor: :meth:`FreeSpace.floor_height`; cameras fly at ``floor + cfg.height``.
- centre: :meth:`FreeSpace.center`, the xy centre of the bounding box, or, when that point is not free at
  camera height (an L-shaped room, a column), the nearest free point of a grid over the box.
- radius (``cfg.radius=None``): search down from the room's half-extent seen from the centre (the farthest
  bounding-box side) in ``cfg.radius_step`` steps to ``cfg.min_radius``; take the largest radius at which at
  least ``cfg.min_free_fraction`` of the circle is free; if no radius reaches it, the radius with the most free
  circle (the largest of ties); none free anywhere is a ``ValueError``.
- views: ``num_views`` slots at equal angles (counter-clockwise from +x). Each slot tries candidate
  positions in a fixed order (:data:`RADIAL_FACTORS` along the radius, then :data:`ANGLE_OFFSETS` of the
  slot spacing) and keeps the first one that is free and whose view passes the near-surface check
  (no more than ``max_near_fraction`` of a low-resolution ray-cast image closer than ``min_near_distance``);
  only when no position passes are the :data:`YAW_OFFSETS_DEG` tried. A slot with no valid view is skipped
  and replaced by extra slots halfway between the existing ones (then at quarter spacings ...), so exactly
  ``num_views`` views result, ordered by angle; if even that fails, a ``ValueError`` says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from viewseg.core.camera import DEFAULT_INTRINSICS, Intrinsics
from viewseg.core.raycast import RaycastScene

#: Look modes of :class:`CircleConfig`.
LOOK_MODES = ("center", "outward", "along")


def _fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) float64 unit vectors spread evenly over the sphere (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


#: (20, 3) fixed probe directions of the inside test (see the module docstring).
PROBE_DIRECTIONS = _fibonacci_sphere(20)

#: Candidate radii of a slot, as fractions of the circle's radius, in the order tried (inward first:
#: the outside of a circle is usually closer to the walls).
RADIAL_FACTORS = (1.0, 0.95, 1.05, 0.9, 1.1, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6, 0.55, 0.5)
#: Candidate angle offsets of a slot, as fractions of the spacing between slots, in the order tried.
ANGLE_OFFSETS = (0.0, 0.25, -0.25, 0.45, -0.45)
#: Yaw offsets (degrees) tried, in order, when no candidate position of a slot passes the near check.
YAW_OFFSETS_DEG = (0.0, 15.0, -15.0, 30.0, -30.0)
#: Extra slots halve the spacing this many times at most (1: halfway, 2: quarters, ...).
MAX_EXTRA_LEVELS = 3


class FreeSpace:
    """Free-space queries on one scene's triangles (Open3D ``RaycastingScene``, Embree); rule in the module docstring.

    Args:
        vertices: (N, 3) float, metres, Replica world.
        triangles: (T, 3) int vertex indices, wound as in the module docstring.
        max_bad_rays: how many of the probe rays may miss or hit a back face with the point still counted
            inside the room (0: all must hit front faces).
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray, max_bad_rays: int = 0):
        self.scene = RaycastScene(vertices, triangles)  # validates the mesh
        V, T = self.scene.vertices, self.scene.triangles  # (N, 3) float32, (T, 3) uint32
        self.vertices, self.triangles, self.max_bad_rays = V, T, int(max_bad_rays)
        v = V.astype(np.float64)
        v0, v1, v2 = v[T[:, 0]], v[T[:, 1]], v[T[:, 2]]
        self._normals = np.cross(v1 - v0, v2 - v0).astype(np.float32)  # (T, 3) winding normals, unnormalised (signs used)
        self.bounds_min = V.min(axis=0).astype(np.float64)  # (3,)
        self.bounds_max = V.max(axis=0).astype(np.float64)  # (3,)

    @classmethod
    def from_mesh(cls, mesh, max_bad_rays: int = 0) -> "FreeSpace":
        """From a :class:`~viewseg.scenes.types.Mesh` (quads split as habitat-sim does), a
        :class:`~viewseg.render.types.RenderMesh`, or a :class:`~viewseg.scenes.types.ReplicaScene`
        (its semantic mesh)."""
        if hasattr(mesh, "semantic_mesh"):  # ReplicaScene
            mesh = mesh.semantic_mesh
        if hasattr(mesh, "tri_instance"):  # RenderMesh
            return cls(mesh.vertices, mesh.triangles, max_bad_rays)
        if hasattr(mesh, "faces"):  # Mesh
            tris, _ = mesh.triangles()
            return cls(mesh.vertices, tris, max_bad_rays)
        raise TypeError(f"FreeSpace.from_mesh: expected a Mesh, RenderMesh or ReplicaScene, got {type(mesh).__name__}")

    # ------------------------------------------------------------------------------------------ queries

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """(M,) float64 distance (metres) from each of the (M, 3) points to the nearest triangle."""
        return self.scene.distance(np.asarray(points, np.float64).reshape(-1, 3))

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(M,) bool: the probe-ray rule of the module docstring (inside the room, outside every closed object)."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        D = PROBE_DIRECTIONS
        prim = self.scene.cast(p[:, None, :], D[None, :, :]).primitive  # (M, K), -1 where missed
        front = np.zeros(prim.shape, dtype=bool)
        hit = prim >= 0
        n = self._normals[prim[hit]]  # (H, 3)
        front[hit] = np.einsum("hk,hk->h", n, np.broadcast_to(D, prim.shape + (3,))[hit]) < 0.0
        return (~front).sum(axis=1) <= self.max_bad_rays

    def is_free(self, points: np.ndarray, min_clearance: float = 0.2) -> np.ndarray:
        """(M,) bool: clearance >= ``min_clearance`` (metres) and :meth:`inside`, for (M, 3) points."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        free = self.clearance(p) >= min_clearance
        if free.any():
            free[free] = self.inside(p[free])
        return free

    def planar_depth(self, intr: Intrinsics, c2w_opencv: np.ndarray) -> np.ndarray:
        """(P, H, W) float64 planar depth of P cameras ((P, 4, 4) or (4, 4) -> P = 1) at ``intr``'s size; 0 = no hit."""
        c2w = np.asarray(c2w_opencv, np.float64).reshape(-1, 4, 4)
        return self.scene.planar_depth(intr, c2w).astype(np.float64)  # (P, H, W)

    def floor_height(self) -> float:
        """z of the floor: over a 9x9 grid of columns across the bounding box, the lowest surface crossed by a ray
        cast straight up from below the mesh *whose winding normal faces up* (a floor, or a slab's top; not a
        slab's underside, nor the ceiling of a column without floor); the median over the columns that have one.
        With none anywhere, the lowest vertex z."""
        lo, hi = self.bounds_min, self.bounds_max
        gx = np.linspace(lo[0], hi[0], 11)[1:-1]
        gy = np.linspace(lo[1], hi[1], 11)[1:-1]
        xx, yy = np.meshgrid(gx, gy)
        z0 = lo[2] - 1.0
        origins = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, z0)], -1)  # (81, 3) below the mesh
        hits = self.scene.all_hits(origins, np.array([0.0, 0.0, 1.0]))  # every hit of every upward ray
        t = hits.t.astype(np.float64)  # (I,)
        ray = hits.ray  # (I,)
        up = self._normals[hits.primitive, 2] > 0.0  # (I,)
        lowest = np.full(len(origins), np.inf)
        np.minimum.at(lowest, ray[up], t[up])  # (81,) lowest up-facing hit per column
        lowest = lowest[np.isfinite(lowest)]
        if lowest.size == 0:
            return float(lo[2])
        return float(np.median(z0 + lowest))

    def center(self, z: float, min_clearance: float = 0.2, grid: int = 41) -> np.ndarray | None:
        """(2,) xy centre of the circle at height ``z``: the bounding box's xy centre if free there, else the free
        point of a ``grid`` x ``grid`` lattice over the box nearest to it; None when no lattice point is free."""
        lo, hi = self.bounds_min, self.bounds_max
        c = (lo[:2] + hi[:2]) / 2.0
        if self.is_free(np.array([c[0], c[1], z]), min_clearance)[0]:
            return c
        xx, yy = np.meshgrid(np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid))
        pts = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, z)], -1)  # (grid^2, 3)
        d = np.linalg.norm(pts[:, :2] - c, axis=1)
        order = np.argsort(d, kind="stable")
        free = self.is_free(pts[order], min_clearance)
        if not free.any():
            return None
        return pts[order[np.argmax(free)], :2].copy()


@dataclass(frozen=True)
class CircleConfig:
    """How :func:`circle_trajectory` places the cameras (rules in the module docstring)."""

    num_views: int = 60
    """Number of views; exactly this many are returned."""
    height: float = 1.5
    """Camera height above the floor, metres."""
    radius: float | None = None
    """Circle radius in metres; None searches the largest mostly-free radius."""
    look: str = field(default="center", metadata={"choices": LOOK_MODES})
    """Viewing direction in xy: 'center' (towards the circle's centre), 'outward' (away from it) or 'along'
    (tangent to the path, direction of travel = counter-clockwise)."""
    pitch_deg: float = -10.0
    """Camera pitch in degrees, negative looks down (an agent's camera looks slightly down)."""
    pitch_jitter_deg: float = 0.0
    """Per-view pitch noise, uniform in [-j, j] degrees."""
    yaw_jitter_deg: float = 0.0
    """Per-view yaw noise, uniform in [-j, j] degrees."""
    min_clearance: float = 0.2
    """A camera centre must be at least this far (metres) from every surface."""
    min_near_distance: float = 0.5
    """Pixels whose planar depth is below this (metres) count as 'near'."""
    max_near_fraction: float = 0.5
    """A view is rejected when more than this fraction of its pixels are near (1.0 turns the check off)."""
    near_check_width: int = 32
    """Width in pixels of the ray-cast image of the near check; the height follows the aspect (32 -> 32x24)."""
    min_radius: float = 0.3
    """Smallest radius the automatic search tries, metres."""
    radius_step: float = 0.05
    """Step of the automatic radius search, metres."""
    min_free_fraction: float = 0.75
    """The automatic radius is the largest at which at least this fraction of the circle is free."""
    max_bad_rays: int = 0
    """Probe rays that may miss or hit a back face with a point still inside (for scanned meshes with holes)."""
    seed: int = 0
    """Seed of the jitter; the same seed gives the same trajectory."""

    def __post_init__(self):
        if self.num_views < 1:
            raise ValueError(f"num_views must be >= 1, got {self.num_views}")
        if self.look not in LOOK_MODES:
            raise ValueError(f"look must be one of {', '.join(LOOK_MODES)}, got {self.look!r}")
        if self.radius is not None and not self.radius > 0:
            raise ValueError(f"radius must be positive or None, got {self.radius}")
        if not -90.0 < self.pitch_deg + self.pitch_jitter_deg < 90.0 or not -90.0 < self.pitch_deg - self.pitch_jitter_deg < 90.0:
            raise ValueError("pitch_deg +- pitch_jitter_deg must stay inside (-90, 90) degrees")
        if self.min_radius <= 0 or self.radius_step <= 0:
            raise ValueError("min_radius and radius_step must be positive")
        if self.near_check_width < 1:
            raise ValueError(f"near_check_width must be >= 1, got {self.near_check_width}")


@dataclass
class Trajectory:
    """A circling trajectory of N views (Replica world, metres; angles in radians unless named ``_deg``).

    Fields:
        c2w_opencv: (N, 4, 4) float64 camera-to-world, OpenCV camera axes, ordered counter-clockwise.
        center: (3,) float64 the circle's centre at camera height.
        radius: the circle's nominal radius; a view may sit at another radius (``radii``).
        height: camera height above the floor.
        floor_z: world z of the floor.
        look: the look mode (see :class:`CircleConfig`).
        angles: (N,) float64 azimuth of each camera centre about ``center``, in [0, 2 pi), from +x.
        radii: (N,) float64 distance of each camera centre from ``center`` in xy.
        yaw_offsets_deg: (N,) float64 yaw turned away from the look mode to pass the near check (mostly 0).
        yaw_jitter_deg: (N,) float64 random yaw noise applied.
        pitch_deg: (N,) float64 pitch of each view, jitter included.
        near_fraction: (N,) float64 fraction of near pixels measured by the near check.
        scene_name: name of the scene, '' when unknown.
    """

    c2w_opencv: np.ndarray
    center: np.ndarray
    radius: float
    height: float
    floor_z: float
    look: str
    angles: np.ndarray
    radii: np.ndarray
    yaw_offsets_deg: np.ndarray
    yaw_jitter_deg: np.ndarray
    pitch_deg: np.ndarray
    near_fraction: np.ndarray
    scene_name: str = field(default="")

    @property
    def num_views(self) -> int:
        return int(self.c2w_opencv.shape[0])

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) camera centres."""
        return self.c2w_opencv[:, :3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        """(N, 3) unit viewing directions (camera +z)."""
        return self.c2w_opencv[:, :3, 2].copy()


def yaw_pitch_c2w(positions: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(P, 4, 4) c2w_opencv of level (no roll) cameras at (P, 3) ``positions`` looking along azimuth ``yaw`` (P,)
    (radians, from +x towards +y) and elevation ``pitch`` (P,) (radians, negative = down).

    Same as ``look_at_opencv(p, p + forward)`` with forward = (cos p cos y, cos p sin y, sin p), up = +z.
    """
    yaw, pitch = np.asarray(yaw, np.float64), np.asarray(pitch, np.float64)
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    z = np.stack([cp * cy, cp * sy, sp], -1)  # (P, 3) forward
    x = np.stack([sy, -cy, np.zeros_like(cy)], -1)  # (P, 3) right = forward x up, normalised
    y = np.cross(z, x)  # (P, 3) down
    c2w = np.zeros(yaw.shape + (4, 4))
    c2w[..., :3, 0], c2w[..., :3, 1], c2w[..., :3, 2] = x, y, z
    c2w[..., :3, 3] = positions
    c2w[..., 3, 3] = 1.0
    return c2w


def _near_fractions(fs: FreeSpace, intr_small: Intrinsics, c2w: np.ndarray, min_near: float) -> np.ndarray:
    """(P,) fraction of pixels of each (P, 4, 4) view whose planar depth is in (0, min_near)."""
    depth = fs.planar_depth(intr_small, c2w)  # (P, h, w)
    return ((depth > 0) & (depth < min_near)).mean(axis=(1, 2))


@dataclass(frozen=True)
class _View:
    """One accepted view of a slot (fields as in :class:`Trajectory`)."""

    slot_angle: float
    c2w: np.ndarray
    angle: float
    radius: float
    yaw_offset_deg: float
    yaw_jitter_deg: float
    pitch_deg: float
    near_fraction: float


def _circular_distance(a: float, b: float) -> float:
    d = (a - b) % (2.0 * math.pi)
    return min(d, 2.0 * math.pi - d)


def _solve_slot(fs, intr_small, cfg, centre, z, radius, theta, spacing, yaw_jit_deg, pitch_jit_deg) -> _View | str:
    """The first valid view of the slot at angle ``theta`` (candidate order in the module docstring), or the
    reason there is none: 'not free' (no candidate position is free) or 'near' (every view fails the near check)."""
    rf = np.array(RADIAL_FACTORS)
    ao = np.array(ANGLE_OFFSETS)
    ang = theta + np.repeat(ao, len(rf)) * spacing  # (C,) angle-offset-major, radial factors inside
    r = radius * np.tile(rf, len(ao))  # (C,)
    pos = np.stack([centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang), np.full(ang.shape, z)], -1)  # (C, 3)
    free = fs.is_free(pos, cfg.min_clearance)
    if not free.any():
        return "not free"
    p = pos[free]  # (F, 3) in the order tried
    phi = np.arctan2(p[:, 1] - centre[1], p[:, 0] - centre[0])  # (F,) azimuth of each position about the centre
    base = {"center": phi + math.pi, "outward": phi, "along": phi + math.pi / 2}[cfg.look]  # (F,) look-mode yaw
    pitch_deg = cfg.pitch_deg + pitch_jit_deg
    for yaw_off in YAW_OFFSETS_DEG:
        yaw = base + math.radians(yaw_off + yaw_jit_deg)
        c2w = yaw_pitch_c2w(p, yaw, np.full(len(p), math.radians(pitch_deg)))  # (F, 4, 4)
        near = _near_fractions(fs, intr_small, c2w, cfg.min_near_distance)  # (F,)
        ok = near <= cfg.max_near_fraction
        if ok.any():
            i = int(np.argmax(ok))
            return _View(
                slot_angle=theta,
                c2w=c2w[i],
                angle=float(phi[i] % (2.0 * math.pi)),
                radius=float(np.linalg.norm(p[i, :2] - centre)),
                yaw_offset_deg=float(yaw_off),
                yaw_jitter_deg=float(yaw_jit_deg),
                pitch_deg=float(pitch_deg),
                near_fraction=float(near[i]),
            )
    return "near"


def _auto_radius(fs: FreeSpace, centre: np.ndarray, z: float, cfg: CircleConfig, where: str) -> float:
    lo, hi = fs.bounds_min, fs.bounds_max
    r_max = max(centre[0] - lo[0], hi[0] - centre[0], centre[1] - lo[1], hi[1] - centre[1])
    radii = np.arange(r_max, cfg.min_radius - 1e-9, -cfg.radius_step)
    if radii.size == 0:
        radii = np.array([cfg.min_radius])
    n = max(72, 2 * cfg.num_views)
    a = 2.0 * math.pi * np.arange(n) / n
    pts = np.stack(
        [centre[0] + radii[:, None] * np.cos(a), centre[1] + radii[:, None] * np.sin(a), np.full((radii.size, n), z)], -1
    )  # (R, n, 3)
    frac = fs.is_free(pts, cfg.min_clearance).reshape(radii.size, n).mean(axis=1)  # (R,)
    enough = frac >= cfg.min_free_fraction
    if enough.any():
        return float(radii[np.argmax(enough)])  # radii descend: the first is the largest
    if frac.max() <= 0.0:
        raise ValueError(
            f"{where}no free point on any circle of radius {cfg.min_radius:.2f}..{r_max:.2f} m around "
            f"({centre[0]:.2f}, {centre[1]:.2f}) at z = {z:.2f} m (min_clearance {cfg.min_clearance} m)"
        )
    return float(radii[np.argmax(frac)])


def circle_trajectory(
    scene, intr: Intrinsics = DEFAULT_INTRINSICS, cfg: CircleConfig = CircleConfig(), name: str | None = None
) -> Trajectory:
    """A circling-agent trajectory of exactly ``cfg.num_views`` valid views (rules in the module docstring).

    Args:
        scene: a :class:`~viewseg.scenes.types.Mesh`, :class:`~viewseg.render.types.RenderMesh`,
            :class:`~viewseg.scenes.types.ReplicaScene` (its semantic mesh) or a prebuilt :class:`FreeSpace`
            (which keeps its own ``max_bad_rays``).
        intr: the camera of the views (its field of view and aspect drive the near-surface check).
        cfg: placement rules.
        name: scene name for error messages (default: ``scene.name`` when it has one).
    Raises:
        ValueError: naming the scene and the reason, when fewer than ``num_views`` valid views exist.
    """
    name = name if name is not None else str(getattr(scene, "name", "") or "")
    where = f"scene {name!r}: " if name else ""
    fs = scene if isinstance(scene, FreeSpace) else FreeSpace.from_mesh(scene, max_bad_rays=cfg.max_bad_rays)
    floor = fs.floor_height()
    z = floor + cfg.height
    centre = fs.center(z, cfg.min_clearance)
    if centre is None:
        raise ValueError(
            f"{where}no free point at camera height {cfg.height} m above the floor (z = {z:.2f} m) anywhere in the "
            f"bounding box (needs clearance >= {cfg.min_clearance} m and to be inside the room; mesh z range "
            f"{fs.bounds_min[2]:.2f}..{fs.bounds_max[2]:.2f} m)"
        )
    radius = float(cfg.radius) if cfg.radius is not None else _auto_radius(fs, centre, z, cfg, where)

    N = cfg.num_views
    small_w = cfg.near_check_width
    intr_small = intr.resized(small_w, max(1, round(small_w * intr.height / intr.width)))
    spacing0 = 2.0 * math.pi / N
    n_slots = N * 2**MAX_EXTRA_LEVELS  # every slot of every level, for the jitter draws
    rng = np.random.default_rng(cfg.seed)
    yaw_jit = rng.uniform(-cfg.yaw_jitter_deg, cfg.yaw_jitter_deg, n_slots) if cfg.yaw_jitter_deg else np.zeros(n_slots)
    pitch_jit = (
        rng.uniform(-cfg.pitch_jitter_deg, cfg.pitch_jitter_deg, n_slots) if cfg.pitch_jitter_deg else np.zeros(n_slots)
    )
    views: list[_View] = []
    failed: list[float] = []  # slot angles without a valid view
    n_not_free = n_near = n_tried = 0
    for level in range(MAX_EXTRA_LEVELS + 1):
        # slot k of this level sits at angle k * sp; its jitter index is its position on the finest lattice
        sp = spacing0 / 2**level
        ks = list(range(N)) if level == 0 else [k for k in range(N * 2**level) if k % 2 == 1]
        if level > 0:  # fill the gaps first: extra slots nearest to a failed slot come first
            gap = [min(_circular_distance(k * sp, a) for a in failed) for k in ks]
            ks = [k for _, k in sorted(zip(gap, ks))]
        for k in ks:
            if len(views) == N:
                break
            j = k * 2 ** (MAX_EXTRA_LEVELS - level)
            n_tried += 1
            v = _solve_slot(fs, intr_small, cfg, centre, z, radius, k * sp, sp, yaw_jit[j], pitch_jit[j])
            if isinstance(v, _View):
                views.append(v)
            else:
                failed.append(k * sp)
                n_not_free += v == "not free"
                n_near += v == "near"
        if len(views) == N:
            break

    if len(views) < N:
        raise ValueError(
            f"{where}found only {len(views)} of {N} valid views on the circle of radius {radius:.2f} m around "
            f"({centre[0]:.2f}, {centre[1]:.2f}) at z = {z:.2f} m after trying {n_tried} slots: {n_not_free} slots "
            f"had no free position (clearance >= {cfg.min_clearance} m, inside the room), {n_near} had only views "
            f"with more than {cfg.max_near_fraction:.0%} of pixels closer than {cfg.min_near_distance} m"
        )
    views.sort(key=lambda v: v.angle)  # counter-clockwise from +x
    return Trajectory(
        c2w_opencv=np.stack([v.c2w for v in views]),
        center=np.array([centre[0], centre[1], z]),
        radius=radius,
        height=float(cfg.height),
        floor_z=floor,
        look=cfg.look,
        angles=np.array([v.angle for v in views]),
        radii=np.array([v.radius for v in views]),
        yaw_offsets_deg=np.array([v.yaw_offset_deg for v in views]),
        yaw_jitter_deg=np.array([v.yaw_jitter_deg for v in views]),
        pitch_deg=np.array([v.pitch_deg for v in views]),
        near_fraction=np.array([v.near_fraction for v in views]),
        scene_name=name,
    )
