"""Shared furnishing steps and helpers used by every room program (:mod:`.programs`).

- :func:`furnish_windows` (first): curtains or blinds, then the door/window keep-outs;
- :func:`decorate`: the things that belong on a piece (books on a shelf, a lamp on a side table...);
- :func:`furnish_extras`: more furniture of the room's kind wherever wall space is left;
- :func:`furnish_fixtures` (last): light switch by the door, sockets, a vent;
- small helpers to find walls, fill surfaces, hang pictures, seat a table.

All of them place through a :class:`~.layout.Layout` and quietly skip what does not fit.
"""

from __future__ import annotations

import math

import numpy as np

from .layout import Layout


def door_wall(lay: Layout) -> int:
    return next(o.wall for o in lay.room.openings if o.kind == "door")


def walls_by_length(lay: Layout, exclude=()) -> list[int]:
    ws = lay.room.walls
    return [i for i in sorted(range(len(ws)), key=lambda i: -ws[i].length) if i not in exclude]


def opposite_walls(lay: Layout, yaw: float) -> list[int]:
    return [i for i, w in enumerate(lay.room.walls) if abs(math.cos(w.yaw - yaw - math.pi) - 1) < 1e-6]


def wall_of(lay: Layout, idx: int) -> int:
    """The wall object ``idx`` stands against (its back is closest to)."""
    o = lay.objects[idx]
    best, bd = 0, 1e9
    for i, w in enumerate(lay.room.walls):
        if abs(math.cos(w.yaw - o.yaw) - 1) > 1e-6:
            continue
        rel = np.asarray(o.position[:2]) - np.asarray(w.p0)
        d = abs(float(rel @ w.normal) - o.size[1] / 2)
        if d < bd:
            best, bd = i, d
    return best


def u_on_wall(lay: Layout, idx: int, wall: int) -> float:
    w = lay.room.walls[wall]
    return float((np.asarray(lay.objects[idx].position[:2]) - np.asarray(w.p0)) @ w.direction)


def fill(lay: Layout, parent: int, kinds: list[str], n: int, surface: int = 0, **kw) -> None:
    """Try to put ``n`` objects of random ``kinds`` on ``parent``'s surface."""
    for _ in range(n):
        lay.on_surface(parent, str(lay.rng.choice(kinds)), surface, **kw)


def books(lay: Layout, shelf: int, surface: int) -> None:
    """Rows of upright books along one shelf board, with gaps, a lying stack or a box now and then."""
    o = lay.objects[shelf]
    s = o.assembly.surfaces[surface]
    x = -s.size[0] / 2 + 0.01
    end = s.size[0] / 2 - 0.01
    style = lay.rng.random()
    while x < end - 0.05:
        if lay.rng.random() < 0.12:
            x += float(lay.rng.uniform(0.05, 0.25))
            continue
        if lay.rng.random() < 0.08:
            k = str(lay.rng.choice(["box", "basket", "vase", "sculpture"]))
            size = lay.sample_size(k)
            size = (min(size[0], end - x), min(size[1], s.size[1] - 0.02), min(size[2], s.clearance - 0.01))
            if size[0] > 0.08:
                lay.attach(shelf, k, (s.center[0] + x + size[0] / 2, s.center[1], s.center[2]), size)
            x += size[0] + 0.02
            continue
        size = lay.sample_size("book")
        h = min(size[2], s.clearance - 0.01) if style > 0.3 else min(s.clearance - 0.01, size[2] * 0.9 + 0.03)
        size = (size[0], min(size[1], s.size[1] - 0.01), h)
        if x + size[0] > end or h < 0.12:
            break
        ydepth = s.center[1] + (s.size[1] - size[1]) / 2 * (0.9 if style > 0.5 else -0.2)
        lay.attach(shelf, "book", (s.center[0] + x + size[0] / 2, ydepth, s.center[2]), size)
        x += size[0] + 0.0005


def shelf_unit(lay: Layout, walls=None) -> int | None:
    i = lay.against_wall("bookcase", walls=walls)
    decorate(lay, i)
    return i


