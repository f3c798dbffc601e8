"""Material choices: colour palettes and per-instance jitter, one factory per kind of stuff.

Every factory takes the object's ``numpy.random.Generator`` and returns a :class:`~.texture.Material`; the
colour is a palette entry with an HSV jitter, so two instances of one class differ while staying plausible.
"""

from __future__ import annotations

import colorsys
from dataclasses import replace

import numpy as np

from .texture import RGB, Material


def _hex(h: str) -> RGB:
    h = h.lstrip("#")
    return tuple(int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4))  # type: ignore[return-value]


def _pal(*codes: str) -> tuple[RGB, ...]:
    return tuple(_hex(c) for c in codes)


#: Named sRGB palettes (first pick, then jitter).
PALETTES: dict[str, tuple[RGB, ...]] = {
    "wood_light": _pal("#d8b98c", "#c9a77a", "#e0c59b", "#cfae82", "#bf9a6a"),
    "wood_mid": _pal("#a87b4f", "#9a6b40", "#b5835a", "#8f6a45", "#a06f48"),
    "wood_dark": _pal("#5e3f2a", "#4a3222", "#6b4a33", "#3f2c21", "#553a28"),
    "wall_paint": _pal("#efece6", "#e8e2d6", "#dfe3e3", "#ede4d3", "#d9dccf", "#e6ddd5", "#cfd8dc", "#f2efe9"),
    "accent_paint": _pal("#9fb4a2", "#c9b79c", "#a7b7c9", "#c7a6a0", "#b8b8aa", "#8e9fae"),
    "furniture_paint": _pal("#f4f4f2", "#e9e6df", "#2d2f33", "#6f7b86", "#b9c2b5", "#3e4a5b", "#d8cfc0"),
    "fabric_neutral": _pal("#8a8c8e", "#b3aa9a", "#6d6a66", "#c9c1b3", "#4f5b66", "#7b6e62", "#a39e97"),
    "fabric_color": _pal("#3f6e8c", "#8c3f45", "#5a7d4e", "#c9893a", "#6b4f8a", "#2f4f4f", "#b5651d", "#1f4e79"),
    "bedding": _pal("#f5f3ef", "#e6e9ef", "#dcd3c3", "#c5d1d8", "#e9d8d0", "#d6dccb"),
    "leather": _pal("#4a2e1f", "#2b2420", "#6a4632", "#7a5c44"),
    "metal": _pal("#b9bcbf", "#9da1a5", "#c8c9c5"),
    "metal_dark": _pal("#2e2f31", "#3b3c3f", "#1f2022"),
    "brass": _pal("#b08d57", "#a47c48"),
    "ceramic": _pal("#f4f4f1", "#eeeeea", "#f8f6f0"),
    "plastic": _pal("#e8e8e4", "#2a2a2a", "#c23b22", "#2b6cb0", "#3a9a5b", "#e0b23c", "#7a7a7a", "#f2f2f2"),
    "books": _pal("#8e2b2b", "#1f3f6e", "#2e5e3e", "#d9b44a", "#5a3e6e", "#c75b2a", "#202020", "#e8e0cc",
                  "#4f8fa8", "#a83e5e", "#6b6b3e", "#b0b8c0"),
    "greens": _pal("#3f6b2f", "#4e7d3a", "#2f5a2a", "#5c8a3f", "#39632f"),
    "pots": _pal("#b5643c", "#e8e4da", "#3b3b3b", "#7f8c8d", "#c4a484"),
    "stone": _pal("#e9e6e1", "#d9d4cc", "#3a3a3a", "#c8c0b2", "#f2f0ea"),
    "floor_tile": _pal("#d8d3c8", "#bfb8aa", "#e4e1da", "#9c9a94", "#cfc6b8"),
    "wall_tile": _pal("#f0f2f2", "#dfe8ea", "#e8e2d6", "#cfd9d6", "#f6f6f3"),
    "ceiling": _pal("#f7f6f3", "#f2f1ed", "#fbfaf7"),
    "rug": _pal("#8c3b30", "#2f4a6b", "#6b5b3e", "#4a6b5b", "#b38b59", "#5b3e4a", "#9aa0a6"),
    "cardboard": _pal("#c2a27a", "#b39068", "#d2b48c"),
    "glass_bottle": _pal("#2f5e3a", "#6b3b1f", "#cfd8d8", "#1e3b5a"),
    "art": _pal("#c0392b", "#2980b9", "#f1c40f", "#16a085", "#8e44ad", "#e67e22", "#2c3e50", "#d35400",
                "#27ae60", "#f5cba7"),
}


