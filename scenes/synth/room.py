"""Room shells: rectangular or L-shaped footprints, walls with door and window openings, floor and ceiling.

World frame: Replica's Z-up, metres, floor at z = 0, the footprint's bounding box centred on the origin.
The footprint is a counter-clockwise rectilinear polygon; wall ``i`` runs from corner ``i`` to corner ``i + 1``
with the room on its left, so its inward normal is the direction turned +90 degrees.

The shell is closed: walls span floor to ceiling along the whole polygon, every opening is lined with a reveal
(jambs, sill, head; part of the wall) that ends in the door leaf or the window pane, so every ray from inside the
room hits something. Shell normals point into the room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import materials as mt
from .assembly import Assembly, Part
from .primitives import Box, Patch
from .texture import Material

#: Depth of the door/window reveals (the apparent wall thickness), metres.
REVEAL = 0.12


@dataclass(frozen=True)
class Wall:
    """One straight wall: from ``p0`` to ``p1`` (2,) in the XY plane, room on the left."""

    p0: tuple[float, float]
    p1: tuple[float, float]

    @property
    def length(self) -> float:
        return float(math.hypot(self.p1[0] - self.p0[0], self.p1[1] - self.p0[1]))

    @property
    def direction(self) -> np.ndarray:
        """(2,) unit vector from p0 to p1."""
        d = np.subtract(self.p1, self.p0)
        return d / np.linalg.norm(d)

    @property
    def normal(self) -> np.ndarray:
        """(2,) unit normal pointing into the room."""
        d = self.direction
        return np.array([-d[1], d[0]])

    @property
    def yaw(self) -> float:
        """Yaw of an object standing against this wall, facing into the room (its +Y = the wall normal)."""
        n = self.normal
        return float(math.atan2(-n[0], n[1]))

    def point(self, u: float) -> np.ndarray:
        """(2,) point ``u`` metres along the wall from p0 (exactly p0 / p1 at the ends)."""
        t = u / self.length
        return np.asarray(self.p0, float) * (1 - t) + np.asarray(self.p1, float) * t


@dataclass(frozen=True)
class Opening:
    """A door or window cut into wall ``wall``: along-wall span ``[u0, u1]``, height span ``[z0, z1]`` (metres)."""

    kind: str  # "door" or "window"
    wall: int
    u0: float
    u1: float
    z0: float
    z1: float


@dataclass(frozen=True)
class RoomSpec:
    """A room's shell.

    Fields:
        room_type: e.g. "bedroom".
        polygon:   ((x, y), ...) counter-clockwise footprint corners, metres.
        rects:     ((x0, y0, x1, y1), ...) disjoint axis-aligned rectangles whose union is the footprint.
        height:    floor-to-ceiling height, metres.
        openings:  doors and windows.
    """

    room_type: str
    polygon: tuple[tuple[float, float], ...]
    rects: tuple[tuple[float, float, float, float], ...]
    height: float
    openings: tuple[Opening, ...]

    @property
    def walls(self) -> list[Wall]:
        n = len(self.polygon)
        return [Wall(self.polygon[i], self.polygon[(i + 1) % n]) for i in range(n)]

    @property
    def extent(self) -> tuple[float, float]:
        """(x, y) size of the footprint's bounding box, metres."""
        p = np.asarray(self.polygon)
        return float(p[:, 0].max() - p[:, 0].min()), float(p[:, 1].max() - p[:, 1].min())

    @property
    def reflex_corners(self) -> list[tuple[float, float]]:
        """Corners where the footprint turns clockwise (the inner corner of an L)."""
        p = np.asarray(self.polygon)
        out = []
        for i in range(len(p)):
            a, b, c = p[i - 1], p[i], p[(i + 1) % len(p)]
            cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
            if cross < 0:
                out.append((float(b[0]), float(b[1])))
        return out

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(M,) whether points (M, 2) are inside the footprint, at least ``margin`` m from its outer edges."""
        xy = np.atleast_2d(xy)
        ok = np.zeros(len(xy), bool)
        for x0, y0, x1, y1 in self.rects:
            ok |= (xy[:, 0] >= x0 - 1e-9) & (xy[:, 0] <= x1 + 1e-9) & (xy[:, 1] >= y0 - 1e-9) & (xy[:, 1] <= y1 + 1e-9)
        if margin > 0:
            for w in self.walls:
                rel = xy - np.asarray(w.p0)
                u = rel @ w.direction
                dist = rel @ w.normal
                ok &= ~((u > -margin) & (u < w.length + margin) & (dist > -1e-9) & (dist < margin - 1e-9))
        return ok


def sample_room(rng: np.random.Generator, room_type: str, size_range: tuple[float, float],
                l_shape_chance: float) -> RoomSpec:
    """Footprint, height and openings for one room.

    Args:
        size_range: (lo, hi) metres for each side of the bounding box (within 3..9).
        l_shape_chance: probability of an L-shaped footprint (only when both sides are >= 4.5 m).
    """
    lo, hi = size_range
    sx, sy = (float(round(v, 2)) for v in rng.uniform(lo, hi, 2))
    height = float(round(rng.uniform(2.4, 3.2), 2))
    x0, y0, x1, y1 = -sx / 2, -sy / 2, sx / 2, sy / 2
    if min(sx, sy) >= 4.5 and rng.random() < l_shape_chance:
        cw = float(round(rng.uniform(0.3, 0.45) * sx, 2))
        cd = float(round(rng.uniform(0.3, 0.45) * sy, 2))
        corner = int(rng.integers(4))
        # notch the (x1, y1) corner, then rotate the notch to the chosen corner by mirroring
        poly = [(x0, y0), (x1, y0), (x1, y1 - cd), (x1 - cw, y1 - cd), (x1 - cw, y1), (x0, y1)]
        rects = [(x0, y0, x1, y1 - cd), (x0, y1 - cd, x1 - cw, y1)]
        mx, my = corner in (1, 2), corner in (2, 3)
        poly = [((-x if mx else x), (-y if my else y)) for x, y in poly]
        rects = [(min(-a, -c) if mx else a, min(-b, -d) if my else b, max(-a, -c) if mx else c,
                  max(-b, -d) if my else d) for a, b, c, d in rects]
        if mx != my:  # a single mirror reverses the winding; restore counter-clockwise
            poly = poly[::-1]
        polygon = tuple((float(x), float(y)) for x, y in poly)
        # start at the lowest-left corner so the wall order is canonical
        k = min(range(len(polygon)), key=lambda i: (polygon[i][1], polygon[i][0]))
        polygon = polygon[k:] + polygon[:k]
    else:
        polygon = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        rects = [(x0, y0, x1, y1)]
    room = RoomSpec(room_type, polygon, tuple(tuple(float(v) for v in r) for r in rects), height, ())
    return _with_openings(room, rng)


def _with_openings(room: RoomSpec, rng: np.random.Generator) -> RoomSpec:
    walls = room.walls
    order = sorted(range(len(walls)), key=lambda i: -walls[i].length)
    openings: list[Opening] = []
    # one door, on a wall long enough
    door_w = float(round(rng.uniform(0.8, 0.95), 2))
    door_h = float(round(min(rng.uniform(2.0, 2.15), room.height - 0.2), 2))
    cands = [i for i in range(len(walls)) if walls[i].length >= door_w + 0.6]
    dw = int(cands[int(rng.integers(len(cands)))])
    L = walls[dw].length
    u0 = float(round(rng.uniform(0.15, L - door_w - 0.15), 2)) if rng.random() < 0.6 else \
        float(round(rng.choice([0.15, L - door_w - 0.15]), 2))
    openings.append(Opening("door", dw, u0, u0 + door_w, 0.0, door_h))
    # windows
    bathroom = room.room_type == "bathroom"
    n_win = int(rng.integers(0, 2)) if bathroom else int(rng.integers(1, 3 if room.room_type != "living_room" else 4))
    win_walls = [i for i in order[: max(2, len(order) - 1)] if walls[i].length >= (1.4 if bathroom else 1.8)]
    for _ in range(n_win if win_walls else 0):
        for _try in range(10):
            wi = int(rng.choice(win_walls))
            L = walls[wi].length
            ww = float(round(rng.uniform(0.5, 0.8) if bathroom else rng.uniform(0.8, min(2.2, L - 0.8)), 2))
            if ww > L - 0.8:
                continue
            sill = float(round(rng.uniform(1.4, 1.6) if bathroom else rng.uniform(0.6, 1.0), 2))
            tall = rng.uniform(0.5, 0.7) if bathroom else rng.uniform(1.1, 1.6)
            top = float(round(min(room.height - 0.25, sill + tall), 2))
            a = float(round(rng.uniform(0.4, L - ww - 0.4), 2))
            clash = any(o.wall == wi and a < o.u1 + 0.4 and a + ww > o.u0 - 0.4 for o in openings)
            if not clash and top - sill > 0.4:
                openings.append(Opening("window", wi, a, a + ww, sill, top))
                break
    return RoomSpec(room.room_type, room.polygon, room.rects, room.height, tuple(openings))


# ------------------------------------------------------------------------------------------------ shell geometry


def _wall_point(w: Wall, u: float, z: float, depth: float = 0.0) -> tuple[float, float, float]:
    """3-D point ``u`` along wall ``w`` at height ``z``, ``depth`` m behind its face (outside the room)."""
    p = w.point(u) - w.normal * depth
    return (float(p[0]), float(p[1]), float(z))


def _wall_patch(w: Wall, ua: float, ub: float, za: float, zb: float) -> Patch:
    """The wall face over ``[ua, ub] x [za, zb]``, normal into the room."""
    # u axis = up, v axis = along the wall: up x along = inward normal
    return Patch((_wall_point(w, ua, za), _wall_point(w, ua, zb), _wall_point(w, ub, zb), _wall_point(w, ub, za)))


def wall_assembly(room: RoomSpec, index: int, material: Material) -> Assembly:
    """Wall ``index`` with holes for its openings and the openings' reveals (in world coordinates)."""
    w = room.walls[index]
    ops = [o for o in room.openings if o.wall == index]
    us = sorted({0.0, w.length, *[o.u0 for o in ops], *[o.u1 for o in ops]})
    zs = sorted({0.0, room.height, *[o.z0 for o in ops], *[o.z1 for o in ops]})
    parts = []
    for ua, ub in zip(us[:-1], us[1:]):
        for za, zb in zip(zs[:-1], zs[1:]):
            um, zm = (ua + ub) / 2, (za + zb) / 2
            if any(o.u0 < um < o.u1 and o.z0 < zm < o.z1 for o in ops):
                continue
            parts.append(Part(_wall_patch(w, ua, ub, za, zb), material))
    d = REVEAL
    for o in ops:
        P = lambda u, z, dd: _wall_point(w, u, z, dd)  # noqa: E731
        dir3, up = np.array([*w.direction, 0.0]), np.array([0.0, 0.0, 1.0])
        reveal = [  # (corners, normal facing the opening's centre)
            ((P(o.u0, o.z0, 0), P(o.u0, o.z0, d), P(o.u0, o.z1, d), P(o.u0, o.z1, 0)), dir3),  # left jamb
            ((P(o.u1, o.z0, 0), P(o.u1, o.z1, 0), P(o.u1, o.z1, d), P(o.u1, o.z0, d)), -dir3),  # right jamb
            ((P(o.u0, o.z1, 0), P(o.u0, o.z1, d), P(o.u1, o.z1, d), P(o.u1, o.z1, 0)), -up),  # head
            ((P(o.u0, o.z0, 0), P(o.u1, o.z0, 0), P(o.u1, o.z0, d), P(o.u0, o.z0, d)), up),  # sill / threshold
        ]
        for corners, want in reveal:
            parts.append(Part(Patch(_fix_normal(corners, want)), material))
    return Assembly(parts)