def chairs_around(lay: Layout, table: int, kind: str = "chair") -> list[int]:
    t = lay.objects[table]
    w, d = t.size[0], t.size[1]
    cs = lay.sample_size(kind)
    out = []
    n = max(1, int((w - 0.1) // 0.65))
    for side, yaw in ((1, math.pi), (-1, 0.0)):
        for k in range(n):
            x = -w / 2 + w * (k + 0.5) / n
            i = lay.relative(table, kind, [(x, side * (d / 2 + cs[1] / 2 + 0.04))], size=cs, yaw=yaw)
            if i is not None:
                out.append(i)
    if w > 1.3:
        for side, yaw in ((1, math.pi / 2), (-1, -math.pi / 2)):
            i = lay.relative(table, kind, [(side * (w / 2 + cs[1] / 2 + 0.04), 0.0)], size=cs, yaw=yaw)
            if i is not None:
                out.append(i)
    return out


def pictures(lay: Layout, n: int, over: list[int] = ()) -> None:
    for idx in over:
        o = lay.objects[idx]
        wall = wall_of(lay, idx)
        u = u_on_wall(lay, idx, wall)
        lo = o.size[2] + 0.15
        lay.on_wall("picture", (lo, max(lo, min(o.size[2] + 0.45, lay.room.height - 1.0))), walls=[wall],
                    u=lambda w, u=u: u + float(lay.rng.uniform(-0.2, 0.2)), tries=8)
    for _ in range(n):
        lay.on_wall("picture", (1.2, min(1.6, lay.room.height - 1.0)))


def decorate(lay: Layout, idx: int | None) -> None:
    """Put the things that belong on a freshly placed piece (books on shelves, a lamp on a side table...)."""
    if idx is None:
        return
    kind = lay.objects[idx].kind
    if kind == "bookcase":
        for k, s in enumerate(lay.objects[idx].assembly.surfaces):
            if s.clearance < 0.45:
                books(lay, idx, k)
            else:
                fill(lay, idx, ["vase", "box", "basket", "sculpture", "table_plant", "book_lying"], 2, k,
                      yaw_jitter=0.4)
    elif kind in ("dresser", "sideboard", "filing_cabinet", "tv_stand"):
        fill(lay, idx, ["vase", "box", "basket", "table_plant", "book_lying", "sculpture", "candle", "bowl",
                         "table_lamp"], int(lay.rng.integers(1, 4)))
    elif kind in ("side_table", "nightstand"):
        lay.on_surface(idx, "table_lamp", at=(0.0, 0.0), yaw_jitter=0.0)
        fill(lay, idx, ["book_lying", "cup", "vase", "remote_control", "phone"], 1)
    elif kind == "plant_stand":
        lay.on_surface(idx, "table_plant", at=(0.0, 0.0))
    elif kind in ("desk", "coffee_table", "kitchen_table"):
        fill(lay, idx, ["book_lying", "cup", "vase", "bowl", "laptop", "table_plant"], int(lay.rng.integers(1, 4)))


#: Room type -> furniture that may be added wherever wall space is left.
EXTRAS: dict[str, list[str]] = {
    "bedroom": ["dresser", "bookcase", "armchair", "plant", "basket", "floor_lamp", "box", "side_table"],
    "living_room": ["bookcase", "sideboard", "armchair", "plant", "floor_lamp", "side_table", "plant_stand",
                    "dresser", "basket"],
    "office": ["bookcase", "filing_cabinet", "plant", "chair", "box", "sideboard", "plant_stand"],
    "kitchen": ["plant", "basket", "sideboard", "stool", "box"],
    "dining_room": ["sideboard", "bookcase", "plant", "armchair", "floor_lamp", "dresser", "plant_stand"],
    "bathroom": ["basket", "plant", "bin", "box"],
}


def furnish_extras(lay: Layout, per_metre: float = 0.3) -> None:
    """Try ``per_metre`` x perimeter more pieces from :data:`EXTRAS` against random walls."""
    kinds = EXTRAS[lay.room.room_type]
    perimeter = sum(w.length for w in lay.room.walls)
    for _ in range(int(perimeter * per_metre)):
        k = str(lay.rng.choice(kinds))
        decorate(lay, lay.against_wall(k, corner=lay.rng.random() < 0.3, gap=float(lay.rng.uniform(0.005, 0.05)),
                                       tries=15))


def furnish_windows(lay: Layout) -> None:
    """Curtains or blinds at the windows, then the door/window keep-outs (call first)."""
    rng, room = lay.rng, lay.room
    ws = room.walls
    for o in room.openings:
        if o.kind != "window":
            continue
        w = ws[o.wall]
        if rng.random() < (0.45 if room.room_type in ("bathroom", "kitchen", "office") else 0.75):
            size = lay.sample_size("curtain")
            size = (size[0], size[1], min(size[2], room.height - 0.08))
            for u in (o.u0 - size[0] / 2 + 0.08, o.u1 + size[0] / 2 - 0.08):
                p = w.point(u) + w.normal * (size[1] / 2 + 0.07)
                lay.place("curtain", size, [((p[0], p[1], 0.02), w.yaw)], "wall", keepouts=False)
        elif rng.random() < 0.8:
            size = (o.u1 - o.u0 + 0.1, lay.sample_size("blinds")[1],
                    (o.z1 - o.z0) * float(rng.uniform(0.3, 0.95)) + 0.05)
            p = w.point((o.u0 + o.u1) / 2) + w.normal * (size[1] / 2 + 0.065)
            lay.place("blinds", size, [((p[0], p[1], o.z1 + 0.05 - size[2]), w.yaw)], "wall", keepouts=False)
    for o in room.openings:
        lay.keepouts.append(lay.opening_keepout(o))


def furnish_fixtures(lay: Layout) -> None:
    """Light switch by the door, wall sockets, a vent (call last: they go where furniture left room)."""
    rng, room = lay.rng, lay.room
    door = next(o for o in room.openings if o.kind == "door")
    sw = lay.sample_size("switch")
    side = [door.u1 + 0.12 + sw[0] / 2, door.u0 - 0.12 - sw[0] / 2]
    for u in side:
        if lay.on_wall("switch", (1.05, 1.15), size=sw, walls=[door.wall], u=lambda w, u=u: u, tries=1) is not None:
            break
    for _ in range(int(rng.integers(1, 4))):
        lay.on_wall("wall_plug", (0.25, 0.35))
    if rng.random() < 0.5:
        lay.on_wall("vent", (room.height - 0.4, room.height - 0.3))
    elif rng.random() < 0.6:
        x0, y0, x1, y1 = room.rects[0]
        lay.on_ceiling("ceiling_vent", (rng.uniform(x0 + 0.5, x1 - 0.5), rng.uniform(y0 + 0.5, y1 - 0.5)))


def ceiling_lights(lay: Layout, skip_first: bool = False) -> None:
    for k, (x0, y0, x1, y1) in enumerate(lay.room.rects):
        if skip_first and k == 0:
            continue
        lay.on_ceiling("ceiling_light", ((x0 + x1) / 2, (y0 + y1) / 2))


def floor_clutter(lay: Layout, kinds: list[str], n: int) -> None:
    for _ in range(n):
        k = str(lay.rng.choice(kinds))
        if k == "plant" and lay.rng.random() < 0.3:
            i = lay.against_wall("plant_stand", corner=True)
            if i is not None:
                lay.on_surface(i, "table_plant", at=(0.0, 0.0))
            continue
        lay.against_wall(k, corner=lay.rng.random() < 0.5, gap=float(lay.rng.uniform(0.01, 0.1)))


def far_points(lay: Layout, origin: np.ndarray, step: float = 0.4) -> list[tuple[float, float]]:
    """Grid points of the footprint (1.3 m from walls), farthest from ``origin`` first."""
    pts = []
    for x0, y0, x1, y1 in lay.room.rects:
        for x in np.arange(x0 + 1.3, x1 - 1.3 + 1e-9, step):
            for y in np.arange(y0 + 1.3, y1 - 1.3 + 1e-9, step):
                pts.append((float(x), float(y)))
    pts.sort(key=lambda p: -float(np.hypot(p[0] - origin[0], p[1] - origin[1])))
    return pts


def free_center(lay: Layout) -> tuple[float, float]:
    x0, y0, x1, y1 = lay.room.rects[0]
    return (x0 + x1) / 2, (y0 + y1) / 2