def jitter(rgb: RGB, rng: np.random.Generator, dh: float = 0.02, ds: float = 0.08, dv: float = 0.07) -> RGB:
    """``rgb`` with hue shifted by up to ``dh`` (turns), saturation by ``ds`` and value by ``dv`` (uniform)."""
    h, s, v = colorsys.rgb_to_hsv(*rgb)
    h = (h + rng.uniform(-dh, dh)) % 1.0
    s = float(np.clip(s + rng.uniform(-ds, ds), 0, 1))
    v = float(np.clip(v + rng.uniform(-dv, dv), 0, 1))
    return tuple(float(c) for c in colorsys.hsv_to_rgb(h, s, v))  # type: ignore[return-value]


def pick(rng: np.random.Generator, palette: str, **jit) -> RGB:
    """A jittered entry of ``PALETTES[palette]``."""
    options = PALETTES[palette]
    return jitter(options[int(rng.integers(len(options)))], rng, **jit)


def darker(rgb: RGB, f: float) -> RGB:
    return tuple(float(c) * f for c in rgb)  # type: ignore[return-value]


def shaded(m: Material, f: float) -> Material:
    """``m`` with its main colour scaled by ``f`` (a darker variant of the same material)."""
    return replace(m, color=darker(m.color, f))


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**31 - 1))


# ------------------------------------------------------------------------------------------------ factories


def wood(rng: np.random.Generator, tone: str | None = None) -> Material:
    """Natural wood with grain; ``tone`` one of light / mid / dark (random if None)."""
    tone = tone or str(rng.choice(["light", "mid", "dark"]))
    c = pick(rng, f"wood_{tone}")
    return Material("wood", c, darker(c, 0.72), float(rng.uniform(0.008, 0.02)), 0.1, seed=_seed(rng))


def floor_boards(rng: np.random.Generator) -> Material:
    tone = str(rng.choice(["light", "mid", "mid", "dark"]))
    c = pick(rng, f"wood_{tone}")
    return Material("planks", c, darker(c, 0.7), float(rng.uniform(0.12, 0.2)), 0.1, seed=_seed(rng))


def floor_tiles(rng: np.random.Generator) -> Material:
    c = pick(rng, "floor_tile")
    return Material("tiles", c, darker(c, 0.78), float(rng.choice([0.3, 0.4, 0.45, 0.6])), 0.04, seed=_seed(rng))


def wall_paint(rng: np.random.Generator, accent: bool = False) -> Material:
    c = pick(rng, "accent_paint" if accent else "wall_paint", ds=0.03, dv=0.03)
    board = (0.96, 0.96, 0.95) if rng.random() < 0.7 else pick(rng, "wood_mid")
    return Material("paint", c, board, 0.8, 0.025, seed=_seed(rng))


def bathroom_wall(rng: np.random.Generator) -> Material:
    return Material("wainscot", pick(rng, "wall_paint", ds=0.03, dv=0.03), pick(rng, "wall_tile", ds=0.03),
                    0.8, 0.02, seed=_seed(rng))


def ceiling_paint(rng: np.random.Generator) -> Material:
    return Material("plain", pick(rng, "ceiling", ds=0.01, dv=0.02), scale=1.0, contrast=0.015, seed=_seed(rng))


def painted(rng: np.random.Generator, palette: str = "furniture_paint", contrast: float = 0.03) -> Material:
    return Material("plain", pick(rng, palette), scale=0.3, contrast=contrast, seed=_seed(rng))


def fabric(rng: np.random.Generator, palette: str = "fabric_neutral", pattern_chance: float = 0.0) -> Material:
    """Upholstery / textile; with probability ``pattern_chance`` striped or plaid."""
    c = pick(rng, palette)
    if rng.random() < pattern_chance:
        c2 = pick(rng, "fabric_color" if palette != "fabric_color" else "bedding")
        kind = str(rng.choice(["stripes", "check"]))
        return Material(kind, c, c2, float(rng.uniform(0.05, 0.15)), 0.05, seed=_seed(rng))
    return Material("fabric", c, darker(c, 0.8), 0.05, 0.06, seed=_seed(rng))


