"""Furniture programs: what goes into each room type, and where.

Each program ``furnish_<type>(lay)`` places objects through a :class:`~.layout.Layout` (which rejects
collisions), big furniture first, then things on it, then wall decor and floor clutter. What every room gets
(window dressing, extras, switch, sockets, vent) is in :mod:`.decor`; :func:`.generate.plan_scene` runs
``furnish_windows``, the program, ``furnish_extras``, ``furnish_fixtures`` in that order.
Placement helpers return ``None`` when nothing fits; programs simply go on without that object.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from .decor import (
    books,
    ceiling_lights,
    chairs_around,
    door_wall,
    far_points,
    fill,
    floor_clutter,
    free_center,
    opposite_walls,
    pictures,
    shelf_unit,
    u_on_wall,
    wall_of,
    walls_by_length,
)
from .furniture import base_cabinet, furniture_style, wall_cabinet
from .layout import Layout

#: Room type -> (side length range in metres, chance of an L-shaped footprint).
ROOM_SHAPES: dict[str, tuple[tuple[float, float], float]] = {
    "bedroom": ((3.2, 5.5), 0.25),
    "living_room": ((4.5, 9.0), 0.45),
    "office": ((3.0, 5.5), 0.25),
    "kitchen": ((3.0, 6.0), 0.3),
    "dining_room": ((3.5, 7.0), 0.3),
    "bathroom": ((3.0, 3.6), 0.0),
}


# ------------------------------------------------------------------------------------------------ programs


def furnish_bedroom(lay: Layout) -> None:
    rng = lay.rng
    dw = door_wall(lay)
    bed = None
    for attempt in range(4):  # smaller and lower (fits under a window) if the first size does not fit
        w, l, h = lay.sample_size("bed")
        if attempt:
            w, h = min(w, 1.85 - 0.3 * attempt), min(h, 0.95 - 0.05 * attempt)
        bed = lay.against_wall("bed", size=(w, l, h), walls=walls_by_length(lay, (dw,)) + [dw])
        if bed is not None:
            break
    if bed is not None:
        b = lay.objects[bed]
        W, Lb = b.size[0], b.size[1]
        s = b.assembly.surfaces[0]
        ns = lay.sample_size("nightstand")
        for side in (1, -1):
            if W < 1.2 and side < 0 and rng.random() < 0.6:
                continue
            i = lay.relative(bed, "nightstand", [(side * (W / 2 + ns[0] / 2 + 0.05), -Lb / 2 + ns[1] / 2 + 0.005)],
                             size=ns)
            if i is not None:
                lay.on_surface(i, "table_lamp", at=(0.0, -0.5), yaw_jitter=0.0)
                fill(lay, i, ["alarm_clock", "book_lying", "bottle", "cup", "tissue_box", "phone"], 2)
        pw = min(0.68, s.size[0] / 2 - 0.04) if W > 1.3 else min(0.68, s.size[0] - 0.1)
        pd = float(rng.uniform(0.35, 0.42))
        y_p = s.center[1] - s.size[1] / 2 + pd / 2 + 0.02
        xs = [-s.size[0] / 4, s.size[0] / 4] if W > 1.3 else [0.0]
        for x in xs:
            lay.attach(bed, "pillow", (x, y_p, s.center[2]), (pw, pd, float(rng.uniform(0.12, 0.18))),
                       yaw=float(rng.uniform(-0.03, 0.03)))
        if rng.random() < 0.5 and W > 1.3:
            lay.attach(bed, "cushion", (0.0, y_p + pd / 2 + 0.1, s.center[2]), (0.4, 0.14, 0.38))
        y0 = y_p + pd / 2 + 0.06 + (0.22 if rng.random() < 0.5 else 0.0)
        y1 = s.center[1] + s.size[1] / 2 + 0.012
        drop = min(0.26, s.center[2] - 0.12)
        t = 0.08 if rng.random() < 0.5 else 0.03
        kind = "comforter" if t > 0.05 else "blanket"
        cover = lay.attach(bed, kind, (0.0, (y0 + y1) / 2, s.center[2] - drop),
                           (s.size[0] + 0.024, y1 - y0, drop + t))
        if cover is not None and rng.random() < 0.3:
            lay.on_surface(cover, "clothing")
        pictures(lay, 0, [bed])
        lay.relative(bed, "rug", [(0.0, Lb / 2 - 0.3)], mount="cover", yaw=math.pi / 2 * (rng.random() < 0.5))
    big = str(rng.choice(["wardrobe", "dresser", "dresser"]))
    i = lay.against_wall(big)
    if i is not None and big == "dresser":
        fill(lay, i, ["vase", "box", "basket", "table_plant", "book_lying", "sculpture", "candle", "handbag"], 3)
        pictures(lay, 0, [i])
    elif i is not None and rng.random() < 0.5:
        w = lay.objects[i]
        lay.attach(i, "box", (0.0, 0.0, w.size[2]), (min(0.5, w.size[0] - 0.1), min(0.4, w.size[1] - 0.1),
                                                       min(0.3, lay.room.height - w.size[2] - 0.05)))
    if rng.random() < 0.5:
        lay.against_wall("wardrobe" if big != "wardrobe" else "dresser", corner=True)
    if rng.random() < 0.4:
        d = lay.against_wall("desk", size=(float(rng.uniform(1.0, 1.3)), 0.6, 0.74))
        if d is not None:
            lay.relative(d, "chair", [(0.0, 0.3 + 0.26), (0.0, 0.3 + 0.4)], yaw=math.pi)
            fill(lay, d, ["laptop", "book_lying", "cup", "table_lamp", "desk_organizer"], 3)
    c = lay.against_wall(str(rng.choice(["chair", "armchair"])), corner=True)
    if c is not None and rng.random() < 0.5:
        lay.attach(c, "clothing", (0.0, 0.05, 0.46 if lay.objects[c].kind == "chair" else 0.44),
                   yaw=float(rng.uniform(-0.3, 0.3)))
    floor_clutter(lay, ["plant", "bin", "basket", "shoes", "backpack", "handbag", "box", "exercise_ball"], 4)
    if rng.random() < 0.4:
        lay.on_wall("wall_clock", (1.7, min(2.1, lay.room.height - 0.5)))
    pictures(lay, int(rng.integers(0, 3)))
    ceiling_lights(lay)


def furnish_living_room(lay: Layout) -> None:
    rng = lay.rng
    dw = door_wall(lay)
    sofa = lay.against_wall("sofa", walls=walls_by_length(lay, (dw,))[:2] + [dw])
    if sofa is not None:
        so = lay.objects[sofa]
        seat = so.assembly.surfaces[0]
        n = int(rng.integers(2, 5))
        for k in range(n):
            x = -seat.size[0] / 2 + seat.size[0] * (k + 0.5) / n
            cs = lay.sample_size("cushion")
            lay.attach(sofa, "cushion", (x, seat.center[1] - seat.size[1] / 2 + cs[1] / 2 + 0.01, seat.center[2]), cs,
                       yaw=float(rng.uniform(-0.1, 0.1)))
        ct = lay.sample_size("coffee_table")
        t = lay.relative(sofa, "coffee_table", [(0.0, so.size[1] / 2 + 0.4 + ct[1] / 2)], size=ct)
        if t is not None:
            fill(lay, t, ["book_lying", "remote_control", "vase", "bowl", "candle", "coaster", "table_plant",
                           "tablet", "cup"], int(rng.integers(2, 5)))
            tw = lay.objects[t].size[0]
            for side in (1, -1):
                if rng.random() < 0.6:
                    a = lay.sample_size("armchair")
                    lay.relative(t, "armchair", [(side * (tw / 2 + 0.45 + a[1] / 2), 0.0)], size=a,
                                 yaw=side * math.pi / 2)
        rs = lay.sample_size("rug")
        lay.relative(sofa, "rug", [(0.0, so.size[1] / 2 + 0.05 + rs[1] / 2), (0.0, so.size[1] / 2 + rs[1] / 2 - 0.3)],
                     size=rs, mount="cover")
        st = lay.sample_size("side_table")
        for side in (1, -1):
            at = (side * (so.size[0] / 2 + st[0] / 2 + 0.05), -so.size[1] / 2 + st[1] / 2 + 0.02)
            i = lay.relative(sofa, "side_table", [at], size=st)
            if i is not None:
                lay.on_surface(i, "table_lamp", at=(0, 0), yaw_jitter=0.0)
                break
        pictures(lay, 0, [sofa])
        opp = opposite_walls(lay, so.yaw)
        tvs = lay.against_wall("tv_stand", walls=opp or None)
        if tvs is not None:
            s = lay.objects[tvs].assembly.surfaces[0]
            if rng.random() < 0.6:
                tw = min(lay.sample_size("tv")[0], s.size[0] - 0.1)
                lay.attach(tvs, "tv", (s.center[0], s.center[1], s.center[2]),
                           (tw, float(rng.uniform(0.2, 0.25)), tw * 0.6 + 0.07))
            else:
                wall = wall_of(lay, tvs)
                u = u_on_wall(lay, tvs, wall)
                lay.on_wall("wall_tv", (1.0, 1.2), walls=[wall], u=lambda w, u=u: u, tries=4)
            fill(lay, tvs, ["box", "vase", "plant", "book_lying", "sculpture", "remote_control"], 2)
    if rng.random() < 0.7:
        shelf_unit(lay)
    else:
        ws = lay.on_wall("wall_shelf", (1.3, 1.6))
        if ws is not None:
            books(lay, ws, 0)
    x0, y0, x1, y1 = lay.room.rects[0]
    if (x1 - x0) * (y1 - y0) > 24 and sofa is not None:  # a dining corner in the far half
        far = far_points(lay, np.asarray(lay.objects[sofa].position[:2]))
        t = lay.free("dining_table", far, yaw=0.0 if x1 - x0 > y1 - y0 else math.pi / 2,
                     size=(float(rng.uniform(1.2, 1.6)), float(rng.uniform(0.8, 0.9)), 0.75))
        if t is not None:
            chairs_around(lay, t)
            fill(lay, t, ["vase", "bowl", "candle", "plate", "table_plant"], 2)
    lay.against_wall("floor_lamp", corner=True)
    if rng.random() < 0.3:
        lay.against_wall("beanbag", corner=True, gap=0.1)
    floor_clutter(lay, ["plant", "plant", "basket", "box", "bin"], 3)
    if rng.random() < 0.5:
        lay.on_wall("wall_clock", (1.7, min(2.1, lay.room.height - 0.5)))
    pictures(lay, int(rng.integers(1, 4)))
    ceiling_lights(lay)


def furnish_office(lay: Layout) -> None:
    rng = lay.rng
    dw = door_wall(lay)
    for k in range(1 if rng.random() < 0.7 else 2):
        d = lay.against_wall("desk", walls=walls_by_length(lay, (dw,)))
        if d is None:
            continue
        do = lay.objects[d]
        c = lay.sample_size("office_chair")
        lay.relative(d, "office_chair", [(0.0, do.size[1] / 2 + c[1] / 2 + 0.03 + k * 0.1) for k in range(3)],
                     size=c, yaw=math.pi + float(rng.uniform(-0.4, 0.4)))
        for _ in range(1 if rng.random() < 0.7 else 2):
            lay.on_surface(d, "monitor", at=(float(rng.uniform(-0.5, 0.5)), -1.0), yaw_jitter=0.15)
        kb = lay.on_surface(d, "keyboard", at=(0.0, 0.4), yaw_jitter=0.05)
        if kb is not None:
            lay.on_surface(d, "mouse", at=(0.8, 0.4), yaw_jitter=0.2)
        fill(lay, d, ["desk_organizer", "cup", "table_lamp", "book_lying", "tablet", "phone", "laptop", "bottle"],
              int(rng.integers(2, 5)))
        lay.relative(d, "bin", [(sx * (do.size[0] / 2 + 0.2), -do.size[1] / 2 + 0.18) for sx in (1, -1)])
        if rng.random() < 0.5:
            lay.relative(d, "backpack", [(-do.size[0] / 2 - 0.25, -do.size[1] / 2 + 0.12)])
    for _ in range(int(rng.integers(1, 3))):
        shelf_unit(lay)
    if rng.random() < 0.6:
        f = lay.against_wall("filing_cabinet")
        if f is not None:
            fill(lay, f, ["box", "table_plant", "book_lying", "desk_organizer"], 2)
    if rng.random() < 0.5:
        lay.on_wall("whiteboard", (0.9, 1.1))
    if rng.random() < 0.5:
        lay.against_wall("chair", corner=True)
    floor_clutter(lay, ["plant", "box", "basket"], 2)
    if rng.random() < 0.6:
        lay.on_wall("wall_clock", (1.7, min(2.1, lay.room.height - 0.5)))
    pictures(lay, int(rng.integers(0, 3)))
    ceiling_lights(lay)


def _counter_run(lay: Layout, wall: int, style) -> list[int]:
    """Base cabinets along ``wall`` with a countertop over each contiguous stretch; returns the countertops."""
    rng = lay.rng
    w = lay.room.walls[wall]
    u = 0.005
    runs: list[list[int]] = [[]]
    while u < w.length - 0.4:
        cw = float(rng.choice([0.4, 0.45, 0.5, 0.6, 0.6, 0.8]))
        if u + cw > w.length - 0.005:
            cw = round(w.length - 0.005 - u, 3)
            if cw < 0.3:
                break
        size = (cw, 0.6, 0.86)
        p = w.point(u + cw / 2) + w.normal * 0.3
        i = lay.place("base_cabinet", size, [((p[0], p[1], 0.0), w.yaw)], "floor",
                      builder=partial(base_cabinet, style=style))
        if i is None:
            if runs[-1]:
                runs.append([])
            u += 0.05
            continue
        runs[-1].append(i)
        u += cw
    tops = []
    for run in runs:
        if not run:
            continue
        a, b = lay.objects[run[0]], lay.objects[run[-1]]
        ua = u_on_wall(lay, run[0], wall) - a.size[0] / 2
        ub = u_on_wall(lay, run[-1], wall) + b.size[0] / 2
        p = w.point((ua + ub) / 2) + w.normal * 0.31
        t = lay.place("countertop", (ub - ua, 0.62, 0.04), [((p[0], p[1], 0.86), w.yaw)], "on", parent=run[0],
                      keepouts=False)
        if t is not None:
            tops.append(t)
    return tops


def furnish_kitchen(lay: Layout) -> None:
    rng = lay.rng
    dw = door_wall(lay)
    walls = walls_by_length(lay)
    main = walls[0] if walls[0] != dw or rng.random() < 0.3 else walls[1]
    style = furniture_style(rng)
    if rng.random() < 0.4:  # fridge at the start of the run
        lay.against_wall("refrigerator", walls=[main], corner=True)
    tops = _counter_run(lay, main, style)
    nw = len(lay.room.walls)
    if rng.random() < 0.6:
        tops += _counter_run(lay, (main + (1 if rng.random() < 0.5 else -1)) % nw, style)
    for other in walls:  # a kitchen always gets a counter somewhere
        if tops:
            break
        tops += _counter_run(lay, other, style)
    placed_sink = placed_cook = False
    for t in sorted(tops, key=lambda i: -lay.objects[i].size[0]):
        to = lay.objects[t]
        s = to.assembly.surfaces[0]
        if not placed_sink and s.size[0] > 1.0:
            sk = lay.sample_size("kitchen_sink")
            x = float(rng.uniform(-s.size[0] / 2 + sk[0] / 2 + 0.05, s.size[0] / 2 - sk[0] / 2 - 0.05))
            # sink 10 cm from the back edge; a short faucet in that strip
            i = lay.attach(t, "kitchen_sink", (x, -0.21 + sk[1] / 2, s.center[2]), sk)
            if i is not None:
                placed_sink = True
                f = lay.sample_size("faucet")
                lay.attach(t, "faucet", (x, -0.305 + 0.045, s.center[2]), (f[0], 0.09, f[2]))
                if rng.random() < 0.6:
                    lay.relative(t, "mat", [(x, 0.31 + 0.35)], mount="cover")
        if not placed_cook and s.size[0] > 0.9:
            ck = lay.sample_size("cooktop")
            xs = np.linspace(-s.size[0] / 2 + ck[0] / 2 + 0.02, s.size[0] / 2 - ck[0] / 2 - 0.02, 6)
            for x in xs[rng.permutation(6)]:
                i = lay.attach(t, "cooktop", (float(x), 0.0, s.center[2]), ck)
                if i is not None:
                    placed_cook = True
                    for k in range(int(rng.integers(0, 3))):
                        lay.on_surface(i, str(rng.choice(["pan", "pot"])), yaw_jitter=3.14)
                    break
        fill(lay, t, ["microwave", "small_appliance", "small_appliance", "knife_block", "utensil_holder",
                       "chopping_board", "paper_towel", "bottle", "bowl", "plate", "cup", "kitchen_utensil",
                       "table_plant", "basket"], int(rng.integers(3, 7)), yaw_jitter=0.25)
    # wall cabinets over the runs
    for t in tops:
        to = lay.objects[t]
        wall = wall_of(lay, t)
        ua = u_on_wall(lay, t, wall) - to.size[0] / 2
        ub = ua + to.size[0]
        u = ua
        z = float(rng.uniform(1.42, 1.5))
        while u < ub - 0.39:
            cw = min(float(rng.choice([0.4, 0.5, 0.6, 0.8])), ub - u)
            size = (cw, lay.sample_size("wall_cabinet")[1], min(0.72, lay.room.height - z - 0.05))
            w = lay.room.walls[wall]
            p = w.point(u + cw / 2) + w.normal * (size[1] / 2)
            lay.place("wall_cabinet", size, [((p[0], p[1], z), w.yaw)], "wall",
                      builder=partial(wall_cabinet, style=style))
            u += cw
    if not any(o.kind == "refrigerator" for o in lay.objects):
        lay.against_wall("refrigerator", corner=True)
    if lay.room.extent[0] * lay.room.extent[1] > 12 and rng.random() < 0.8:
        kt = lay.sample_size("kitchen_table")
        cx, cy = free_center(lay)
        t = lay.free("kitchen_table", [(cx, cy), (cx + 0.3, cy), (cx, cy + 0.3), (cx - 0.3, cy - 0.3)],
                     yaw=float(rng.choice([0.0, math.pi / 2])), size=kt)
        if t is not None:
            chairs_around(lay, t, "chair" if rng.random() < 0.6 else "stool")
            fill(lay, t, ["plate", "bowl", "cup", "vase", "bottle"], int(rng.integers(1, 4)))
    if rng.random() < 0.5:
        ws = lay.on_wall("wall_shelf", (1.4, 1.7))
        if ws is not None:
            fill(lay, ws, ["bottle", "plate", "bowl", "cup", "table_plant", "box"], 4, yaw_jitter=0.2)
    lay.against_wall("bin", corner=True, gap=0.02)
    if rng.random() < 0.6:
        lay.on_wall("wall_clock", (1.8, min(2.2, lay.room.height - 0.4)))
    if rng.random() < 0.25:
        lay.against_wall("pipe", corner=True, size=(0.06, 0.06, lay.room.height))
    pictures(lay, int(rng.integers(0, 2)))
    ceiling_lights(lay)


def furnish_dining_room(lay: Layout) -> None:
    rng = lay.rng
    cx, cy = free_center(lay)
    ext = lay.room.rects[0][2] - lay.room.rects[0][0], lay.room.rects[0][3] - lay.room.rects[0][1]
    yaw = 0.0 if ext[0] >= ext[1] else math.pi / 2
    ts = lay.sample_size("dining_table")
    ts = (min(ts[0], max(ext) - 2.0), ts[1], ts[2])
    t = lay.free("dining_table", [(cx, cy), (cx + 0.2, cy), (cx, cy + 0.2)], yaw=yaw, size=ts)
    if t is not None:
        to = lay.objects[t]
        rs = (to.size[0] + 1.4, to.size[1] + 1.4, 0.01)
        lay.relative(t, "rug", [(0.0, 0.0)], size=rs, mount="cover")
        chairs = chairs_around(lay, t)
        s = to.assembly.surfaces[0]
        if rng.random() < 0.5:
            lay.on_surface(t, "table_runner", at=(0, 0), yaw_jitter=0.0,
                           size=(to.size[0] * 0.7, float(rng.uniform(0.3, 0.4)), 0.004))
        for c in chairs:
            co = lay.objects[c]
            rel = np.asarray(co.position[:2]) - np.asarray(to.position[:2])
            loc = np.array([[math.cos(to.yaw), math.sin(to.yaw)], [-math.sin(to.yaw), math.cos(to.yaw)]]) @ rel
            px = float(np.clip(loc[0], -s.size[0] / 2 + 0.15, s.size[0] / 2 - 0.15))
            py = float(np.clip(loc[1], -s.size[1] / 2 + 0.15, s.size[1] / 2 - 0.15))
            if rng.random() < 0.8:
                u = px / max(s.size[0] / 2 - 0.14, 1e-3)
                v = py / max(s.size[1] / 2 - 0.14, 1e-3)
                lay.on_surface(t, "plate", at=(float(np.clip(u, -1, 1)), float(np.clip(v, -1, 1))), yaw_jitter=0.0)
        fill(lay, t, ["vase", "candle", "bowl", "bottle", "cup", "table_plant"], int(rng.integers(2, 5)))
        h = lay.room.height
        plen = min(0.9, h - 2.15)
        if plen > 0.35 and rng.random() < 0.7:
            lay.on_ceiling("pendant_light", to.position[:2], size=(0.4, 0.4, plen))
    sb = lay.against_wall("sideboard")
    if sb is not None:
        fill(lay, sb, ["vase", "bowl", "sculpture", "candle", "table_lamp", "box", "table_plant"], 3)
        pictures(lay, 0, [sb])
    if rng.random() < 0.5:
        shelf_unit(lay)
    floor_clutter(lay, ["plant", "plant", "basket"], 2)
    if rng.random() < 0.5:
        lay.on_wall("wall_clock", (1.7, min(2.1, lay.room.height - 0.5)))
    pictures(lay, int(rng.integers(1, 3)))
    ceiling_lights(lay, skip_first=any(o.kind == "pendant_light" for o in lay.objects))


def furnish_bathroom(lay: Layout) -> None:
    rng = lay.rng
    dw = door_wall(lay)
    walls = walls_by_length(lay, (dw,))
    if rng.random() < 0.6:
        tub = lay.against_wall("bathtub", walls=walls, corner=True)
        if tub is not None and rng.random() < 0.5:
            to = lay.objects[tub]
            lay.attach(tub, "faucet", (-to.size[0] / 2 + 0.2, -to.size[1] / 2 + 0.035 + 0.09, to.size[2]),
                       (0.06, 0.18, 0.2), yaw=0.0)
    else:
        lay.against_wall("shower_stall", walls=walls, corner=True)
    toilet = lay.against_wall("toilet", walls=walls + [dw])
    if toilet is not None:
        wall = wall_of(lay, toilet)
        u = u_on_wall(lay, toilet, wall)
        tw = lay.objects[toilet].size[0]
        lay.on_wall("tissue_holder", (0.65, 0.75), walls=[wall], u=lambda w, u=u: u + tw / 2 + 0.25, tries=3)
        lay.relative(toilet, "bin", [(tw / 2 + 0.25, -0.2), (-tw / 2 - 0.25, -0.2)])
    if rng.random() < 0.6:
        v = lay.against_wall("vanity", walls=walls + [dw])
        if v is not None:
            vo = lay.objects[v]
            top = lay.attach(v, "countertop", (0.0, 0.005, vo.size[2]), (vo.size[0], vo.size[1] - 0.01, 0.03))
            if top is not None:
                sk = lay.sample_size("vessel_sink")
                sk = (min(sk[0], vo.size[1] - 0.12), min(sk[0], vo.size[1] - 0.12), sk[2])
                back = -(vo.size[1] - 0.01) / 2
                lay.attach(top, "vessel_sink", (0.0, back + 0.09 + sk[1] / 2, 0.03), sk)
                lay.attach(top, "faucet", (0.0, back + 0.045, 0.03), (0.06, 0.08, 0.25))
                fill(lay, top, ["toothbrush", "bottle", "cup", "basket"], 3)
            sink_idx = v
        else:
            sink_idx = None
    else:
        sink_idx = lay.against_wall("pedestal_sink", walls=walls + [dw])
        if sink_idx is not None:
            lay.on_surface(sink_idx, "faucet", at=(0.0, 0.0), yaw_jitter=0.0, size=(0.06, 0.08, 0.2))
    if sink_idx is not None:
        wall = wall_of(lay, sink_idx)
        u = u_on_wall(lay, sink_idx, wall)
        lay.on_wall("wall_cabinet", (1.35, 1.5), size=(0.6, 0.15, 0.7), walls=[wall], u=lambda w, u=u: u, tries=2)
        lay.relative(sink_idx, "mat", [(0.0, lay.objects[sink_idx].size[1] / 2 + 0.35)], mount="cover")
    for _ in range(int(rng.integers(1, 3))):
        r = lay.on_wall("rack", (1.0, 1.3))
        if r is not None:
            ro = lay.objects[r]
            ts = lay.sample_size("hanging_towel")
            ts = (min(ts[0], ro.size[0] - 0.08), 0.035, min(ts[2], ro.position[2] + ro.size[2] - 0.15))
            lay.attach(r, "hanging_towel", (0.0, ro.size[1] / 2 - 0.01 - ts[1] / 2 + 0.0,
                                            ro.size[2] - ts[2] - 0.02), ts)
    if rng.random() < 0.6:
        sh = lay.on_wall("wall_shelf", (1.2, 1.6))
        if sh is not None:
            fill(lay, sh, ["towel", "bottle", "bottle", "basket", "table_plant", "box"], 3, yaw_jitter=0.1)
    floor_clutter(lay, ["basket", "bin", "plant"], 1)
    if rng.random() < 0.3:
        lay.against_wall("pipe", corner=True, size=(0.05, 0.05, lay.room.height))
    if rng.random() < 0.5:
        lay.free("mat", [free_center(lay)], yaw=float(rng.uniform(0, math.pi)), mount="cover")
    ceiling_lights(lay)


#: room type -> program.
PROGRAMS = {
    "bedroom": furnish_bedroom,
    "living_room": furnish_living_room,
    "office": furnish_office,
    "kitchen": furnish_kitchen,
    "dining_room": furnish_dining_room,
    "bathroom": furnish_bathroom,
}
