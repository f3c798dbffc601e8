"""Builders for furniture: cabinets, beds, seating, tables, shelves, bathroom fixtures.

Each builder is ``f(size, rng) -> Assembly`` in the object frame of :mod:`.assembly` (origin bottom-centre,
front +Y, back against the wall at -Y, Z up, metres) and stays inside ``[-sx/2, sx/2] x [-sy/2, sy/2] x [0, sz]``.
:data:`FURNITURE` registers them with their Replica class and a plausible size range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import materials as mt
from .assembly import Assembly, Part, Surface, box, cyl
from .primitives import Box, RoundedBox

Size = tuple[float, float, float]
Builder = Callable[[Size, np.random.Generator], Assembly]


@dataclass(frozen=True)
class Kind:
    """A buildable kind of object.

    Fields:
        class_name: Replica class every instance gets.
        build:      ``(size, rng) -> Assembly``.
        size:       ((lo, hi) for x, y, z) metres; placement samples a size uniformly in this range.
    """

    class_name: str
    build: Builder
    size: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


# ------------------------------------------------------------------------------------------------ cases


def _case(size: Size, rng, body, front, handle, *, plinth: float = 0.0, legs: float = 0.0,
          grid: tuple[int, int] = (1, 1), handle_style: str = "bar", top_surface: bool = True,
          fronts: bool = True) -> Assembly:
    """A cabinet carcass with ``grid`` = (columns, rows) of door/drawer fronts and handles.

    The carcass is ``size[1] - 0.035`` deep; fronts (15 mm) and handles (20 mm) fill the last 35 mm at +Y.
    Stands on a recessed plinth of height ``plinth`` or on four legs of height ``legs``.
    """
    sx, sy, sz = size
    hx, hy = sx / 2, sy / 2
    yf = hy - 0.035
    z0 = max(plinth, legs)
    parts = [box(body, -hx, hx, -hy, yf, z0, sz)]
    if plinth:
        parts.append(box(mt.shaded(body, 0.6), -hx + 0.03, hx - 0.03, -hy, yf - 0.05, 0.0, plinth))
    if legs:
        t = 0.035
        for x in (-hx + 0.02, hx - 0.02 - t):
            for y in (-hy + 0.02, yf - 0.02 - t):
                parts.append(box(handle, x, x + t, y, y + t, 0.0, legs))
    if fronts:
        cols, rows = grid
        g = 0.004
        for c in range(cols):
            xa, xb = -hx + sx * c / cols, -hx + sx * (c + 1) / cols
            for r in range(rows):
                za, zb = z0 + (sz - z0) * r / rows, z0 + (sz - z0) * (r + 1) / rows
                parts.append(box(front, xa + g, xb - g, yf, yf + 0.015, za + g, zb - g))
                if handle_style == "bar" and rows > 1 or handle_style == "drawer":
                    xm, zm = (xa + xb) / 2, zb - min(0.05, (zb - za) / 3)
                    parts.append(box(handle, xm - 0.06, xm + 0.06, yf + 0.015, hy, zm - 0.008, zm + 0.008))
                elif handle_style == "bar":
                    xh = xb - 0.04 if c % 2 == 0 or cols == 1 else xa + 0.03
                    zc = za + (zb - za) * (0.55 if sz > 1.2 else 0.75)
                    hl = min(0.15, (zb - za) / 4)
                    parts.append(box(handle, xh, xh + 0.012, yf + 0.015, hy, zc - hl, zc + hl))
                else:  # knob
                    xm, zm = (xa + xb) / 2, (za + zb) / 2
                    parts.append(box(handle, xm - 0.012, xm + 0.012, yf + 0.015, hy, zm - 0.012, zm + 0.012))
    surfaces = [Surface((0.0, (-hy + yf) / 2, sz), (sx, yf + hy), 1.0)] if top_surface else []
    return Assembly(parts, surfaces)


def furniture_style(rng) -> tuple:
    """(body, front, handle) materials shared by the units of one piece or one kitchen."""
    body = mt.wood(rng) if rng.random() < 0.55 else mt.painted(rng)
    front = body if rng.random() < 0.6 else mt.painted(rng)
    handle = mt.metal(rng, str(rng.choice(["metal", "metal_dark", "brass"])))
    return body, front, handle


def nightstand(size: Size, rng) -> Assembly:
    b, f, h = furniture_style(rng)
    return _case(size, rng, b, f, h, legs=float(rng.uniform(0.05, 0.15)), grid=(1, int(rng.integers(1, 3))),
                 handle_style=str(rng.choice(["knob", "drawer"])))


def dresser(size: Size, rng) -> Assembly:
    b, f, h = furniture_style(rng)
    return _case(size, rng, b, f, h, legs=float(rng.uniform(0.06, 0.15)),
                 grid=(int(rng.integers(1, 3)), int(rng.integers(3, 5))), handle_style="drawer")


def sideboard(size: Size, rng) -> Assembly:
    b, f, h = furniture_style(rng)
    return _case(size, rng, b, f, h, legs=float(rng.uniform(0.08, 0.2)), grid=(int(rng.integers(2, 5)), 1))


def filing_cabinet(size: Size, rng) -> Assembly:
    b = mt.painted(rng)
    return _case(size, rng, b, b, mt.metal(rng), plinth=0.04, grid=(1, max(2, int(size[2] / 0.3))),
                 handle_style="drawer")


def wardrobe(size: Size, rng) -> Assembly:
    b, f, h = furniture_style(rng)
    return _case(size, rng, b, f, h, plinth=0.08, grid=(max(2, int(round(size[0] / 0.5))), 1), top_surface=False)


def tv_stand(size: Size, rng) -> Assembly:
    b, f, h = furniture_style(rng)
    return _case(size, rng, b, f, h, legs=float(rng.uniform(0.05, 0.12)), grid=(int(rng.integers(2, 4)), 1),
                 handle_style=str(rng.choice(["knob", "drawer"])))


def base_cabinet(size: Size, rng, style=None) -> Assembly:
    """Kitchen/bathroom base unit (the countertop is a separate object on top)."""
    b, f, h = style if style else furniture_style(rng)
    grid = (1, 1) if size[0] < 0.5 else (2, 1)
    if rng.random() < 0.3:
        grid = (1, 3)
    return _case(size, rng, b, f, h, plinth=0.1, grid=grid, top_surface=False)


def wall_cabinet(size: Size, rng, style=None) -> Assembly:
    b, f, h = style if style else furniture_style(rng)
    grid = (1, 1) if size[0] < 0.5 else (2, 1)
    return _case(size, rng, b, f, h, grid=grid, top_surface=False)


def countertop(size: Size, rng) -> Assembly:
    sx, sy, sz = size
    mat = mt.stone(rng) if rng.random() < 0.75 else mt.wood(rng, "mid")
    part = box(mat, -sx / 2, sx / 2, -sy / 2, sy / 2, 0.0, sz)
    return Assembly([part], [Surface((0.0, 0.0, sz), (sx, sy), 0.6)])


def refrigerator(size: Size, rng) -> Assembly:
    sx, sy, sz = size
    steel = rng.random() < 0.5
    body = mt.metal(rng) if steel else mt.painted(rng, "ceramic")
    dark = mt.metal(rng, "metal_dark")
    hy, yf = sy / 2, sy / 2 - 0.04
    split = sz * float(rng.choice([0.33, 0.62]))
    parts = [box(body, -sx / 2, sx / 2, -hy, yf, 0.0, sz),
             box(dark, -sx / 2 + 0.03, sx / 2 - 0.03, yf - 0.05, yf, 0, 0.05)]
    for za, zb in ((0.05, split), (split, sz)):
        parts.append(box(body, -sx / 2 + 0.005, sx / 2 - 0.005, yf, yf + 0.02, za + 0.005, zb - 0.005))
        zc = (za + zb) / 2
        hl = min(0.3, (zb - za) / 3)
        parts.append(box(dark if steel else mt.metal(rng), sx / 2 - 0.07, sx / 2 - 0.05, yf + 0.02, hy,
                         zc - hl, zc + hl))
    return Assembly(parts)


# ------------------------------------------------------------------------------------------------ seating, beds


def bed(size: Size, rng) -> Assembly:
    """Bed frame, mattress and headboard (pillows and blanket are separate objects on top).

    Surface 0 is the mattress top.
    """
    w, l, h = size
    frame = mt.wood(rng) if rng.random() < 0.6 else mt.fabric(rng)
    leg = float(rng.uniform(0.05, 0.14))
    zf = float(rng.uniform(0.28, 0.38))
    zm = zf + float(rng.uniform(0.18, 0.24))
    y0 = -l / 2 + 0.06
    parts = [box(frame, -w / 2, w / 2, -l / 2, y0, 0.0, h),  # headboard
             box(frame, -w / 2, w / 2, y0, l / 2, leg, zf)]
    for x in (-w / 2 + 0.01, w / 2 - 0.07):
        for y in (y0 + 0.01, l / 2 - 0.07):
            parts.append(box(frame, x, x + 0.06, y, y + 0.06, 0.0, leg))
    mattress = mt.fabric(rng, "bedding")
    mx0, mx1, my0, my1 = -w / 2 + 0.02, w / 2 - 0.02, y0 + 0.01, l / 2 - 0.02
    parts.append(Part(RoundedBox((mx1 - mx0, my1 - my0, zm - zf), 0.04, (0.0, (my0 + my1) / 2, (zf + zm) / 2)),
                      mattress))
    return Assembly(parts, [Surface((0.0, (my0 + my1) / 2, zm), (mx1 - mx0, my1 - my0), 1.0)])


def sofa(size: Size, rng, seats: int | None = None) -> Assembly:
    """Sofa (or armchair when ``seats`` = 1): base, arms, backrest, seat cushions.

    Surface 0 is the seat in front of the backrest (where throw cushions go).
    """
    w, d, h = size
    palette = str(rng.choice(["fabric_neutral", "fabric_color"]))
    cover = mt.leather(rng) if rng.random() < 0.2 else mt.fabric(rng, palette, 0.1)
    legm = mt.wood(rng, "dark") if rng.random() < 0.5 else mt.metal(rng, "metal_dark")
    arm = float(rng.uniform(0.1, 0.2))
    ha = float(rng.uniform(0.52, 0.64))
    leg = 0.08
    zb, zs = 0.26, float(rng.uniform(0.40, 0.46))
    back = float(rng.uniform(0.16, 0.22))
    parts = []
    for x in (-w / 2 + 0.03, w / 2 - 0.07):
        for y in (-d / 2 + 0.03, d / 2 - 0.07):
            parts.append(box(legm, x, x + 0.04, y, y + 0.04, 0.0, leg))
    parts.append(box(cover, -w / 2 + arm, w / 2 - arm, -d / 2, d / 2, leg, zb))
    for xa in (-w / 2, w / 2 - arm):
        parts.append(Part(RoundedBox((arm, d, ha - leg), 0.05, (xa + arm / 2, 0.0, (leg + ha) / 2)), cover))
    parts.append(Part(RoundedBox((w - 2 * arm, back, h - zb), 0.06, (0.0, -d / 2 + back / 2, (zb + h) / 2)), cover))
    n = seats or max(1, int(round((w - 2 * arm) / 0.65)))
    inner = w - 2 * arm
    for i in range(n):
        xa = -w / 2 + arm + inner * i / n
        parts.append(Part(RoundedBox((inner / n - 0.01, d - back - 0.01, zs - zb), 0.05,
                                     (xa + inner / n / 2, (-d / 2 + back + d / 2) / 2, (zb + zs) / 2), bulge=0.012),
                          cover))
    seat = Surface((0.0, (-d / 2 + back + d / 2) / 2, zs + 0.012), (inner, d - back), h - zs)
    return Assembly(parts, [seat])


def armchair(size: Size, rng) -> Assembly:
    return sofa(size, rng, seats=1)


def chair(size: Size, rng) -> Assembly:
    """Dining/side chair: four legs, seat, backrest; front +Y."""
    w, d, h = size
    frame = mt.wood(rng) if rng.random() < 0.65 else mt.metal(rng, str(rng.choice(["metal", "metal_dark"])))
    seat_m = frame if rng.random() < 0.5 else mt.fabric(rng, str(rng.choice(["fabric_neutral", "fabric_color"])))
    hs = float(rng.uniform(0.43, 0.48))
    t = 0.035
    parts = []
    for x in (-w / 2, w / 2 - t):
        parts.append(box(frame, x, x + t, d / 2 - t, d / 2, 0.0, hs - 0.04))  # front legs
        parts.append(box(frame, x, x + t, -d / 2, -d / 2 + t, 0.0, h))  # back legs run up into the backrest
    parts.append(box(seat_m, -w / 2, w / 2, -d / 2 + t, d / 2, hs - 0.04, hs))
    top = h - 0.02
    if rng.random() < 0.5:
        parts.append(box(frame, -w / 2 + t, w / 2 - t, -d / 2, -d / 2 + 0.02, hs + 0.18, top))
    else:
        n = int(rng.integers(3, 6))
        span = w - 2 * t
        for i in range(n):
            xc = -w / 2 + t + span * (i + 0.5) / n
            parts.append(box(frame, xc - 0.012, xc + 0.012, -d / 2, -d / 2 + 0.02, hs, top - 0.06))
        parts.append(box(frame, -w / 2 + t, w / 2 - t, -d / 2, -d / 2 + 0.02, top - 0.06, top))
    return Assembly(parts)


def office_chair(size: Size, rng) -> Assembly:
    """Swivel chair: five-star base on casters, gas column, seat, backrest, optional armrests."""
    w, d, h = size
    dark = mt.metal(rng, "metal_dark")
    cover = mt.fabric(rng, str(rng.choice(["fabric_neutral", "fabric_color"])))
    r = min(w, d) / 2 - 0.04
    parts = []
    for k in range(5):
        a = 2 * math.pi * k / 5 + math.pi / 2
        c, s = math.cos(a), math.sin(a)
        parts.append(Part(Box((r, 0.035, 0.03), (c * r / 2, s * r / 2, 0.075), a), dark))
        parts.append(cyl(dark, c * (r - 0.015), s * (r - 0.015), 0.0, 0.06, 0.022))
    parts.append(cyl(dark, 0.0, 0.0, 0.09, 0.44, 0.025))
    parts.append(Part(RoundedBox((w - 0.08, d - 0.12, 0.08), 0.03, (0.0, 0.03, 0.48), bulge=0.01), cover))
    parts.append(box(dark, -0.03, 0.03, -d / 2 + 0.03, -d / 2 + 0.06, 0.44, 0.62))
    parts.append(Part(RoundedBox((w - 0.14, 0.07, h - 0.6), 0.03, (0.0, -d / 2 + 0.035, (0.6 + h) / 2)), cover))
    if rng.random() < 0.6:
        for x in (-w / 2 + 0.01, w / 2 - 0.05):
            parts.append(box(dark, x, x + 0.04, -0.08, 0.16, 0.62, 0.66))
            parts.append(box(dark, x + 0.01, x + 0.03, 0.0, 0.03, 0.52, 0.62))
    return Assembly(parts)


def stool(size: Size, rng) -> Assembly:
    w, d, h = size
    wood_m = mt.wood(rng) if rng.random() < 0.6 else mt.metal(rng, "metal_dark")
    seat = wood_m if rng.random() < 0.5 else mt.fabric(rng, "fabric_color")
    r = min(w, d) / 2
    parts = [cyl(seat, 0.0, 0.0, h - 0.04, h, r)]
    rl = r - 0.05
    for k in range(4):
        a = math.pi / 4 + k * math.pi / 2
        parts.append(cyl(wood_m, rl * math.cos(a), rl * math.sin(a), 0.0, h - 0.04, 0.016))
    zr = h * 0.35
    parts.append(box(wood_m, -rl * 0.71, rl * 0.71, rl * 0.71 - 0.01, rl * 0.71 + 0.01, zr, zr + 0.02))
    parts.append(box(wood_m, -rl * 0.71, rl * 0.71, -rl * 0.71 - 0.01, -rl * 0.71 + 0.01, zr, zr + 0.02))
    return Assembly(parts)


# ------------------------------------------------------------------------------------------------ tables


def table(size: Size, rng, shelf: bool | None = None) -> Assembly:
    """Four-legged (or, if small and round, pedestal) table. Surface 0 is the top."""
    w, d, h = size
    m = mt.wood(rng) if rng.random() < 0.75 else mt.painted(rng)
    legm = m if rng.random() < 0.7 else mt.metal(rng, "metal_dark")
    t = float(rng.uniform(0.025, 0.05))
    round_top = w < 0.7 and abs(w - d) < 0.05 and rng.random() < 0.5
    parts = []
    if round_top:
        r = min(w, d) / 2
        parts += [cyl(m, 0, 0, h - t, h, r), cyl(legm, 0, 0, 0.03, h - t, 0.03), cyl(legm, 0, 0, 0.0, 0.03, r * 0.6)]
    else:
        parts.append(box(m, -w / 2, w / 2, -d / 2, d / 2, h - t, h))
        lt = float(rng.uniform(0.04, 0.07))
        inset = float(rng.uniform(0.02, 0.08))
        for x in (-w / 2 + inset, w / 2 - inset - lt):
            for y in (-d / 2 + inset, d / 2 - inset - lt):
                parts.append(box(legm, x, x + lt, y, y + lt, 0.0, h - t))
        apron = min(0.1, h / 5)
        parts.append(box(legm, -w / 2 + inset + lt, w / 2 - inset - lt, -d / 2 + inset, -d / 2 + inset + 0.02,
                         h - t - apron, h - t))
        parts.append(box(legm, -w / 2 + inset + lt, w / 2 - inset - lt, d / 2 - inset - 0.02, d / 2 - inset,
                         h - t - apron, h - t))
        if shelf or (shelf is None and h < 0.55 and rng.random() < 0.5):
            parts.append(box(m, -w / 2 + inset + lt, w / 2 - inset - lt, -d / 2 + inset + lt, d / 2 - inset - lt,
                             h * 0.25, h * 0.25 + 0.02))
    return Assembly(parts, [Surface((0.0, 0.0, h), (w, d) if not round_top else (w * 0.7, d * 0.7), 1.0)])


def desk(size: Size, rng) -> Assembly:
    """Desk: top, panel or leg frame, modesty panel, sometimes a drawer pedestal. Surface 0 is the top."""
    w, d, h = size
    m = mt.wood(rng) if rng.random() < 0.6 else mt.painted(rng)
    side = m if rng.random() < 0.5 else mt.metal(rng, "metal_dark")
    t = 0.03
    parts = [box(m, -w / 2, w / 2, -d / 2, d / 2, h - t, h)]
    if rng.random() < 0.5:
        for x in (-w / 2, w / 2 - 0.025):
            parts.append(box(side, x, x + 0.025, -d / 2, d / 2, 0.0, h - t))
    else:
        for x in (-w / 2 + 0.03, w / 2 - 0.07):
            for y in (-d / 2 + 0.03, d / 2 - 0.07):
                parts.append(box(side, x, x + 0.04, y, y + 0.04, 0.0, h - t))
    parts.append(box(side, -w / 2 + 0.07, w / 2 - 0.07, -d / 2 + 0.03, -d / 2 + 0.05, h * 0.45, h - t))
    if w > 1.1 and rng.random() < 0.6:  # drawer pedestal under the right end
        x0, x1, y0, y1, zt = w / 2 - 0.47, w / 2 - 0.07, -d / 2 + 0.06, d / 2 - 0.05, h - t
        handle = mt.metal(rng)
        parts.append(box(m, x0, x1, y0, y1 - 0.015, 0.0, zt))
        for k in range(3):
            za, zb = zt * k / 3 + 0.003, zt * (k + 1) / 3 - 0.003
            parts.append(box(m, x0 + 0.003, x1 - 0.003, y1 - 0.015, y1 - 0.003, za, zb))
            xm = (x0 + x1) / 2
            parts.append(box(handle, xm - 0.05, xm + 0.05, y1 - 0.003, y1, zb - 0.04, zb - 0.025))
    return Assembly(parts, [Surface((0.0, 0.0, h), (w, d), 1.0)])


# ------------------------------------------------------------------------------------------------ storage


def bookcase(size: Size, rng) -> Assembly:
    """Open shelf unit: sides, top, bottom, back and boards. One surface per board (and the top if low)."""
    w, d, h = size
    m = mt.wood(rng) if rng.random() < 0.6 else mt.painted(rng)
    t = 0.02
    parts = [box(m, -w / 2, -w / 2 + t, -d / 2, d / 2, 0.0, h), box(m, w / 2 - t, w / 2, -d / 2, d / 2, 0.0, h),
             box(m, -w / 2 + t, w / 2 - t, -d / 2, -d / 2 + 0.01, 0.0, h),
             box(m, -w / 2 + t, w / 2 - t, -d / 2 + 0.01, d / 2, 0.0, 0.06)]
    n = max(2, int(round((h - 0.06) / 0.33)))
    levels = [0.06 + (h - 0.06 - t) * k / n for k in range(1, n)] + [h - t]
    surfaces = []
    prev = 0.06
    for z in levels:
        parts.append(box(m, -w / 2 + t, w / 2 - t, -d / 2 + 0.01, d / 2, z, z + t))
        surfaces.append(Surface((0.0, 0.005, prev), (w - 2 * t, d - 0.01), z - prev - 0.005))
        prev = z + t
    if h < 1.5:
        surfaces.append(Surface((0.0, 0.0, h), (w, d), 0.5))
    return Assembly(parts, surfaces)


def wall_shelf(size: Size, rng) -> Assembly:
    """Floating shelf board on two brackets; surface 0 on top."""
    w, d, h = size
    m = mt.wood(rng) if rng.random() < 0.7 else mt.painted(rng)
    br = mt.metal(rng, "metal_dark")
    t = 0.025
    parts = [box(m, -w / 2, w / 2, -d / 2, d / 2, h - t, h)]
    for x in (-w / 2 + 0.1, w / 2 - 0.12):
        parts.append(box(br, x, x + 0.02, -d / 2, -d / 2 + 0.12 * d / 0.25, 0.0, h - t))
    return Assembly(parts, [Surface((0.0, 0.0, h), (w, d), 0.4)])


# ------------------------------------------------------------------------------------------------ bathroom


def bathtub(size: Size, rng) -> Assembly:
    w, d, h = size
    c = mt.ceramic(rng)
    t = 0.07
    parts = [box(c, -w / 2, w / 2, -d / 2, d / 2, 0.0, 0.12),
             box(c, -w / 2, w / 2, -d / 2, -d / 2 + t, 0.12, h), box(c, -w / 2, w / 2, d / 2 - t, d / 2, 0.12, h),
             box(c, -w / 2, -w / 2 + t, -d / 2 + t, d / 2 - t, 0.12, h),
             box(c, w / 2 - t, w / 2, -d / 2 + t, d / 2 - t, 0.12, h)]
    return Assembly(parts)


def shower_stall(size: Size, rng) -> Assembly:
    w, d, h = size
    tray = mt.ceramic(rng)
    glass = mt.glass(rng)
    frame = mt.metal(rng)
    parts = [box(tray, -w / 2, w / 2, -d / 2, d / 2, 0.0, 0.06),
             box(glass, -w / 2, w / 2 - 0.02, d / 2 - 0.01, d / 2, 0.06, h - 0.04),
             box(glass, w / 2 - 0.01, w / 2, -d / 2, d / 2 - 0.01, 0.06, h - 0.04),
             box(frame, -w / 2, w / 2, d / 2 - 0.02, d / 2, h - 0.04, h),
             box(frame, w / 2 - 0.02, w / 2, -d / 2, d / 2 - 0.02, h - 0.04, h),
             box(frame, -0.01, 0.01, -d / 2, -d / 2 + 0.3, h - 0.3, h - 0.28),
             cyl(frame, 0.0, -d / 2 + 0.3, h - 0.33, h - 0.28, 0.07)]
    return Assembly(parts)


def toilet(size: Size, rng) -> Assembly:
    w, d, h = size
    c = mt.ceramic(rng)
    seat = c if rng.random() < 0.7 else mt.plastic(rng)
    tank_d = 0.2
    parts = [Part(RoundedBox((w, tank_d, h - 0.38), 0.03, (0.0, -d / 2 + tank_d / 2, (0.38 + h) / 2)), c),
             Part(RoundedBox((0.24, d - tank_d - 0.2, 0.3), 0.05,
                             (0.0, -d / 2 + tank_d + (d - tank_d - 0.2) / 2, 0.15)), c),
             Part(RoundedBox((w - 0.02, d - tank_d, 0.18), 0.07, (0.0, -d / 2 + tank_d + (d - tank_d) / 2, 0.31)), c),
             Part(RoundedBox((w - 0.03, d - tank_d - 0.02, 0.03), 0.012,
                             (0.0, -d / 2 + tank_d + (d - tank_d - 0.02) / 2, 0.415)), seat),
             box(mt.metal(rng), w / 2 - 0.08, w / 2 - 0.03, -d / 2 + tank_d, -d / 2 + tank_d + 0.0001 + 0.015,
                 h - 0.06, h - 0.04)]
    return Assembly(parts)


def pedestal_sink(size: Size, rng) -> Assembly:
    w, d, h = size
    c = mt.ceramic(rng)
    parts = [Part(RoundedBox((0.18, 0.16, h - 0.17), 0.05, (0.0, -d / 2 + 0.12, (h - 0.17) / 2)), c),
             Part(RoundedBox((w, d - 0.01, 0.17), 0.04, (0.0, -0.005, h - 0.085 - 0.002)), c),
             # the basin's wet well: a slightly darker inset 2 mm below the rim
             Part(RoundedBox((w - 0.14, d - 0.2, 0.004), 0.0015, (0.0, 0.025, h - 0.002)), mt.shaded(c, 0.82))]
    return Assembly(parts, [Surface((0.0, -d / 2 + 0.05, h), (w - 0.1, 0.08), 0.5)])


def vanity(size: Size, rng) -> Assembly:
    b, f, h = furniture_style(rng)
    return _case(size, rng, b, f, h, plinth=0.08, grid=(1 if size[0] < 0.7 else 2, 1), top_surface=False)


#: kind -> Kind (furniture).
FURNITURE: dict[str, Kind] = {
    "bed": Kind("bed", bed, ((0.95, 1.85), (1.95, 2.15), (0.9, 1.25))),
    "nightstand": Kind("nightstand", nightstand, ((0.4, 0.55), (0.35, 0.45), (0.45, 0.62))),
    "dresser": Kind("cabinet", dresser, ((0.8, 1.4), (0.45, 0.55), (0.75, 1.0))),
    "sideboard": Kind("cabinet", sideboard, ((1.2, 2.0), (0.4, 0.5), (0.7, 0.9))),
    "filing_cabinet": Kind("cabinet", filing_cabinet, ((0.4, 0.5), (0.5, 0.6), (0.6, 1.3))),
    "wardrobe": Kind("wardrobe", wardrobe, ((0.9, 2.0), (0.55, 0.65), (1.9, 2.25))),
    "tv_stand": Kind("tv-stand", tv_stand, ((1.2, 2.0), (0.4, 0.5), (0.4, 0.6))),
    "base_cabinet": Kind("base-cabinet", base_cabinet, ((0.4, 0.8), (0.6, 0.6), (0.86, 0.86))),
    "wall_cabinet": Kind("wall-cabinet", wall_cabinet, ((0.4, 0.8), (0.33, 0.35), (0.6, 0.75))),
    "countertop": Kind("countertop", countertop, ((1.0, 3.0), (0.62, 0.62), (0.04, 0.04))),
    "refrigerator": Kind("refrigerator", refrigerator, ((0.6, 0.9), (0.65, 0.75), (1.7, 2.0))),
    "sofa": Kind("sofa", sofa, ((1.6, 2.5), (0.85, 1.0), (0.75, 0.95))),
    "armchair": Kind("chair", armchair, ((0.75, 0.95), (0.8, 0.95), (0.75, 0.95))),
    "chair": Kind("chair", chair, ((0.42, 0.5), (0.45, 0.55), (0.8, 1.0))),
    "office_chair": Kind("chair", office_chair, ((0.6, 0.66), (0.6, 0.66), (0.9, 1.15))),
    "stool": Kind("stool", stool, ((0.34, 0.42), (0.34, 0.42), (0.45, 0.75))),
    "dining_table": Kind("table", table, ((1.2, 2.2), (0.8, 1.0), (0.74, 0.78))),
    "kitchen_table": Kind("table", table, ((0.8, 1.3), (0.7, 0.85), (0.74, 0.78))),
    "coffee_table": Kind("table", table, ((0.8, 1.3), (0.5, 0.8), (0.35, 0.48))),
    "side_table": Kind("table", table, ((0.4, 0.55), (0.4, 0.55), (0.5, 0.65))),
    "desk": Kind("desk", desk, ((1.0, 1.8), (0.55, 0.8), (0.72, 0.76))),
    "bookcase": Kind("shelf", bookcase, ((0.6, 1.2), (0.28, 0.38), (1.0, 2.0))),
    "wall_shelf": Kind("shelf", wall_shelf, ((0.6, 1.2), (0.2, 0.26), (0.15, 0.2))),
    "bathtub": Kind("bathtub", bathtub, ((1.5, 1.8), (0.7, 0.8), (0.5, 0.6))),
    "shower_stall": Kind("shower-stall", shower_stall, ((0.8, 1.0), (0.8, 1.0), (2.0, 2.1))),
    "toilet": Kind("toilet", toilet, ((0.38, 0.42), (0.65, 0.72), (0.75, 0.85))),
    "pedestal_sink": Kind("sink", pedestal_sink, ((0.5, 0.6), (0.42, 0.48), (0.82, 0.88))),
    "vanity": Kind("base-cabinet", vanity, ((0.6, 1.0), (0.48, 0.52), (0.8, 0.82))),
}