def leather(rng: np.random.Generator) -> Material:
    return Material("plain", pick(rng, "leather"), scale=0.08, contrast=0.12, seed=_seed(rng))


def metal(rng: np.random.Generator, tone: str = "metal") -> Material:
    return Material("metal", pick(rng, tone, ds=0.02, dv=0.05), scale=0.1, contrast=0.05, seed=_seed(rng))


def ceramic(rng: np.random.Generator) -> Material:
    return Material("plain", pick(rng, "ceramic", ds=0.02, dv=0.02), scale=0.1, contrast=0.02, seed=_seed(rng))


def plastic(rng: np.random.Generator, palette: str = "plastic") -> Material:
    return Material("plain", pick(rng, palette), scale=0.1, contrast=0.03, seed=_seed(rng))


def stone(rng: np.random.Generator) -> Material:
    c = pick(rng, "stone", ds=0.03)
    vein = darker(c, 0.75) if sum(c) > 1.2 else tuple(min(1.0, x * 1.6 + 0.1) for x in c)
    return Material("marble", c, vein, 0.5, 0.06, seed=_seed(rng))


def glass(rng: np.random.Generator) -> Material:
    """Glass panes / shower walls: pale, slightly emissive so they read as bright."""
    return Material("plain", jitter((0.82, 0.9, 0.92), rng, ds=0.03), scale=0.3, contrast=0.03, emissive=0.3,
                    seed=_seed(rng))


def screen(rng: np.random.Generator, on: bool) -> Material:
    if on:
        return Material("screen", pick(rng, "art", ds=0.2), (0.1, 0.2, 0.4), emissive=0.9, seed=_seed(rng))
    return Material("screen", (0.05, 0.055, 0.06), emissive=0.0, seed=_seed(rng))


def glow(rng: np.random.Generator) -> Material:
    """Lit lamp shade / light panel."""
    return Material("plain", jitter((1.0, 0.96, 0.86), rng, ds=0.05, dv=0.02), scale=0.2, contrast=0.02,
                    emissive=0.85, seed=_seed(rng))


def foliage(rng: np.random.Generator) -> Material:
    c = pick(rng, "greens")
    return Material("foliage", c, jitter(darker(c, 0.6), rng), float(rng.uniform(0.03, 0.06)), 0.2, seed=_seed(rng))


def picture(rng: np.random.Generator) -> Material:
    if rng.random() < 0.5:
        return Material("painting", pick(rng, "art"), pick(rng, "art"), float(rng.uniform(0.08, 0.25)),
                        seed=_seed(rng))
    return Material("photo", jitter((0.45, 0.65, 0.9), rng), jitter((0.35, 0.5, 0.25), rng), seed=_seed(rng))


def book(rng: np.random.Generator) -> Material:
    return Material("book", pick(rng, "books"), jitter((0.93, 0.9, 0.82), rng, ds=0.03), 0.1, 0.05,
                    seed=_seed(rng))


def rug(rng: np.random.Generator) -> Material:
    c = pick(rng, "rug")
    return Material("carpet", c, pick(rng, "rug"), float(rng.uniform(0.08, 0.18)), 0.1, seed=_seed(rng))


def cardboard(rng: np.random.Generator) -> Material:
    return Material("plain", pick(rng, "cardboard"), scale=0.05, contrast=0.08, seed=_seed(rng))


def outside_view(rng: np.random.Generator) -> Material:
    frame = (0.95, 0.95, 0.94) if rng.random() < 0.7 else (0.2, 0.2, 0.22)
    return Material("window", jitter((0.62, 0.78, 0.95), rng, dh=0.02), frame, emissive=0.85, seed=_seed(rng))


def door_leaf(rng: np.random.Generator) -> Material:
    if rng.random() < 0.5:
        c = pick(rng, "wood_mid")
        return Material("door", c, darker(c, 0.6), 0.015, 0.1, seed=_seed(rng))
    c = pick(rng, "furniture_paint")
    return Material("door", c, darker(c, 0.75), 0.5, 0.02, seed=_seed(rng))


def with_pattern(m: Material, pattern: str, **changes) -> Material:
    """``m`` with another pattern (and any other field changed)."""
    return replace(m, pattern=pattern, **changes)
