"""Builders for small objects that sit on furniture (or on the floor): bedding, books, tableware, gadgets...

Same conventions as :mod:`.furniture` (object frame of :mod:`.assembly`, builders ``f(size, rng) -> Assembly``);
:data:`OBJECTS` registers them.
"""

from __future__ import annotations

import math

import numpy as np

from . import materials as mt
from .assembly import Assembly, Part, Surface, box, cyl, hcyl
from .fixtures import plant
from .furniture import Kind, Size
from .primitives import Ellipsoid, Lathe, RoundedBox, cylinder
from .texture import Material


def _vessel(rb: float, rt: float, h: float, wall: float, bottom: float, curve: float = 0.0,
            n: int = 1) -> tuple[tuple[float, float], ...]:
    """Profile of an open vessel (cup, bowl, bin, pot): outer wall up, rim, inner wall down to the floor.

    ``curve`` > 0 bows the wall outward (bowls); ``n`` extra points describe the bow.
    """
    pts = []
    for k in range(n + 1):
        s = k / n
        r = rb + (rt - rb) * (s if not curve else (1 - (1 - s) ** (1 + curve)))
        pts.append((r, h * s))
    outer = pts
    inner = [(max(r - wall, 0.003), max(z, bottom)) for r, z in reversed(outer)]
    inner[0] = (rt - wall, h)
    return tuple(outer + inner)


