"""Procedural surface colour: hash-based value noise and the per-material patterns.

Colours are sRGB in [0, 1] as float arrays ``(N, 3)``. Patterns are evaluated per vertex on a part's *local*
coordinates (:attr:`.primitives.QuadMesh.local`, metres), so a pattern moves with its object. Vertex colours can
only show detail down to the mesh's cell size: every thin feature (grout, seams, frame lines) is widened to about
half a cell so it shows as a soft line instead of aliasing.

Everything here is a pure function of its inputs (noise seeds are explicit), so output is bit-reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Material:
    """Appearance of one part.

    Fields:
        pattern:  name of a pattern in :data:`PATTERNS`.
        color:    main sRGB colour in [0, 1].
        color2:   secondary colour (grain, grout, stripes, frame...), sRGB in [0, 1].
        scale:    characteristic pattern size, metres (tile edge, stripe width, ring spacing...).
        contrast: strength of the noise variation, 0..1.
        emissive: 0 = fully lit by the baked lighting, 1 = self-lit (screens, lamp shades, the view outside).
        seed:     noise seed for this instance.
    """

    pattern: str
    color: RGB
    color2: RGB = (0.0, 0.0, 0.0)
    scale: float = 0.2
    contrast: float = 0.08
    emissive: float = 0.0
    seed: int = 0


# ------------------------------------------------------------------------------------------------ noise

_M1, _M2, _M3 = np.uint32(0x8DA6B343), np.uint32(0xD8163841), np.uint32(0xCB1AB31F)


def _hash(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int) -> np.ndarray:
    """Integer lattice hash -> float64 in [0, 1); arrays of any (matching) shape."""
    h = (ix.astype(np.int64).astype(np.uint32) * _M1) ^ (iy.astype(np.int64).astype(np.uint32) * _M2)
    h ^= iz.astype(np.int64).astype(np.uint32) * _M3
    h ^= np.uint32((seed * 0x9E3779B9) & 0xFFFFFFFF)
    h ^= h >> np.uint32(16)
    h *= np.uint32(0x7FEB352D)
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x846CA68B)
    h ^= h >> np.uint32(16)
    return h.astype(np.float64) / 4294967296.0


def cell_hash(idx: np.ndarray, seed: int) -> np.ndarray:
    """Hash of integer cell indices ``idx`` (N, k), k <= 3 -> (N,) in [0, 1)."""
    idx = np.asarray(idx)
    cols = [idx[:, k] if k < idx.shape[1] else np.zeros(len(idx), np.int64) for k in range(3)]
    return _hash(*cols, seed)


def value_noise(p: np.ndarray, freq: float | np.ndarray, seed: int) -> np.ndarray:
    """Smooth 3-D value noise in [0, 1] at points ``p`` (N, 3) metres, ``freq`` cycles per metre (scalar or (3,))."""
    q = p * freq
    i = np.floor(q)
    f = q - i
    f = f * f * (3 - 2 * f)
    i = i.astype(np.int64)
    out = np.zeros(len(p))
    for dx in (0, 1):
        wx = f[:, 0] if dx else 1 - f[:, 0]
        for dy in (0, 1):
            wy = f[:, 1] if dy else 1 - f[:, 1]
            for dz in (0, 1):
                wz = f[:, 2] if dz else 1 - f[:, 2]
                out += wx * wy * wz * _hash(i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz, seed)
    return out


def fbm(p: np.ndarray, freq: float | np.ndarray, seed: int, octaves: int = 3) -> np.ndarray:
    """Fractal sum of ``octaves`` value-noise layers, normalised to [0, 1]; (N, 3) -> (N,)."""
    total, amp, norm = np.zeros(len(p)), 1.0, 0.0
    for o in range(octaves):
        total += amp * value_noise(p, np.asarray(freq) * 2.0**o, seed + 7919 * o)
        norm += amp
        amp *= 0.5
    return total / norm


# ------------------------------------------------------------------------------------------------ helpers


def _mix(a, b, t: np.ndarray) -> np.ndarray:
    """Per-point blend of colours ``a``, ``b`` ((3,) or (N, 3)) by ``t`` (N,)."""
    t = np.clip(t, 0.0, 1.0)[:, None]
    return np.asarray(a, float) * (1 - t) + np.asarray(b, float) * t


def _smooth(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / max(e1 - e0, 1e-9), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _line(d: np.ndarray, width: float, cell: float) -> np.ndarray:
    """1 on a line where distance ``d`` < ``width``, fading out over half a cell (anti-aliased)."""
    w = max(width, 0.35 * cell)
    return 1.0 - _smooth(w * 0.5, w, d)


def _planar_uv(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(N, 2) coordinates in the plane across each point's dominant normal axis (box-style projection)."""
    axis = np.argmax(np.abs(n), axis=1)
    uv = np.where((axis == 0)[:, None], p[:, [1, 2]], np.where((axis == 1)[:, None], p[:, [0, 2]], p[:, [0, 1]]))
    return uv


