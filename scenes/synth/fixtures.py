"""Builders for lamps, plants, wall-mounted and ceiling-mounted things: pictures, clocks, curtains, blinds,
switches, sockets, vents, rails, TVs.

Same conventions as :mod:`.furniture` (object frame of :mod:`.assembly`, builders ``f(size, rng) -> Assembly``);
:data:`FIXTURES` registers them.
"""

from __future__ import annotations

from . import materials as mt
from .assembly import Assembly, Part, Surface, box, cyl, hcyl
from .furniture import Kind, Size
from .primitives import Drape, Ellipsoid, Lathe, cylinder


# ------------------------------------------------------------------------------------------------ lamps, plants


def floor_lamp(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    base = mt.metal(rng, str(rng.choice(["metal", "metal_dark", "brass"])))
    sh = float(rng.uniform(0.25, 0.35))
    return Assembly([cyl(base, 0, 0, 0.0, 0.03, r * 0.75), cyl(base, 0, 0, 0.03, h - sh + 0.02, 0.012),
                     cyl(mt.glow(rng), 0, 0, h - sh, h, r, top_r=r * 0.7)])


def table_lamp(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    base = mt.ceramic(rng) if rng.random() < 0.5 else mt.metal(rng, str(rng.choice(["metal_dark", "brass"])))
    sh = h * 0.42
    bh = h - sh - 0.04
    belly = r * float(rng.uniform(0.35, 0.6))
    prof = ((belly * 0.7, 0.0), (belly, bh * 0.3), (belly * 0.8, bh * 0.75), (0.015, bh))
    return Assembly([Part(Lathe(prof, (0, 0, 0), (-1, 1)), base), cyl(base, 0, 0, bh, h - sh + 0.01, 0.008),
                     cyl(mt.glow(rng), 0, 0, h - sh, h, r, top_r=r * 0.75)])


def ceiling_light(size: Size, rng) -> Assembly:
    """Flush disc or pendant; the object's top touches the ceiling."""
    w, d, h = size
    r = min(w, d) / 2
    metal_m = mt.metal(rng, str(rng.choice(["metal", "metal_dark", "brass"])))
    if h < 0.15:
        return Assembly([cyl(metal_m, 0, 0, h - 0.02, h, r), cyl(mt.glow(rng), 0, 0, 0.0, h - 0.02, r * 0.92)])
    sh = min(0.3, h * 0.4)
    return Assembly([cyl(metal_m, 0, 0, h - 0.02, h, 0.05), cyl(metal_m, 0, 0, sh, h - 0.02, 0.005),
                     cyl(mt.glow(rng), 0, 0, 0.0, sh, r, top_r=r * 0.35)])


def plant(size: Size, rng) -> Assembly:
    """Potted plant: tapered pot, soil, a trunk and several leaf clusters inside the box."""
    w, d, h = size
    r = min(w, d) / 2
    pot = mt.plastic(rng, "pots")
    ph = min(h * 0.35, 0.45)
    pr = r * float(rng.uniform(0.45, 0.6))
    parts = [cyl(pot, 0, 0, 0.0, ph, pr * 0.78, top_r=pr),
             cyl(mt.Material("plain", (0.22, 0.16, 0.11), scale=0.02, contrast=0.3), 0, 0, ph, ph + 0.005, pr * 0.92)]
    leaves = mt.foliage(rng)
    stem = mt.Material("plain", (0.35, 0.27, 0.18), scale=0.05, contrast=0.1)
    parts.append(cyl(stem, 0, 0, ph, ph + (h - ph) * 0.55, max(0.006, r * 0.04)))
    n = int(rng.integers(3, 7))
    for _ in range(n):
        rad = float(rng.uniform(0.35, 0.55)) * r
        rz = float(rng.uniform(0.5, 1.0)) * min(rad * 1.3, (h - ph) / 3)
        cx, cy = rng.uniform(-1, 1, 2) * (r - rad)
        cz = float(rng.uniform(ph + rz + 0.3 * (h - ph), h - rz))
        parts.append(Part(Ellipsoid((rad, rad * float(rng.uniform(0.8, 1.0)), rz), (float(cx), float(cy), cz)), leaves))
    return Assembly(parts)


def plant_stand(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.wood(rng) if rng.random() < 0.5 else mt.metal(rng, "metal_dark")
    t = 0.025
    parts = [box(m, -w / 2, w / 2, -d / 2, d / 2, h - t, h)]
    for x in (-w / 2, w / 2 - t):
        for y in (-d / 2, d / 2 - t):
            parts.append(box(m, x, x + t, y, y + t, 0.0, h - t))
    parts.append(box(m, -w / 2 + t, w / 2 - t, -d / 2 + t, d / 2 - t, h * 0.3, h * 0.3 + 0.02))
    return Assembly(parts, [Surface((0.0, 0.0, h), (w, d), 1.5)])


# ------------------------------------------------------------------------------------------------ wall things


def picture(size: Size, rng) -> Assembly:
    w, d, h = size
    frame = mt.wood(rng) if rng.random() < 0.5 else mt.painted(rng, "furniture_paint")
    f = float(rng.uniform(0.015, 0.045))
    y0, y1 = -d / 2, d / 2
    parts = [box(frame, -w / 2, w / 2, y0, y1, 0.0, f), box(frame, -w / 2, w / 2, y0, y1, h - f, h),
             box(frame, -w / 2, -w / 2 + f, y0, y1, f, h - f), box(frame, w / 2 - f, w / 2, y0, y1, f, h - f)]
    art = mt.picture(rng)
    if rng.random() < 0.4:
        m = min(w, h) * 0.1
        parts.append(box(mt.painted(rng, "ceramic"), -w / 2 + f, w / 2 - f, y0, y1 - 0.006, f, h - f))
        parts.append(box(art, -w / 2 + f + m, w / 2 - f - m, y1 - 0.006, y1 - 0.005, f + m, h - f - m))
    else:
        parts.append(box(art, -w / 2 + f, w / 2 - f, y0, y1 - 0.005, f, h - f))
    return Assembly(parts)


def wall_clock(size: Size, rng) -> Assembly:
    w, d, h = size
    dial = (0.96, 0.95, 0.92) if rng.random() < 0.7 else (0.15, 0.15, 0.16)
    rim = mt.pick(rng, str(rng.choice(["metal_dark", "wood_mid", "metal"])))
    face = mt.Material("clock", dial, rim, seed=int(rng.integers(1 << 30)))
    return Assembly([Part(cylinder(min(w, h) / 2, d, (0.0, 0.0, h / 2), "y"), face)])


def whiteboard(size: Size, rng) -> Assembly:
    w, d, h = size
    fr = mt.metal(rng)
    parts = [box(fr, -w / 2, w / 2, -d / 2, d / 2 - 0.005, 0.0, h),
             box(mt.Material("plain", (0.97, 0.97, 0.97), scale=0.2, contrast=0.02), -w / 2 + 0.02, w / 2 - 0.02,
                 d / 2 - 0.005, d / 2, 0.02, h - 0.02)]
    return Assembly(parts)


def wall_plate(size: Size, rng, holes: int = 0) -> Assembly:
    """Light switch (``holes`` = 0: a rocker) or wall socket (``holes`` = 2)."""
    w, d, h = size
    m = mt.plastic(rng, "ceramic")
    parts = [box(m, -w / 2, w / 2, -d / 2, d / 2 - 0.004, 0.0, h)]
    dark = mt.Material("plain", (0.1, 0.1, 0.1), contrast=0.0)
    if holes:
        for x in (-w * 0.18, w * 0.18):
            parts.append(box(dark, x - 0.005, x + 0.005, d / 2 - 0.004, d / 2, h / 2 - 0.005, h / 2 + 0.005))
    else:
        parts.append(box(m, -w * 0.25, w * 0.25, d / 2 - 0.004, d / 2, h * 0.2, h * 0.8))
    return Assembly(parts)


def switch(size: Size, rng) -> Assembly:
    return wall_plate(size, rng, 0)


def wall_plug(size: Size, rng) -> Assembly:
    return wall_plate(size, rng, 2)


def vent(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.plastic(rng, "ceramic")
    grille = mt.Material("stripes", m.color, mt.darker(m.color, 0.45), 0.025, 0.02, seed=2)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2 - 0.002, 0.0, h),
                     box(grille, -w / 2 + 0.015, w / 2 - 0.015, d / 2 - 0.002, d / 2, 0.015, h - 0.015)])


def ceiling_vent(size: Size, rng) -> Assembly:
    """Square grille on the ceiling, its face looking down (-Z)."""
    w, d, h = size
    m = mt.plastic(rng, "ceramic")
    grille = mt.Material("stripes", m.color, mt.darker(m.color, 0.45), 0.025, 0.02, seed=2)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.004, h),
                     box(grille, -w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.02, d / 2 - 0.02, 0.0, 0.004)])