def _fix_normal(corners, want: np.ndarray):
    """Reorder a patch's corners so its normal points along ``want``."""
    c = np.asarray(corners, float)
    n = np.cross(c[1] - c[0], c[3] - c[0])
    return corners if n @ want > 0 else (corners[0], corners[3], corners[2], corners[1])


def opening_assembly(room: RoomSpec, o: Opening, rng: np.random.Generator) -> Assembly:
    """Door leaf (+ handle and casing) or window pane (+ sill board) filling opening ``o``; world coordinates."""
    w = room.walls[o.wall]
    d = REVEAL
    P = lambda u, z, dd: _wall_point(w, u, z, dd)  # noqa: E731
    n3 = np.array([*w.normal, 0.0])
    leaf = _fix_normal((P(o.u0, o.z0, d), P(o.u1, o.z0, d), P(o.u1, o.z1, d), P(o.u0, o.z1, d)), n3)
    yaw = w.yaw
    if o.kind == "door":
        parts = [Part(Patch(leaf), mt.door_leaf(rng))]
        metal = mt.metal(rng, str(rng.choice(["metal", "brass", "metal_dark"])))
        hu = o.u1 - 0.08 if rng.random() < 0.5 else o.u0 + 0.08
        hc = np.array(_wall_point(w, hu, 1.0, d - 0.03))
        parts.append(_world_box(metal, hc, (0.02, 0.06, 0.02), yaw))
        hc2 = hc + n3 * 0.02 + np.array([*w.direction, 0.0]) * (0.05 if hu < (o.u0 + o.u1) / 2 else -0.05)
        parts.append(_world_box(metal, hc2, (0.12, 0.015, 0.02), yaw))
        casing = mt.painted(rng, "furniture_paint") if rng.random() < 0.6 else mt.wood(rng)
        cw, ct = 0.07, 0.015
        for u_a, u_b, z_a, z_b in ((o.u0 - cw, o.u0, 0.0, o.z1 + cw), (o.u1, o.u1 + cw, 0.0, o.z1 + cw),
                                   (o.u0, o.u1, o.z1, o.z1 + cw)):
            c = (np.array(_wall_point(w, u_a, z_a, -ct / 2)) + np.array(_wall_point(w, u_b, z_b, -ct / 2))) / 2
            parts.append(_world_box(casing, c, (u_b - u_a, ct, z_b - z_a), yaw))
        return Assembly(parts)
    parts = [Part(Patch(leaf), mt.outside_view(rng))]
    sill = mt.painted(rng, "furniture_paint") if rng.random() < 0.7 else mt.stone(rng)
    c = (np.array(_wall_point(w, o.u0 - 0.04, o.z0 - 0.03, -0.03)) +
         np.array(_wall_point(w, o.u1 + 0.04, o.z0, -0.03))) / 2
    parts.append(_world_box(sill, c, (o.u1 - o.u0 + 0.08, 0.06, 0.03), yaw))
    return Assembly(parts)


def _world_box(mat: Material, center: np.ndarray, size, yaw: float) -> Part:
    return Part(Box(tuple(float(s) for s in size), tuple(float(c) for c in center), yaw), mat)


def floor_assembly(room: RoomSpec, material: Material) -> Assembly:
    return Assembly([Part(Patch(((x0, y0, 0.0), (x1, y0, 0.0), (x1, y1, 0.0), (x0, y1, 0.0))), material)
                     for x0, y0, x1, y1 in room.rects])


def ceiling_assembly(room: RoomSpec, material: Material) -> Assembly:
    h = room.height
    return Assembly([Part(Patch(((x0, y0, h), (x0, y1, h), (x1, y1, h), (x1, y0, h))), material)
                     for x0, y0, x1, y1 in room.rects])


def wall_frame(room: RoomSpec, index: int) -> tuple[np.ndarray, float]:
    """(3,) world position of wall ``index``'s bottom-centre and its yaw (for its bounding box)."""
    w = room.walls[index]
    mid = w.point(w.length / 2)
    return np.array([mid[0], mid[1], 0.0]), w.yaw