def _face_uv(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a flat-ish part: coordinates along its two largest extents (u horizontal-ish, v), and those extents.

    Returns ``(u, v, extent)`` with u, v (N,) in metres from the part's low corner and extent (2,) metres.
    If Z is one of the two largest axes it becomes ``v`` (so "up" in a picture or door is up).
    """
    ext = hi - lo
    order = np.argsort(-ext, kind="stable")[:2]
    if 2 in order:
        a, b = [k for k in order if k != 2][0], 2
    else:
        a, b = sorted(order)
    return p[:, a] - lo[a], p[:, b] - lo[b], np.array([ext[a], ext[b]])


def _shade(c: np.ndarray, f: np.ndarray) -> np.ndarray:
    return c * f[:, None]


# ------------------------------------------------------------------------------------------------ patterns
# Each: (p (N,3) local m, n (N,3) local normals, lo (3,), hi (3,), material, cell m) -> (N, 3) sRGB.


def _plain(p, n, lo, hi, m: Material, cell):
    v = fbm(p, 1.0 / m.scale, m.seed)
    return _shade(np.tile(np.asarray(m.color, float), (len(p), 1)), 1 + m.contrast * (2 * v - 1))


def _paint(p, n, lo, hi, m: Material, cell):
    """Wall paint with a skirting board (``color2``) along the bottom 8 cm (local Z = world height)."""
    c = _plain(p, n, lo, hi, m, cell)
    board = 1.0 - _smooth(0.075, 0.085 + 0.3 * cell, p[:, 2])
    return _mix(c, m.color2, board)


def _wood(p, n, lo, hi, m: Material, cell):
    """Wood grain running along the part's longest axis; ``scale`` = ring spacing."""
    ext = hi - lo
    a = int(np.argmax(ext))
    b, c = [k for k in range(3) if k != a]
    rng = np.random.default_rng(m.seed)
    off = rng.uniform(0.3, 1.5, 2) * rng.choice([-1, 1], 2)
    stretch = np.ones(3) * 6.0
    stretch[a] = 0.6
    warp = fbm(p, stretch, m.seed, 2)
    r = np.hypot(p[:, b] - off[0], p[:, c] - off[1])
    t = (r / m.scale + 2.5 * warp) % 1.0
    grain = _smooth(0.0, 0.35, t) * (1 - _smooth(0.55, 1.0, t))
    fine = fbm(p, stretch * 8, m.seed + 3, 2)
    col = _mix(m.color, m.color2, 0.65 * grain + 0.35 * fine * m.contrast * 4)
    return col


def _planks(p, n, lo, hi, m: Material, cell):
    """Floor boards: ``scale`` = board width; boards ~1.2-2 m long, staggered; per-board tint and grain."""
    along = m.seed % 2
    u, v = p[:, along], p[:, 1 - along]
    w = m.scale
    length = 1.2 + 0.8 * _hash(np.array([m.seed]), np.array([1]), np.array([2]), 5)[0]
    row = np.floor(v / w).astype(np.int64)
    shift = _hash(row, row * 0, row * 0 + 3, m.seed) * length
    col = np.floor((u + shift) / length).astype(np.int64)
    tint = _hash(row, col, col * 0, m.seed + 1)
    fv = (v / w) % 1.0
    fu = ((u + shift) / length) % 1.0
    seam = np.maximum(_line(np.minimum(fv, 1 - fv) * w, 0.003, cell),
                      _line(np.minimum(fu, 1 - fu) * length, 0.003, cell))
    q = np.stack([u * 0.4, v * 8 + row * 3.1, tint * 10], axis=1)
    grain = fbm(q, 1.0 / 0.05, m.seed + 2, 3)
    base = _mix(m.color, m.color2, 0.2 + 0.5 * tint * m.contrast * 5 + 0.35 * grain)
    return _shade(base, 1 - 0.45 * seam)


def _tiles(p, n, lo, hi, m: Material, cell):
    """Square tiles of edge ``scale`` with ``color2`` grout and a per-tile tint."""
    uv = _planar_uv(p, n) + 1000.0
    idx = np.floor(uv / m.scale).astype(np.int64)
    tint = cell_hash(idx, m.seed)
    f = (uv / m.scale) % 1.0
    d = np.minimum(f, 1 - f).min(axis=1) * m.scale
    grout = _line(d, 0.003, cell)
    base = _shade(np.tile(np.asarray(m.color, float), (len(p), 1)), 1 + m.contrast * (2 * tint - 1))
    base = _shade(base, 1 + 0.03 * (2 * fbm(p, 8.0, m.seed + 1, 2) - 1))
    return _mix(base, m.color2, grout)


def _wainscot(p, n, lo, hi, m: Material, cell):
    """Bathroom wall: tiles (``color2`` tone) up to 1.2 m, paint above (local Z = world height)."""
    tile_m = Material("tiles", m.color2, (0.78, 0.78, 0.76), 0.2, 0.03, seed=m.seed)
    t = _tiles(p, n, lo, hi, tile_m, cell)
    c = _plain(p, n, lo, hi, m, cell)
    return _mix(t, c, _smooth(1.2, 1.2 + 0.3 * cell + 0.005, p[:, 2]))


def _stripes(p, n, lo, hi, m: Material, cell):
    """Bands of width ``scale`` alternating ``color``/``color2`` across the part's longest horizontal axis."""
    ext = hi - lo
    a = 0 if ext[0] >= ext[1] else 1
    if m.seed % 3 == 2:
        a = 2 if ext[2] > 0.05 else a
    t = ((p[:, a] - lo[a]) / m.scale) % 1.0
    s = _smooth(0.45, 0.45 + cell / m.scale * 0.5 + 0.02, t) * (1 - _smooth(0.95, 1.0, t))
    base = _mix(m.color, m.color2, s)
    return _shade(base, 1 + m.contrast * (2 * fbm(p, 40.0, m.seed, 2) - 1))


def _check(p, n, lo, hi, m: Material, cell):
    """Plaid: two crossing sets of bands (``scale`` wide) of ``color2`` over ``color``."""
    uv = _planar_uv(p, n)
    f = (uv / m.scale) % 1.0
    s = (_smooth(0.6, 0.7, f) * (1 - _smooth(0.9, 1.0, f))).mean(axis=1)
    base = _mix(m.color, m.color2, 1.2 * s)
    return _shade(base, 1 + m.contrast * (2 * fbm(p, 60.0, m.seed, 2) - 1))


def _fabric(p, n, lo, hi, m: Material, cell):
    """Woven cloth: fine noise plus, where the mesh is fine enough, a weave ripple."""
    base = _plain(p, n, lo, hi, m, cell)
    k = 2 * np.pi / max(0.012, 2.5 * cell)
    uv = _planar_uv(p, n)
    weave = np.sin(uv[:, 0] * k) * np.sin(uv[:, 1] * k)
    return _shade(base, 1 + 0.04 * weave + 0.05 * (2 * fbm(p, 25.0, m.seed + 1, 2) - 1))


def _carpet(p, n, lo, hi, m: Material, cell):
    """Rug: ``color2`` border band, thin inner line, diamond lattice in the field, pile noise."""
    ext = hi - lo
    x, y = p[:, 0] - (lo[0] + hi[0]) / 2, p[:, 1] - (lo[1] + hi[1]) / 2
    e = np.minimum(ext[0] / 2 - np.abs(x), ext[1] / 2 - np.abs(y))
    bw = m.scale
    border = 1 - _smooth(bw, bw + 0.4 * cell + 0.01, e)
    inner = _line(np.abs(e - 1.6 * bw), 0.02, cell)
    s = bw * 2.2
    dx, dy = np.abs((x / s) % 1.0 - 0.5), np.abs((y / s) % 1.0 - 0.5)
    diamond = 1 - _smooth(0.28, 0.32, dx + dy)
    accent = (np.asarray(m.color) + np.asarray(m.color2)) / 2
    field = _mix(m.color, accent, 0.8 * diamond)
    col = _mix(_mix(field, m.color2, border), (0.9, 0.86, 0.76), 0.7 * inner * (1 - border))
    return _shade(col, 1 + m.contrast * (2 * fbm(p, 60.0, m.seed, 2) - 1))


def _marble(p, n, lo, hi, m: Material, cell):
    """Stone countertop: ``color`` ground with ``color2`` veins."""
    warp = fbm(p, 3.0, m.seed, 3)
    v = np.abs(np.sin((p[:, 0] * 0.8 + p[:, 1] * 0.5 + p[:, 2]) * 9.0 / m.scale * 0.1 + 7 * warp))
    vein = 1 - _smooth(0.0, 0.12 + cell * 2, v)
    speck = fbm(p, 80.0, m.seed + 1, 2)
    col = _mix(m.color, m.color2, 0.8 * vein)
    return _shade(col, 1 + m.contrast * (2 * speck - 1))


def _metal(p, n, lo, hi, m: Material, cell):
    """Brushed metal: streaky noise along the longest axis and a soft vertical sheen."""
    ext = hi - lo
    a = int(np.argmax(ext))
    f = np.ones(3) * 60.0
    f[a] = 3.0
    streak = fbm(p, f, m.seed, 2)
    rel = (p[:, 2] - lo[2]) / max(ext[2], 1e-6)
    return _shade(np.tile(np.asarray(m.color, float), (len(p), 1)),
                  1 + m.contrast * (2 * streak - 1) + 0.08 * np.sin(rel * 3.0))


def _screen(p, n, lo, hi, m: Material, cell):
    """Display: off (``emissive`` == 0) a dark glossy gradient; on, a desktop with coloured windows."""
    u, v, ext = _face_uv(p, lo, hi)
    ru, rv = u / max(ext[0], 1e-6), v / max(ext[1], 1e-6)
    if m.emissive <= 0:
        g = 0.6 + 0.8 * np.clip(1.2 - ru - rv, 0, 1) ** 2
        return _shade(np.tile(np.asarray(m.color, float), (len(p), 1)), g)
    rng = np.random.default_rng(m.seed)
    col = _mix(m.color, m.color2, rv)
    for _ in range(rng.integers(1, 4)):
        x0, y0 = rng.uniform(0.05, 0.5, 2)
        x1, y1 = x0 + rng.uniform(0.2, 0.45), y0 + rng.uniform(0.2, 0.45)
        inside = (ru > x0) & (ru < x1) & (rv > y0) & (rv < y1)
        win = np.asarray(rng.choice([(0.95, 0.95, 0.95), (0.2, 0.22, 0.26), (0.85, 0.9, 0.98)]), float)
        col[inside] = win
        bar = inside & (rv > y1 - 0.06)
        col[bar] = (0.3, 0.45, 0.8)
    return col


def _painting(p, n, lo, hi, m: Material, cell):
    """Abstract painting: three colours blended by two noise fields (``scale`` = blob size)."""
    rng = np.random.default_rng(m.seed)
    c3 = rng.uniform(0.1, 0.95, 3)
    a = fbm(p, 1.0 / m.scale, m.seed, 3)
    b = fbm(p, 1.5 / m.scale, m.seed + 11, 3)
    col = _mix(m.color, m.color2, _smooth(0.35, 0.65, a))
    return _mix(col, c3, _smooth(0.55, 0.7, b))


def _photo(p, n, lo, hi, m: Material, cell):
    """Landscape print: sky gradient, hills on a noisy horizon, ground below (``color2`` = ground)."""
    u, v, ext = _face_uv(p, lo, hi)
    ru, rv = u / max(ext[0], 1e-6), v / max(ext[1], 1e-6)
    q = np.stack([ru * 3, np.zeros_like(ru), np.zeros_like(ru)], axis=1)
    horizon = 0.35 + 0.25 * fbm(q, 1.0, m.seed, 3)
    sky = _mix((0.95, 0.85, 0.7), m.color, rv)
    ground = _shade(np.tile(np.asarray(m.color2, float), (len(p), 1)), 0.7 + 0.5 * fbm(p, 20.0, m.seed + 1, 2))
    return _mix(ground, sky, _smooth(-0.01, 0.01 + cell / max(ext[1], 1e-6), rv - horizon))


def _foliage(p, n, lo, hi, m: Material, cell):
    """Leaves: ``color``/``color2`` greens mixed by high-frequency noise, dark gaps."""
    t = fbm(p, 1.0 / m.scale, m.seed, 3)
    gaps = _smooth(0.25, 0.45, fbm(p, 2.0 / m.scale, m.seed + 5, 2))
    return _shade(_mix(m.color, m.color2, t), 0.45 + 0.6 * gaps)


def _book(p, n, lo, hi, m: Material, cell):
    """Book: cover/spine in ``color`` with light title bands on the spine (+Y), pages (``color2``) elsewhere."""
    ext = hi - lo
    rel = (p[:, 2] - lo[2]) / max(ext[2], 1e-6)
    cover = (np.abs(n[:, 0]) > 0.5) | (n[:, 1] > 0.5)
    bands = _line(np.abs(rel - 0.15), 0.02 + 0.5 * cell / max(ext[2], 1e-6), cell) + \
        _line(np.abs(rel - 0.8), 0.05, cell) * (n[:, 1] > 0.5)
    col = _mix(m.color, (0.92, 0.86, 0.6), 0.8 * np.clip(bands, 0, 1) * (n[:, 1] > 0.5))
    col = _shade(col, 1 + m.contrast * (2 * fbm(p, 40.0, m.seed, 2) - 1))
    return np.where(cover[:, None], col, np.asarray(m.color2, float))


def _window(p, n, lo, hi, m: Material, cell):
    """View through a window: ``color2`` frame and mullions, sky (``color``) above a green-grey skyline."""
    u, v, ext = _face_uv(p, lo, hi)
    fw = 0.05
    d_edge = np.minimum(np.minimum(u, ext[0] - u), np.minimum(v, ext[1] - v))
    frame = _line(d_edge, fw, cell)
    if ext[0] > 1.0:
        frame = np.maximum(frame, _line(np.abs(u - ext[0] / 2), fw * 0.5, cell))
    frame = np.maximum(frame, _line(np.abs(v - ext[1] * 0.65), fw * 0.4, cell))
    rv = v / max(ext[1], 1e-6)
    q = np.stack([u * 2.0, np.zeros_like(u), np.zeros_like(u)], axis=1)
    skyline = 0.25 + 0.3 * fbm(q, 1.0, m.seed, 3)
    sky = _mix((0.97, 0.98, 1.0), m.color, rv)
    trees = _shade(np.tile(np.array([0.35, 0.45, 0.3]), (len(p), 1)), 0.6 + 0.6 * fbm(p, 6.0, m.seed + 1, 3))
    view = _mix(trees, sky, _smooth(-0.02, 0.02, rv - skyline))
    return _mix(view, m.color2, frame)


def _door(p, n, lo, hi, m: Material, cell):
    """Door leaf: ``color`` with the outlines (``color2``) of two or four raised panels."""
    u, v, ext = _face_uv(p, lo, hi)
    base = _wood(p, n, lo, hi, m, cell) if m.scale < 0.1 else _plain(p, n, lo, hi, m, cell)
    rows = [(0.08, 0.45), (0.52, 0.92)] if m.seed % 2 else [(0.1, 0.9)]
    line = np.zeros(len(p))
    for y0, y1 in rows:
        for x0, x1 in ((0.15, 0.85),):
            a0, a1, b0, b1 = x0 * ext[0], x1 * ext[0], y0 * ext[1], y1 * ext[1]
            inside = (u > a0 - 0.02) & (u < a1 + 0.02) & (v > b0 - 0.02) & (v < b1 + 0.02)
            d = np.minimum(np.minimum(np.abs(u - a0), np.abs(u - a1)), np.minimum(np.abs(v - b0), np.abs(v - b1)))
            line = np.maximum(line, _line(d, 0.012, cell) * inside)
    return _mix(base, m.color2, 0.7 * line)


def _cooktop(p, n, lo, hi, m: Material, cell):
    """Glass cooktop: ``color`` with four burner rings (``color2``) on the top face."""
    ext = hi - lo
    x, y = p[:, 0] - (lo[0] + hi[0]) / 2, p[:, 1] - (lo[1] + hi[1]) / 2
    ring = np.zeros(len(p))
    for cx, cy, r in ((-0.25, -0.25, 0.1), (0.25, -0.25, 0.08), (-0.25, 0.25, 0.08), (0.25, 0.25, 0.11)):
        d = np.hypot(x - cx * ext[0], y - cy * ext[1])
        ring = np.maximum(ring, _line(np.abs(d - r), 0.006, cell))
    col = _mix(m.color, m.color2, ring * (n[:, 2] > 0.5))
    return _shade(col, 1 + 0.5 * np.clip(1 - np.hypot(x, y) / max(ext.max(), 1e-6), 0, 1) ** 4)


def _clock(p, n, lo, hi, m: Material, cell):
    """Clock face on the local +Z cap: ``color`` dial, ``color2`` rim, 12 ticks and two hands."""
    ext = hi - lo
    R = max(ext[0], ext[1]) / 2
    x, y = p[:, 0] - (lo[0] + hi[0]) / 2, p[:, 1] - (lo[1] + hi[1]) / 2
    r = np.hypot(x, y) / max(R, 1e-6)
    ang = np.arctan2(y, x)
    tick = (np.abs(((ang / (np.pi / 6)) + 0.5) % 1.0 - 0.5) < 0.12) & (r > 0.72) & (r < 0.86)
    rng = np.random.default_rng(m.seed)
    hands = np.zeros(len(p), bool)
    for a, length in ((rng.uniform(0, 2 * np.pi), 0.5), (rng.uniform(0, 2 * np.pi), 0.75)):
        d = np.array([np.cos(a), np.sin(a)])
        along = x / R * d[0] + y / R * d[1]
        across = np.abs(-x / R * d[1] + y / R * d[0])
        hands |= (along > -0.05) & (along < length) & (across < max(0.035, 0.5 * cell / max(R, 1e-6)))
    face = n[:, 2] > 0.5
    col = np.where(((r > 0.9) | ~face)[:, None], np.asarray(m.color2, float), np.asarray(m.color, float))
    col[(tick | hands) & face] = (0.08, 0.08, 0.08)
    return col


def _keys(p, n, lo, hi, m: Material, cell):
    """Keyboard / remote: ``color`` body, a grid of ``color2`` keys on the top face."""
    ext = hi - lo
    s = m.scale
    f = ((p[:, :2] - lo[:2]) / s) % 1.0
    key = (np.abs(f - 0.5) < 0.35).all(axis=1)
    margin = (p[:, 0] - lo[0] > 0.01) & (hi[0] - p[:, 0] > 0.01) & (p[:, 1] - lo[1] > 0.01) & (hi[1] - p[:, 1] > 0.01)
    top = n[:, 2] > 0.5
    col = np.tile(np.asarray(m.color, float), (len(p), 1))
    col[key & margin & top] = m.color2
    return col


#: pattern name -> function ``(p, n, lo, hi, material, cell) -> (N, 3)``.
PATTERNS = {
    "plain": _plain, "paint": _paint, "wood": _wood, "planks": _planks, "tiles": _tiles, "wainscot": _wainscot,
    "stripes": _stripes, "check": _check, "fabric": _fabric, "carpet": _carpet, "marble": _marble,
    "metal": _metal, "screen": _screen, "painting": _painting, "photo": _photo, "foliage": _foliage,
    "book": _book, "window": _window, "door": _door, "cooktop": _cooktop, "clock": _clock, "keys": _keys,
}


def albedo(local: np.ndarray, local_normals: np.ndarray, material: Material, cell: float) -> np.ndarray:
    """Surface colour of one part.

    Args:
        local:         (N, 3) vertex positions in the part's own frame, metres.
        local_normals: (N, 3) normals in that frame.
        material:      what it is made of.
        cell:          mesh cell size, metres (thin features are widened to about half of it).

    Returns:
        (N, 3) float64 sRGB in [0, 1].
    """
    if len(local) == 0:
        return np.zeros((0, 3))
    lo, hi = local.min(axis=0), local.max(axis=0)
    col = PATTERNS[material.pattern](local, local_normals, lo, hi, material, cell)
    return np.clip(col, 0.0, 1.0)