def rack(size: Size, rng) -> Assembly:
    """Towel rail: two wall brackets and a bar at the top front."""
    w, d, h = size
    m = mt.metal(rng)
    r = 0.012
    return Assembly([box(m, -w / 2, -w / 2 + 0.03, -d / 2, d / 2, h - 0.04, h),
                     box(m, w / 2 - 0.03, w / 2, -d / 2, d / 2, h - 0.04, h),
                     hcyl(m, (0.0, d / 2 - r, h - 0.02), w - 0.06, r)])


def tissue_holder(size: Size, rng) -> Assembly:
    w, d, h = size
    paper = mt.Material("fabric", (0.96, 0.96, 0.94), scale=0.02, contrast=0.03)
    return Assembly([box(mt.metal(rng), -w / 2, w / 2, -d / 2, -d / 2 + 0.015, 0.0, h),
                     hcyl(paper, (0.0, (-d / 2 + 0.015 + d / 2) / 2, h / 2), w - 0.02, min(h / 2, (d - 0.015) / 2))])


def curtain(size: Size, rng) -> Assembly:
    """Rod and one hanging panel with folds (``size`` x = panel width); its back is at -Y."""
    w, d, h = size
    cloth = mt.fabric(rng, str(rng.choice(["fabric_neutral", "bedding", "fabric_color"])), 0.25)
    rod = mt.metal(rng, str(rng.choice(["metal", "metal_dark", "brass"])))
    amp = (d - 0.03) / 2
    sheet = Drape(w, h - 0.03, amp, float(rng.uniform(0.1, 0.16)), (0.0, -d / 2 + 0.03 + amp, 0.0))
    return Assembly([Part(sheet, cloth),
                     hcyl(rod, (0.0, -d / 2 + 0.015, h - 0.015), w, 0.012)])


