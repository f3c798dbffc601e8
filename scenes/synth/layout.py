"""Placing objects in a room without collisions.

An object's placement is its object frame (:mod:`.assembly`) moved to ``position`` (bottom-centre, world metres)
and turned by ``yaw`` about +Z. Collisions are tested on oriented boxes (yaw only): two boxes collide when they
overlap by more than :data:`TOLERANCE` along Z *and* along every separating axis of their footprints, so objects
may touch (a lamp standing on a nightstand, a cabinet against a wall) but never interpenetrate. Keep-out boxes
keep door swings, windows and the camera zone at the room centre free.

Mounts:
    ``shell``   floor, ceiling, walls, doors, windows (geometry already in world coordinates)
    ``floor``   stands on the floor             ``wall``   hangs on a wall            ``ceiling``  hangs from it
    ``on``      stands on (or hangs from) its ``parent``  ``cover``  a rug or mat lying on the floor
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .assembly import Assembly, Surface
from .fixtures import FIXTURES
from .furniture import FURNITURE, Kind
from .objects import OBJECTS
from .primitives import rotz
from .room import REVEAL, Opening, RoomSpec

#: Allowed overlap (m) before two boxes count as interpenetrating.
TOLERANCE = 1e-3

#: Every buildable kind.
CATALOG: dict[str, Kind] = {**FURNITURE, **FIXTURES, **OBJECTS}


@dataclass(frozen=True)
class OBB:
    """Oriented box: ``center`` (3,) world metres, ``half`` (3,) half-extents in the box frame, ``yaw`` radians."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]
    yaw: float

    def corners2d(self) -> np.ndarray:
        """(4, 2) footprint corners."""
        r = rotz(self.yaw)[:2, :2]
        hx, hy = self.half[0], self.half[1]
        loc = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return loc @ r.T + np.asarray(self.center[:2])

    def contains2d(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(M,) whether points (M, 2) are inside the footprint shrunk by ``margin``."""
        r = rotz(self.yaw)[:2, :2]
        loc = (np.atleast_2d(xy) - np.asarray(self.center[:2])) @ r
        return (np.abs(loc[:, 0]) < self.half[0] - margin) & (np.abs(loc[:, 1]) < self.half[1] - margin)


def obb_overlap(a: OBB, b: OBB, tol: float = TOLERANCE) -> bool:
    """Whether ``a`` and ``b`` interpenetrate by more than ``tol`` metres (separating-axis test)."""
    top = min(a.center[2] + a.half[2], b.center[2] + b.half[2])
    if top - max(a.center[2] - a.half[2], b.center[2] - b.half[2]) <= tol:
        return False
    d = np.subtract(b.center[:2], a.center[:2])
    for box in (a, b):
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        for ax in (np.array([c, s]), np.array([-s, c])):
            if _radius(a, ax) + _radius(b, ax) - abs(float(d @ ax)) <= tol:
                return False
    return True


def _radius(box: OBB, axis: np.ndarray) -> float:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    return box.half[0] * abs(float(axis @ [c, s])) + box.half[1] * abs(float(axis @ [-s, c]))


@dataclass
class PlacedObject:
    """One object of a scene plan.

    Fields:
        kind:       catalog kind (or "floor", "wall", "ceiling", "door", "window" for the shell).
        class_name: Replica class name.
        assembly:   parts + surfaces, in the object frame (or in world coordinates when ``world`` is True).
        position:   (3,) world position of the object frame's origin (bottom-centre), metres.
        yaw:        rotation about +Z, radians.
        size:       (3,) box size in the object frame, metres.
        mount:      see the module docstring.
        parent:     index of the supporting object (``mount == "on"``), else None.
        world:      the assembly is already in world coordinates (shell); ``bbox_yaw`` orients its box.
        bbox_yaw:   yaw of the object's oriented box (= ``yaw`` unless ``world``).
        obb_world:  the oriented box of a ``world`` object (from its geometry), else None.
    """

    kind: str
    class_name: str
    assembly: Assembly
    position: tuple[float, float, float]
    yaw: float
    size: tuple[float, float, float]
    mount: str
    parent: int | None = None
    world: bool = False
    bbox_yaw: float = 0.0
    obb_world: OBB | None = None

    def obb(self) -> OBB:
        if self.obb_world is not None:
            return self.obb_world
        c = np.asarray(self.position) + np.array([0.0, 0.0, self.size[2] / 2])
        return OBB(tuple(float(v) for v in c), tuple(float(s) / 2 for s in self.size), self.yaw)

    def surface_frame(self, k: int) -> tuple[np.ndarray, float, Surface]:
        """World centre (3,) and yaw of surface ``k``, and the surface."""
        s = self.assembly.surfaces[k]
        c = rotz(self.yaw) @ np.asarray(s.center) + np.asarray(self.position)
        return c, self.yaw, s


@dataclass
class Layout:
    """Objects placed so far, plus the keep-out zones, with placement helpers.

    All randomness comes from ``rng``; each placed object gets its own generator drawn from it, so the result
    is a pure function of the generator's seed.
    """

    room: RoomSpec
    rng: np.random.Generator
    objects: list[PlacedObject] = field(default_factory=list)
    keepouts: list[OBB] = field(default_factory=list)

    # ---------------------------------------------------------------- bookkeeping

    def add(self, obj: PlacedObject) -> int:
        self.objects.append(obj)
        return len(self.objects) - 1

    def ancestors(self, i: int | None) -> set[int]:
        out = set()
        while i is not None:
            out.add(i)
            i = self.objects[i].parent
        return out

    def collides(self, box: OBB, ignore: set[int], cover: bool = False, keepouts: bool = True) -> bool:
        """Whether ``box`` would interpenetrate a placed object (other than ``ignore``) or a keep-out zone."""
        for j, o in enumerate(self.objects):
            if j in ignore or (o.mount == "shell" and o.obb_world is None):  # floor, ceiling, walls
                continue
            if (o.mount == "cover") != cover:
                continue
            if obb_overlap(box, o.obb()):
                return True
        if keepouts and not cover:
            return any(obb_overlap(box, k) for k in self.keepouts)
        return False

    def inside(self, box: OBB) -> bool:
        """Whether the footprint of ``box`` lies inside the room (touching walls is fine)."""
        c = box.corners2d()
        pts = np.concatenate([c, (c + np.roll(c, -1, axis=0)) / 2])
        if not self.room.contains(pts).all():
            return False
        return not any(box.contains2d(np.array([r]), margin=1e-6)[0] for r in self.room.reflex_corners)

    def sample_size(self, kind: str) -> tuple[float, float, float]:
        """A size (x, y, z) metres drawn uniformly from the kind's range."""
        return tuple(float(self.rng.uniform(lo, hi)) for lo, hi in CATALOG[kind].size)  # type: ignore[return-value]

    # ---------------------------------------------------------------- placing

    def place(self, kind: str, size, candidates, mount: str, parent: int | None = None,
              keepouts: bool = True, inside: bool = True, builder=None) -> int | None:
        """Place ``kind`` at the first free candidate ``(position (3,), yaw)``; returns its index or None.

        A candidate is free when the object's box lies inside the room (footprint, and below the ceiling) and
        interpenetrates nothing but its own ancestors. ``builder`` replaces the catalog's builder (e.g. to give
        a row of kitchen cabinets one style).
        """
        size = tuple(float(s) for s in size)
        ignore = self.ancestors(parent)
        for pos, yaw in candidates:
            obj = PlacedObject(kind, CATALOG[kind].class_name, Assembly([]), tuple(float(v) for v in pos), float(yaw),
                               size, mount, parent)
            box = obj.obb()
            if box.center[2] + box.half[2] > self.room.height + 1e-6 or box.center[2] - box.half[2] < -1e-6:
                continue
            if inside and not self.inside(box):
                continue
            if self.collides(box, ignore, cover=mount == "cover", keepouts=keepouts):
                continue
            build = builder or CATALOG[kind].build
            obj.assembly = build(size, np.random.default_rng(int(self.rng.integers(1 << 62))))
            return self.add(obj)
        return None

    def _wall_candidates(self, size, walls, tries, gap, z, u=None):
        """``tries`` poses with the object's back ``gap`` m off a wall (``u(wall)`` picks the spot, else random)."""
        ws = self.room.walls
        walls = list(range(len(ws))) if walls is None else list(walls)
        walls = [w for w in walls if ws[w].length > size[0] + 0.02]
        if not walls:
            return
        lengths = np.array([ws[w].length for w in walls])
        for _ in range(tries):
            wi = walls[int(self.rng.choice(len(walls), p=lengths / lengths.sum()))]
            w = ws[wi]
            lo, hi = size[0] / 2 + 0.005, w.length - size[0] / 2 - 0.005
            uu = float(self.rng.uniform(lo, hi)) if u is None else float(np.clip(u(w), lo, hi))
            p = w.point(uu) + w.normal * (size[1] / 2 + gap)
            yield (p[0], p[1], z), w.yaw

    def against_wall(self, kind: str, size=None, walls=None, tries: int = 40, gap: float = 0.005,
                     mount: str = "floor", z: float = 0.0, corner: bool = False) -> int | None:
        """Back against a wall (random wall, weighted by length; ``corner``: pushed into a wall end)."""
        size = size or self.sample_size(kind)
        u = (lambda w: 0.0 if self.rng.random() < 0.5 else 1e9) if corner else None  # clipped to the wall's ends
        return self.place(kind, size, self._wall_candidates(size, walls, tries, gap, z, u), mount)

    def on_wall(self, kind: str, z_range: tuple[float, float], size=None, walls=None, tries: int = 40,
                u=None) -> int | None:
        """Hung on a wall with its bottom at a height drawn from ``z_range`` (metres)."""
        size = size or self.sample_size(kind)

        def cands():
            for (x, y, _), yaw in self._wall_candidates(size, walls, tries, 0.0, 0.0, u):
                yield (x, y, float(self.rng.uniform(*z_range))), yaw
        return self.place(kind, size, cands(), "wall")

    def on_ceiling(self, kind: str, xy, size=None) -> int | None:
        """Hanging from the ceiling above ``xy`` (its top touches the ceiling)."""
        size = size or self.sample_size(kind)
        return self.place(kind, size, [((xy[0], xy[1], self.room.height - size[2]), 0.0)], "ceiling")

    def relative(self, anchor: int, kind: str, offsets, size=None, mount: str = "floor", yaw: float = 0.0,
                 keepouts: bool = True) -> int | None:
        """At ``(dx, dy)`` offsets (tried in order) in ``anchor``'s frame, turned ``yaw`` relative to it."""
        size = size or self.sample_size(kind)
        a = self.objects[anchor]
        r = rotz(a.yaw)

        def cands():
            for dx, dy in offsets:
                p = r @ np.array([dx, dy, 0.0]) + np.asarray(a.position)
                yield (p[0], p[1], 0.0 if mount in ("floor", "cover") else p[2]), a.yaw + yaw
        return self.place(kind, size, cands(), mount, keepouts=keepouts)

    def free(self, kind: str, xy_candidates, yaw: float = 0.0, size=None, mount: str = "floor") -> int | None:
        """Standing at the first free point of ``xy_candidates`` (away from walls), turned ``yaw``."""
        size = size or self.sample_size(kind)
        return self.place(kind, size, [((x, y, 0.0), yaw) for x, y in xy_candidates], mount)

    def on_surface(self, parent: int, kind: str, surface: int = 0, size=None, tries: int = 25, at=None,
                   yaw_jitter: float = 0.3, quarter_turns: bool = False) -> int | None:
        """Standing on ``surface`` of ``parent``: random spot (or ``at`` = (u, v) in [-1, 1]^2 of the free range)."""
        p = self.objects[parent]
        if surface >= len(p.assembly.surfaces):
            return None
        size = size or self.sample_size(kind)
        c, yaw0, s = p.surface_frame(surface)
        if size[2] > s.clearance:
            return None
        r = rotz(yaw0)[:2, :2]

        def cands():
            for k in range(tries if at is None else 1):
                yaw = yaw0 + (float(self.rng.uniform(-yaw_jitter, yaw_jitter)) if yaw_jitter else 0.0)
                if quarter_turns:
                    yaw += math.pi / 2 * int(self.rng.integers(4))
                ext = np.abs(rotz(yaw - yaw0)[:2, :2]) @ np.asarray(size[:2])
                room = (np.asarray(s.size) - ext) / 2
                if (room < 0).any():
                    continue
                uv = self.rng.uniform(-1, 1, 2) if at is None else np.asarray(at, float)
                xy = c[:2] + r @ (uv * room)
                yield (xy[0], xy[1], c[2]), yaw
        return self.place(kind, size, cands(), "on", parent=parent, inside=False)

    def attach(self, parent: int, kind: str, local, size=None, yaw: float = 0.0, keepouts: bool = False) -> int | None:
        """Put ``kind`` at ``local`` (3,) in ``parent``'s frame (bottom-centre), turned ``yaw`` relative to it."""
        p = self.objects[parent]
        size = size or self.sample_size(kind)
        pos = rotz(p.yaw) @ np.asarray(local, float) + np.asarray(p.position)
        return self.place(kind, size, [(tuple(pos), p.yaw + yaw)], "on", parent=parent, keepouts=keepouts,
                          inside=False)

    # ---------------------------------------------------------------- keep-outs

    def opening_keepout(self, o: Opening) -> OBB:
        """The space in front of a door (its swing) or a window (sill to head, 35 cm deep)."""
        w = self.room.walls[o.wall]
        depth = 1.0 if o.kind == "door" else 0.35
        z0, z1 = (0.0, o.z1 + 0.1) if o.kind == "door" else (o.z0 - 0.02, o.z1 + 0.05)
        um = (o.u0 + o.u1) / 2
        xy = w.point(um) + w.normal * depth / 2
        half = ((o.u1 - o.u0) / 2 + 0.08, depth / 2, (z1 - z0) / 2)
        return OBB((float(xy[0]), float(xy[1]), (z0 + z1) / 2), half, w.yaw)


def opening_box(room: RoomSpec, o: Opening) -> OBB:
    """Oriented box of a door (reveal + casing) or window (reveal + sill board)."""
    w = room.walls[o.wall]
    extra = 0.07 if o.kind == "door" else 0.04
    front = 0.015 if o.kind == "door" else 0.06
    z0, z1 = (0.0, o.z1 + 0.07) if o.kind == "door" else (o.z0 - 0.03, o.z1)
    xy = w.point((o.u0 + o.u1) / 2) + w.normal * (front - REVEAL) / 2
    return OBB((float(xy[0]), float(xy[1]), (z0 + z1) / 2), ((o.u1 - o.u0) / 2 + extra, (front + REVEAL) / 2,
                                                            (z1 - z0) / 2), w.yaw)