def pillow(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.fabric(rng, str(rng.choice(["bedding", "bedding", "fabric_color"])), 0.2)
    return Assembly([Part(RoundedBox((w, d, h * 0.7), h * 0.3, (0.0, 0.0, h * 0.35), bulge=h * 0.15), m)])


def cushion(size: Size, rng) -> Assembly:
    """Upright throw cushion: thin along Y."""
    w, d, h = size
    m = mt.fabric(rng, str(rng.choice(["fabric_color", "fabric_neutral"])), 0.4)
    return Assembly([Part(RoundedBox((w, d * 0.6, h), d * 0.28, (0.0, 0.0, h / 2), bulge=d * 0.2), m)])


def blanket(size: Size, rng, thick: bool = False) -> Assembly:
    """Cover lying on a mattress: a top sheet (``size[2]`` includes the drop down the sides) and side drapes.

    The top layer is 3 cm (blanket) or 8 cm (comforter) thick and reaches the object's top; the sides and the foot
    (+Y) hang down to z = 0.
    """
    w, l, h = size
    t = 0.08 if thick else 0.03
    m = mt.fabric(rng, str(rng.choice(["bedding", "fabric_color", "fabric_neutral"])), 0.35)
    top = Part(RoundedBox((w, l, t), t * 0.45, (0.0, 0.0, h - t / 2)), m) if thick else \
        box(m, -w / 2, w / 2, -l / 2, l / 2, h - t, h)
    s = 0.012
    return Assembly([top, box(m, -w / 2, -w / 2 + s, -l / 2, l / 2 - s, 0.0, h - t),
                     box(m, w / 2 - s, w / 2, -l / 2, l / 2 - s, 0.0, h - t),
                     box(m, -w / 2, w / 2, l / 2 - s, l / 2, 0.0, h - t)],
                    [Surface((0.0, 0.0, h), (w - 0.1, l - 0.1), 0.5)])


def comforter(size: Size, rng) -> Assembly:
    return blanket(size, rng, thick=True)


def book(size: Size, rng) -> Assembly:
    """Book standing on its bottom edge, spine facing +Y (``size`` = thickness, depth, height)."""
    w, d, h = size
    return Assembly([box(mt.book(rng), -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def book_lying(size: Size, rng) -> Assembly:
    """A book lying flat (spine along Y)."""
    w, d, h = size
    m = mt.book(rng)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def vase(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    m = mt.ceramic(rng) if rng.random() < 0.4 else mt.plastic(rng, str(rng.choice(["pots", "art", "glass_bottle"])))
    a, b, c = rng.uniform(0.5, 1.0, 3)
    prof = ((r * 0.6 * a, 0.0), (r, h * 0.35 * b + 0.05 * h), (r * 0.55 * c + 0.1 * r, h * 0.8), (r * 0.6, h),
            (r * 0.45, h), (r * 0.4, h * 0.85))
    return Assembly([Part(Lathe(prof, (0, 0, 0), (-1, 1)), m)])


def bottle(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    body = mt.plastic(rng, str(rng.choice(["glass_bottle", "plastic"])))
    neck = r * float(rng.uniform(0.3, 0.45))
    sh = float(rng.uniform(0.55, 0.7))
    prof = ((r, 0.0), (r, h * sh), (neck, h * (sh + 0.15)), (neck, h * 0.9))
    return Assembly([Part(Lathe(prof, (0, 0, 0), (-1, 1)), body),
                     cyl(mt.plastic(rng), 0, 0, h * 0.9, h, neck * 1.1)])


def cup(size: Size, rng) -> Assembly:
    w, d, h = size
    r = d / 2
    m = mt.ceramic(rng) if rng.random() < 0.5 else mt.plastic(rng, "art")
    prof = _vessel(r * 0.85, r, h, 0.004, 0.008)
    return Assembly([Part(Lathe(prof, (-(w - d) / 2, 0, 0), (-1, 1)), m),
                     box(m, -w / 2 + d - 0.004, w / 2, -0.005, 0.005, h * 0.25, h * 0.8)])


def bowl(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    m = mt.ceramic(rng) if rng.random() < 0.6 else mt.plastic(rng, "art")
    return Assembly([Part(Lathe(_vessel(r * 0.45, r, h, 0.005, 0.008, curve=1.5, n=4), (0, 0, 0), (-1, 1)), m)])


def plate(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    m = mt.ceramic(rng) if rng.random() < 0.7 else mt.plastic(rng, "art")
    prof = ((r * 0.6, 0.0), (r, h), (r * 0.85, h), (r * 0.6, h * 0.5))
    return Assembly([Part(Lathe(prof, (0, 0, 0), (-1, 1)), m)])


def candle(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    holder = mt.metal(rng, str(rng.choice(["brass", "metal"])))
    wax = mt.Material("plain", mt.jitter((0.95, 0.93, 0.86), rng), scale=0.05, contrast=0.02)
    return Assembly([cyl(holder, 0, 0, 0.0, 0.02, r), cyl(wax, 0, 0, 0.02, h, r * 0.45)])


def remote(size: Size, rng) -> Assembly:
    w, d, h = size
    m = Material("keys", (0.08, 0.08, 0.09), (0.3, 0.3, 0.32), 0.012)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def tablet(size: Size, rng) -> Assembly:
    w, d, h = size
    case = mt.Material("plain", (0.12, 0.12, 0.13), scale=0.1, contrast=0.02)
    scr = mt.screen(rng, on=rng.random() < 0.5)
    return Assembly([box(case, -w / 2, w / 2, -d / 2, d / 2, 0.0, h - 0.001),
                     box(scr, -w / 2 + 0.006, w / 2 - 0.006, -d / 2 + 0.006, d / 2 - 0.006, h - 0.001, h)])


def laptop(size: Size, rng) -> Assembly:
    """Open laptop: base with keyboard, lid upright at the back (screen facing +Y)."""
    w, d, h = size
    shell = mt.metal(rng, str(rng.choice(["metal", "metal_dark"])))
    keys = Material("keys", shell.color, (0.1, 0.1, 0.1), 0.018)
    scr = mt.screen(rng, on=True)
    return Assembly([box(keys, -w / 2, w / 2, -d / 2 + 0.01, d / 2, 0.0, 0.018),
                     box(shell, -w / 2, w / 2, -d / 2, -d / 2 + 0.008, 0.0, h),
                     box(scr, -w / 2 + 0.01, w / 2 - 0.01, -d / 2 + 0.008, -d / 2 + 0.01, 0.03, h - 0.01)])


def monitor(size: Size, rng) -> Assembly:
    w, d, h = size
    dark = mt.Material("plain", (0.05, 0.05, 0.055), scale=0.2, contrast=0.02)
    scr = mt.screen(rng, on=rng.random() < 0.7)
    ph = w * 0.6
    return Assembly([box(dark, -0.12, 0.12, -d / 2, d / 2, 0.0, 0.015),
                     box(dark, -0.025, 0.025, -d / 2 + 0.02, -d / 2 + 0.04, 0.015, h - ph * 0.5),
                     box(dark, -w / 2, w / 2, -d / 2 + 0.04, -d / 2 + 0.065, h - ph, h),
                     box(scr, -w / 2 + 0.01, w / 2 - 0.01, -d / 2 + 0.065, -d / 2 + 0.067, h - ph + 0.01, h - 0.01)])


def keyboard(size: Size, rng) -> Assembly:
    w, d, h = size
    dark = rng.random() < 0.6
    body = (0.1, 0.1, 0.11) if dark else (0.88, 0.88, 0.87)
    keys = (0.22, 0.22, 0.24) if dark else (0.97, 0.97, 0.97)
    return Assembly([box(Material("keys", body, keys, 0.019), -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def mouse(size: Size, rng) -> Assembly:
    w, d, h = size
    return Assembly([Part(Ellipsoid((w / 2, d / 2, h / 2), (0.0, 0.0, h / 2)), mt.plastic(rng))])


def organizer(size: Size, rng) -> Assembly:
    """Pen cup with a few pens sticking out."""
    w, d, h = size
    m = mt.plastic(rng) if rng.random() < 0.5 else mt.metal(rng, "metal_dark")
    r = min(w, d) / 2
    hc = h * 0.6
    parts = [Part(Lathe(_vessel(r, r, hc, 0.003, 0.006), (0, 0, 0), (-1, 1)), m)]
    for k in range(int(rng.integers(2, 5))):
        a = rng.uniform(0, 2 * np.pi)
        rr = rng.uniform(0, r * 0.5)
        parts.append(cyl(mt.plastic(rng), rr * math.cos(a), rr * math.sin(a), 0.006, h, 0.004))
    return Assembly(parts)


def storage_box(size: Size, rng) -> Assembly:
    w, d, h = size
    if rng.random() < 0.5:
        m = mt.cardboard(rng)
        tape = mt.Material("plain", mt.darker(m.color, 0.85), scale=0.1, contrast=0.02)
        return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, h - 0.001),
                         box(tape, -w / 2, w / 2, -0.025, 0.025, h - 0.001, h)])
    m = mt.plastic(rng) if rng.random() < 0.5 else mt.fabric(rng, "fabric_color")
    lid = mt.shaded(m, 0.85)
    return Assembly([box(m, -w / 2 + 0.005, w / 2 - 0.005, -d / 2 + 0.005, d / 2 - 0.005, 0.0, h - 0.02),
                     box(lid, -w / 2, w / 2, -d / 2, d / 2, h - 0.02, h)])


def basket(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    c = mt.pick(rng, str(rng.choice(["wood_light", "wood_mid", "fabric_neutral"])))
    wicker = Material("check", c, mt.darker(c, 0.7), 0.02, 0.1, seed=int(rng.integers(1 << 30)))
    return Assembly([Part(Lathe(_vessel(r * 0.85, r, h, 0.01, 0.02), (0, 0, 0), (-1, 1)), wicker)])


def bin_(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    m = mt.plastic(rng) if rng.random() < 0.5 else mt.metal(rng, str(rng.choice(["metal", "metal_dark"])))
    if rng.random() < 0.5:
        return Assembly([Part(Lathe(_vessel(r * 0.8, r, h, 0.006, 0.015), (0, 0, 0), (-1, 1)), m)])
    return Assembly([Part(Lathe(((r * 0.9, 0.0), (r, h * 0.9), (r * 0.6, h), (0.3 * r, h)), (0, 0, 0), (-1, 1)), m)])


def knife_block(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.wood(rng) if rng.random() < 0.6 else mt.plastic(rng)
    handle = mt.Material("plain", (0.08, 0.08, 0.08), scale=0.05, contrast=0.02)
    hb = h - 0.06
    parts = [box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, hb)]
    for k in range(int(rng.integers(3, 6))):
        x = -w / 2 + 0.02 + (w - 0.04) * rng.random()
        y = -d / 2 + 0.02 + (d - 0.04) * rng.random()
        parts.append(box(handle, x - 0.008, x + 0.008, y - 0.006, y + 0.006, hb, h))
    return Assembly(parts)


def utensil_holder(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    m = mt.ceramic(rng) if rng.random() < 0.5 else mt.metal(rng)
    hc = h * 0.55
    parts = [Part(Lathe(_vessel(r, r, hc, 0.004, 0.008), (0, 0, 0), (-1, 1)), m)]
    tools = mt.Material("plain", (0.12, 0.12, 0.12), scale=0.05, contrast=0.02)
    for k in range(int(rng.integers(3, 6))):
        a = rng.uniform(0, 2 * np.pi)
        rr = rng.uniform(0, r * 0.55)
        x, y = rr * math.cos(a), rr * math.sin(a)
        top = float(rng.uniform(0.8, 1.0)) * h
        parts.append(cyl(tools, x, y, 0.008, top - 0.03, 0.005))
        parts.append(box(tools if rng.random() < 0.5 else mt.wood(rng), x - 0.02, x + 0.02, y - 0.004, y + 0.004,
                         top - 0.05, top))
    return Assembly(parts)


def kitchen_utensil(size: Size, rng) -> Assembly:
    """Spatula / ladle lying on the counter, along X."""
    w, d, h = size
    m = mt.wood(rng) if rng.random() < 0.5 else mt.plastic(rng, "plastic")
    return Assembly([box(m, -w / 2, w / 2 - 0.08, -0.008, 0.008, 0.0, h * 0.6),
                     box(m, w / 2 - 0.08, w / 2, -d / 2, d / 2, 0.0, h)])


def chopping_board(size: Size, rng) -> Assembly:
    w, d, h = size
    return Assembly([box(mt.wood(rng, "light"), -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def pan(size: Size, rng) -> Assembly:
    """Frying pan: shallow vessel and a handle along +X."""
    w, d, h = size
    r = d / 2
    m = mt.metal(rng, "metal_dark")
    cx = -w / 2 + r
    return Assembly([Part(Lathe(_vessel(r * 0.85, r, h, 0.004, 0.006), (cx, 0, 0), (-1, 1)), m),
                     box(mt.Material("plain", (0.07, 0.07, 0.07)), cx + r - 0.005, w / 2, -0.012, 0.012,
                         h - 0.02, h - 0.005)])


def pot(size: Size, rng) -> Assembly:
    """Cooking pot with lid and two side handles."""
    w, d, h = size
    r = d / 2
    m = mt.metal(rng, str(rng.choice(["metal", "metal_dark"])))
    parts = [cyl(m, 0, 0, 0.0, h - 0.02, r * 0.98), cyl(m, 0, 0, h - 0.02, h - 0.01, r),
             cyl(mt.Material("plain", (0.07, 0.07, 0.07)), 0, 0, h - 0.01, h, 0.015)]
    for x0, x1 in ((-w / 2, -r + 0.002), (r - 0.002, w / 2)):
        parts.append(box(m, x0, x1, -0.02, 0.02, h - 0.05, h - 0.035))
    return Assembly(parts)


def microwave(size: Size, rng) -> Assembly:
    w, d, h = size
    body = mt.metal(rng) if rng.random() < 0.5 else mt.painted(rng, "plastic")
    glass = mt.Material("plain", (0.08, 0.08, 0.09), scale=0.1, contrast=0.02)
    panel = mt.Material("keys", mt.darker(body.color, 0.8), (0.2, 0.2, 0.2), 0.02)
    return Assembly([box(body, -w / 2, w / 2, -d / 2, d / 2 - 0.003, 0.0, h),
                     box(glass, -w / 2 + 0.03, w / 2 - 0.15, d / 2 - 0.003, d / 2, 0.04, h - 0.04),
                     box(panel, w / 2 - 0.13, w / 2 - 0.02, d / 2 - 0.003, d / 2, 0.04, h - 0.04)])


def small_appliance(size: Size, rng) -> Assembly:
    """Kettle, toaster or coffee machine."""
    w, d, h = size
    m = mt.plastic(rng) if rng.random() < 0.5 else mt.metal(rng)
    dark = mt.Material("plain", (0.07, 0.07, 0.07), scale=0.1, contrast=0.02)
    kind = int(rng.integers(3))
    r = min(w, d) / 2
    if kind == 0:  # kettle
        return Assembly([cyl(dark, 0, 0, 0.0, 0.02, r), cyl(m, 0, 0, 0.02, h * 0.85, r * 0.9, top_r=r * 0.7),
                         cyl(dark, 0, 0, h * 0.85, h * 0.9, r * 0.3), box(dark, -0.01, 0.01, -r, -r * 0.6, h * 0.3, h)])
    if kind == 1:  # toaster
        return Assembly([Part(RoundedBox((w, d, h), 0.03, (0.0, 0.0, h / 2)), m),
                         box(dark, -w / 2 + 0.03, w / 2 - 0.03, -0.035, -0.015, h - 0.001, h),
                         box(dark, -w / 2 + 0.03, w / 2 - 0.03, 0.015, 0.035, h - 0.001, h)])
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2 - 0.1, 0.0, h),
                     box(m, -w / 2, w / 2, d / 2 - 0.1, d / 2, h - 0.08, h),
                     box(dark, -w / 2 + 0.02, w / 2 - 0.02, d / 2 - 0.1, d / 2 - 0.02, 0.0, 0.02),
                     cyl(mt.ceramic(rng), 0, d / 2 - 0.06, 0.02, 0.1, 0.035)])


def paper_towel(size: Size, rng) -> Assembly:
    w, d, h = size
    r = min(w, d) / 2
    paper = mt.Material("fabric", (0.97, 0.97, 0.95), scale=0.02, contrast=0.03)
    stand = mt.metal(rng)
    return Assembly([cyl(stand, 0, 0, 0.0, 0.015, r), cyl(paper, 0, 0, 0.015, h - 0.01, r * 0.9),
                     cyl(stand, 0, 0, h - 0.01, h, 0.012)])


def kitchen_sink(size: Size, rng) -> Assembly:
    """Stainless sink bowl sitting on the countertop: rim walls and a floor."""
    w, d, h = size
    m = mt.metal(rng)
    fl = mt.shaded(m, 0.8)
    t = 0.03
    return Assembly([box(fl, -w / 2 + t, w / 2 - t, -d / 2 + t, d / 2 - t, 0.0, 0.006),
                     box(m, -w / 2, w / 2, -d / 2, -d / 2 + t, 0.0, h), box(m, -w / 2, w / 2, d / 2 - t, d / 2, 0.0, h),
                     box(m, -w / 2, -w / 2 + t, -d / 2 + t, d / 2 - t, 0.0, h),
                     box(m, w / 2 - t, w / 2, -d / 2 + t, d / 2 - t, 0.0, h)])


def vessel_sink(size: Size, rng) -> Assembly:
    """Bathroom basin sitting on a vanity top."""
    w, d, h = size
    r = min(w, d) / 2
    return Assembly([Part(Lathe(_vessel(r * 0.5, r, h, 0.008, 0.015, curve=1.0, n=4), (0, 0, 0), (-1, 1)),
                          mt.ceramic(rng))])


def faucet(size: Size, rng) -> Assembly:
    """Tap: base, riser and a spout reaching toward +Y."""
    w, d, h = size
    m = mt.metal(rng, str(rng.choice(["metal", "metal", "brass", "metal_dark"])))
    y0 = -d / 2 + 0.025
    return Assembly([cyl(m, 0, y0, 0.0, 0.03, 0.025), cyl(m, 0, y0, 0.03, h - 0.012, 0.012),
                     hcyl(m, (0.0, (y0 + d / 2) / 2, h - 0.012), d / 2 - y0, 0.012, "y"),
                     box(m, -w / 2, -0.012, y0 - 0.006, y0 + 0.006, h * 0.5, h * 0.5 + 0.012)])


def cooktop(size: Size, rng) -> Assembly:
    w, d, h = size
    m = Material("cooktop", (0.06, 0.06, 0.065), (0.3, 0.3, 0.32), 0.1)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, h)], [Surface((0.0, 0.0, h), (w, d), 0.5)])


def tissue_box(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.plastic(rng, "art")
    tissue = Material("fabric", (0.98, 0.98, 0.97), scale=0.02, contrast=0.02)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, h - 0.03),
                     Part(RoundedBox((w * 0.3, d * 0.5, 0.03), 0.01, (0.0, 0.0, h - 0.015)), tissue)])


def toothbrush(size: Size, rng) -> Assembly:
    """Toothbrushes standing in a cup."""
    w, d, h = size
    r = min(w, d) / 2
    parts = [Part(Lathe(_vessel(r, r, h * 0.5, 0.003, 0.006), (0, 0, 0), (-1, 1)), mt.plastic(rng))]
    for k in range(int(rng.integers(1, 3))):
        x = (k - 0.5) * r * 0.6
        parts.append(box(mt.plastic(rng), x - 0.005, x + 0.005, -0.004, 0.004, 0.006, h))
    return Assembly(parts)


def sculpture(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.ceramic(rng) if rng.random() < 0.5 else mt.metal(rng, str(rng.choice(["brass", "metal_dark"])))
    r = min(w, d) / 2
    return Assembly([box(mt.wood(rng, "dark"), -w / 2, w / 2, -d / 2, d / 2, 0.0, 0.03),
                     Part(Ellipsoid((r * 0.6, r * 0.6, (h - 0.03) * 0.3), (0, 0, 0.03 + (h - 0.03) * 0.3)), m),
                     Part(Ellipsoid((r * 0.4, r * 0.4, (h - 0.03) * 0.2), (0, 0, 0.03 + (h - 0.03) * 0.8)), m)])


def coaster(size: Size, rng) -> Assembly:
    w, d, h = size
    return Assembly([cyl(mt.wood(rng) if rng.random() < 0.5 else mt.painted(rng, "art"), 0, 0, 0.0, h, min(w, d) / 2)])


def table_runner(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.fabric(rng, "fabric_color", 0.6)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def folded_cloth(size: Size, rng) -> Assembly:
    """Folded towel / clothes: a soft stack."""
    w, d, h = size
    m = mt.fabric(rng, str(rng.choice(["fabric_color", "bedding", "fabric_neutral"])), 0.4)
    return Assembly([Part(RoundedBox((w, d, h), min(h / 2, 0.02), (0.0, 0.0, h / 2)), m)])


def hanging_towel(size: Size, rng) -> Assembly:
    """Towel hanging over a rail: a thick soft sheet."""
    w, d, h = size
    m = mt.fabric(rng, str(rng.choice(["fabric_color", "bedding"])), 0.5)
    return Assembly([Part(RoundedBox((w, d, h), d * 0.45, (0.0, 0.0, h / 2)), m)])


def shoes(size: Size, rng) -> Assembly:
    """A pair of shoes side by side, toes to +Y."""
    w, d, h = size
    m = mt.leather(rng) if rng.random() < 0.5 else mt.fabric(rng, "fabric_color")
    sole = Material("plain", (0.9, 0.9, 0.88) if rng.random() < 0.5 else (0.1, 0.1, 0.1), scale=0.1, contrast=0.02)
    sw = w / 2 - 0.01
    parts = []
    for x in (-w / 2 + sw / 2, w / 2 - sw / 2):
        parts.append(box(sole, x - sw / 2, x + sw / 2, -d / 2, d / 2, 0.0, 0.02))
        parts.append(Part(RoundedBox((sw * 0.95, d * 0.95, h - 0.02), min(sw * 0.4, (h - 0.02) * 0.45),
                                     (x, 0.0, 0.02 + (h - 0.02) / 2)), m))
    return Assembly(parts)


def bag(size: Size, rng) -> Assembly:
    """Backpack / handbag: soft body and a strap loop."""
    w, d, h = size
    m = mt.leather(rng) if rng.random() < 0.4 else mt.fabric(rng, "fabric_color")
    return Assembly([Part(RoundedBox((w, d, h * 0.75), min(d * 0.4, 0.05), (0.0, 0.0, h * 0.375), bulge=d * 0.1), m),
                     box(m, -w * 0.3, -w * 0.3 + 0.02, -0.01, 0.01, h * 0.75, h),
                     box(m, w * 0.3 - 0.02, w * 0.3, -0.01, 0.01, h * 0.75, h),
                     box(m, -w * 0.3, w * 0.3, -0.01, 0.01, h - 0.02, h)])


def ball(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.plastic(rng, "art")
    return Assembly([Part(Ellipsoid((w / 2, d / 2, h / 2), (0.0, 0.0, h / 2)), m)])


def beanbag(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.fabric(rng, "fabric_color")
    return Assembly([Part(RoundedBox((w, d, h), min(w, d, h) * 0.45, (0.0, 0.0, h / 2), bulge=h * 0.1), m)])


def rug(size: Size, rng) -> Assembly:
    w, d, h = size
    return Assembly([box(mt.rug(rng), -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def mat(size: Size, rng) -> Assembly:
    w, d, h = size
    m = mt.fabric(rng, str(rng.choice(["fabric_color", "fabric_neutral"])), 0.6)
    return Assembly([box(m, -w / 2, w / 2, -d / 2, d / 2, 0.0, h)])


def alarm_clock(size: Size, rng) -> Assembly:
    """Bedside clock: a small block with a dial on its front (+Y)."""
    w, d, h = size
    body = mt.plastic(rng)
    face = Material("clock", (0.95, 0.95, 0.92), body.color, seed=int(rng.integers(1 << 30)))
    r = min(w, h) / 2 - 0.005
    return Assembly([box(body, -w / 2, w / 2, -d / 2, d / 2 - 0.004, 0.0, h),
                     Part(cylinder(r, 0.004, (0.0, d / 2 - 0.002, h / 2), "y"), face)])


def phone(size: Size, rng) -> Assembly:
    return tablet(size, rng)


#: kind -> Kind (small objects).
OBJECTS: dict[str, Kind] = {
    "pillow": Kind("pillow", pillow, ((0.5, 0.7), (0.35, 0.45), (0.12, 0.18))),
    "cushion": Kind("cushion", cushion, ((0.35, 0.5), (0.12, 0.18), (0.35, 0.48))),
    "blanket": Kind("blanket", blanket, ((1.0, 1.8), (1.0, 1.6), (0.2, 0.3))),
    "comforter": Kind("comforter", comforter, ((1.0, 1.8), (1.0, 1.6), (0.2, 0.3))),
    "book": Kind("book", book, ((0.015, 0.05), (0.13, 0.22), (0.18, 0.3))),
    "book_lying": Kind("book", book_lying, ((0.14, 0.22), (0.2, 0.3), (0.015, 0.05))),
    "vase": Kind("vase", vase, ((0.1, 0.22), (0.1, 0.22), (0.15, 0.4))),
    "bottle": Kind("bottle", bottle, ((0.06, 0.09), (0.06, 0.09), (0.2, 0.32))),
    "cup": Kind("cup", cup, ((0.1, 0.11), (0.075, 0.085), (0.08, 0.11))),
    "bowl": Kind("bowl", bowl, ((0.14, 0.25), (0.14, 0.25), (0.06, 0.1))),
    "plate": Kind("plate", plate, ((0.22, 0.28), (0.22, 0.28), (0.02, 0.025))),
    "candle": Kind("candle", candle, ((0.06, 0.09), (0.06, 0.09), (0.12, 0.25))),
    "remote_control": Kind("remote-control", remote, ((0.045, 0.055), (0.16, 0.2), (0.018, 0.022))),
    "tablet": Kind("tablet", tablet, ((0.17, 0.19), (0.24, 0.26), (0.008, 0.01))),
    "phone": Kind("phone", phone, ((0.07, 0.078), (0.14, 0.16), (0.008, 0.01))),
    "laptop": Kind("laptop", laptop, ((0.3, 0.36), (0.22, 0.25), (0.2, 0.24))),
    "monitor": Kind("monitor", monitor, ((0.5, 0.7), (0.18, 0.22), (0.42, 0.52))),
    "keyboard": Kind("computer-keyboard", keyboard, ((0.36, 0.44), (0.12, 0.15), (0.02, 0.03))),
    "mouse": Kind("mouse", mouse, ((0.06, 0.065), (0.1, 0.11), (0.03, 0.035))),
    "desk_organizer": Kind("desk-organizer", organizer, ((0.08, 0.1), (0.08, 0.1), (0.15, 0.2))),
    "box": Kind("box", storage_box, ((0.2, 0.45), (0.2, 0.35), (0.12, 0.3))),
    "basket": Kind("basket", basket, ((0.25, 0.45), (0.25, 0.45), (0.2, 0.4))),
    "bin": Kind("bin", bin_, ((0.22, 0.32), (0.22, 0.32), (0.3, 0.45))),
    "knife_block": Kind("knife-block", knife_block, ((0.1, 0.14), (0.15, 0.2), (0.22, 0.28))),
    "utensil_holder": Kind("utensil-holder", utensil_holder, ((0.1, 0.13), (0.1, 0.13), (0.25, 0.33))),
    "kitchen_utensil": Kind("kitchen-utensil", kitchen_utensil, ((0.28, 0.34), (0.06, 0.08), (0.015, 0.02))),
    "chopping_board": Kind("chopping-board", chopping_board, ((0.3, 0.45), (0.2, 0.3), (0.015, 0.025))),
    "pan": Kind("pan", pan, ((0.4, 0.48), (0.24, 0.28), (0.05, 0.06))),
    "pot": Kind("pot", pot, ((0.26, 0.32), (0.18, 0.22), (0.14, 0.2))),
    "microwave": Kind("microwave", microwave, ((0.45, 0.52), (0.35, 0.4), (0.26, 0.3))),
    "small_appliance": Kind("small-appliance", small_appliance, ((0.18, 0.28), (0.18, 0.3), (0.2, 0.35))),
    "paper_towel": Kind("paper-towel", paper_towel, ((0.13, 0.15), (0.13, 0.15), (0.3, 0.34))),
    "kitchen_sink": Kind("sink", kitchen_sink, ((0.5, 0.8), (0.42, 0.48), (0.04, 0.06))),
    "vessel_sink": Kind("sink", vessel_sink, ((0.36, 0.45), (0.36, 0.45), (0.12, 0.16))),
    "faucet": Kind("faucet", faucet, ((0.06, 0.1), (0.15, 0.22), (0.2, 0.32))),
    "cooktop": Kind("cooktop", cooktop, ((0.55, 0.75), (0.48, 0.52), (0.008, 0.01))),
    "tissue_box": Kind("tissue-paper", tissue_box, ((0.22, 0.25), (0.11, 0.13), (0.09, 0.12))),
    "toothbrush": Kind("toothbrush", toothbrush, ((0.07, 0.08), (0.07, 0.08), (0.17, 0.2))),
    "sculpture": Kind("sculpture", sculpture, ((0.1, 0.2), (0.1, 0.2), (0.2, 0.4))),
    "coaster": Kind("coaster", coaster, ((0.09, 0.1), (0.09, 0.1), (0.005, 0.008))),
    "table_runner": Kind("table-runner", table_runner, ((0.8, 1.6), (0.3, 0.4), (0.003, 0.004))),
    "clothing": Kind("clothing", folded_cloth, ((0.3, 0.4), (0.25, 0.35), (0.04, 0.1))),
    "towel": Kind("towel", folded_cloth, ((0.3, 0.4), (0.2, 0.3), (0.05, 0.1))),
    "hanging_towel": Kind("towel", hanging_towel, ((0.4, 0.6), (0.03, 0.04), (0.4, 0.6))),
    "shoes": Kind("shoe", shoes, ((0.22, 0.26), (0.26, 0.3), (0.08, 0.12))),
    "backpack": Kind("backpack", bag, ((0.28, 0.34), (0.15, 0.2), (0.4, 0.48))),
    "handbag": Kind("handbag", bag, ((0.28, 0.36), (0.1, 0.14), (0.22, 0.3))),
    "exercise_ball": Kind("exercise-ball", ball, ((0.55, 0.65), (0.55, 0.65), (0.55, 0.65))),
    "beanbag": Kind("beanbag", beanbag, ((0.7, 0.9), (0.7, 0.9), (0.5, 0.65))),
    "rug": Kind("rug", rug, ((1.4, 3.0), (1.0, 2.2), (0.008, 0.012))),
    "mat": Kind("mat", mat, ((0.5, 0.9), (0.4, 0.6), (0.008, 0.012))),
    "alarm_clock": Kind("clock", alarm_clock, ((0.1, 0.14), (0.05, 0.07), (0.08, 0.11))),
    "table_plant": Kind("indoor-plant", plant, ((0.15, 0.28), (0.15, 0.28), (0.2, 0.45))),
}