def blinds(size: Size, rng) -> Assembly:
    """Roller/venetian blind over a window: head rail, slat sheet, bottom bar."""
    w, d, h = size
    c = mt.pick(rng, str(rng.choice(["ceramic", "wood_light", "fabric_neutral"])))
    slats = mt.Material("stripes", c, mt.darker(c, 0.7), 0.035, 0.02, seed=2)
    rail = mt.Material("plain", mt.darker(c, 0.9), scale=0.2, contrast=0.02)
    return Assembly([box(rail, -w / 2, w / 2, -d / 2, d / 2, h - 0.05, h),
                     box(slats, -w / 2 + 0.01, w / 2 - 0.01, -d / 2 + 0.005, d / 2 - 0.01, 0.03, h - 0.05),
                     box(rail, -w / 2 + 0.01, w / 2 - 0.01, -d / 2 + 0.005, d / 2 - 0.005, 0.0, 0.03)])


def tv(size: Size, rng, stand: bool = True) -> Assembly:
    """Flat TV; on a foot (``stand``) or flat against the wall. The screen faces +Y."""
    w, d, h = size
    frame = mt.Material("plain", (0.04, 0.04, 0.045), scale=0.2, contrast=0.02)
    scr = mt.screen(rng, on=rng.random() < 0.35)
    if stand:
        pd = 0.05
        z0 = 0.07
        parts = [box(frame, -w * 0.15, w * 0.15, -d / 2, d / 2, 0.0, 0.02),
                 box(frame, -0.03, 0.03, -0.03, 0.0, 0.02, z0 + 0.1),
                 box(frame, -w / 2, w / 2, -pd / 2, pd / 2 - 0.004, z0, h)]
        parts.append(box(scr, -w / 2 + 0.012, w / 2 - 0.012, pd / 2 - 0.004, pd / 2, z0 + 0.012, h - 0.012))
    else:
        parts = [box(frame, -w / 2, w / 2, -d / 2, d / 2 - 0.004, 0.0, h),
                 box(scr, -w / 2 + 0.012, w / 2 - 0.012, d / 2 - 0.004, d / 2, 0.012, h - 0.012)]
    return Assembly(parts)


def wall_tv(size: Size, rng) -> Assembly:
    return tv(size, rng, stand=False)


def pipe(size: Size, rng) -> Assembly:
    w, d, h = size
    return Assembly([cyl(mt.metal(rng), 0.0, 0.0, 0.0, h, min(w, d) / 2)])


#: kind -> Kind (lamps, plants, wall and ceiling things).
FIXTURES: dict[str, Kind] = {
    "floor_lamp": Kind("lamp", floor_lamp, ((0.35, 0.45), (0.35, 0.45), (1.4, 1.75))),
    "table_lamp": Kind("lamp", table_lamp, ((0.22, 0.35), (0.22, 0.35), (0.35, 0.55))),
    "ceiling_light": Kind("lamp", ceiling_light, ((0.3, 0.55), (0.3, 0.55), (0.08, 0.12))),
    "pendant_light": Kind("lamp", ceiling_light, ((0.3, 0.5), (0.3, 0.5), (0.6, 0.9))),
    "plant": Kind("indoor-plant", plant, ((0.4, 0.7), (0.4, 0.7), (0.6, 1.6))),
    "plant_stand": Kind("plant-stand", plant_stand, ((0.3, 0.4), (0.3, 0.4), (0.5, 0.8))),
    "picture": Kind("picture", picture, ((0.3, 1.2), (0.025, 0.04), (0.3, 0.9))),
    "wall_clock": Kind("clock", wall_clock, ((0.25, 0.4), (0.04, 0.05), (0.25, 0.4))),
    "whiteboard": Kind("panel", whiteboard, ((0.9, 1.8), (0.02, 0.03), (0.6, 1.2))),
    "switch": Kind("switch", switch, ((0.08, 0.09), (0.012, 0.015), (0.08, 0.09))),
    "wall_plug": Kind("wall-plug", wall_plug, ((0.08, 0.09), (0.015, 0.02), (0.08, 0.09))),
    "vent": Kind("vent", vent, ((0.3, 0.5), (0.02, 0.025), (0.15, 0.25))),
    "ceiling_vent": Kind("vent", ceiling_vent, ((0.25, 0.4), (0.25, 0.4), (0.02, 0.03))),
    "rack": Kind("rack", rack, ((0.5, 0.7), (0.08, 0.1), (0.06, 0.08))),
    "tissue_holder": Kind("tissue-paper", tissue_holder, ((0.14, 0.16), (0.12, 0.13), (0.11, 0.12))),
    "curtain": Kind("curtain", curtain, ((0.4, 0.7), (0.1, 0.14), (2.0, 2.6))),
    "blinds": Kind("blinds", blinds, ((0.8, 2.0), (0.04, 0.05), (0.8, 1.6))),
    "tv": Kind("tv-screen", tv, ((0.9, 1.5), (0.2, 0.25), (0.6, 0.95))),
    "wall_tv": Kind("tv-screen", wall_tv, ((0.9, 1.6), (0.04, 0.06), (0.55, 0.95))),
    "pipe": Kind("pipe", pipe, ((0.05, 0.08), (0.05, 0.08), (2.4, 2.4))),
}
