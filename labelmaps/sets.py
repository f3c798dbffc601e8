"""Label sets: the vocabularies a class image can be written in, with the project's one ignore value.

A class image is ``(H, W) uint8``; every pixel holds either a class id of one label set or
:data:`IGNORE_INDEX` (255). There is no other "void" value anywhere in viewseg: unlabeled, undefined,
pseudo-classes, classes outside the set and "no object hit" all become 255, and losses / metrics ignore 255.

Sets (``get_label_set(name)``):

============  ============  =====================  ===========================================
name          ids produced  num_classes            stuff (wall, floor, ceiling)
============  ============  =====================  ===========================================
``replica``   1..101        102 (0 unused)         93, 40, 31
``nyu40``     1..40         41 (0 unused)          1, 2, 22
``nyu37``     0..36         37                     0, 1, 21
``nyu13``     1..13         14 (0 unused)          12, 5, 3
============  ============  =====================  ===========================================

Every other produced id is a *thing*.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .nyu import (
    NYU13_CEILING,
    NYU13_CLASSES,
    NYU13_FLOOR,
    NYU13_WALL,
    NYU37_NUM_CLASSES,
    NYU40_CEILING,
    NYU40_CLASSES,
    NYU40_FLOOR,
    NYU40_WALL,
)
from .replica import REPLICA_CLASS_IDS, REPLICA_CLASSES

#: The single ignore / void value of every class image (uint8). Losses use ``ignore_index=IGNORE_INDEX``.
IGNORE_INDEX: int = 255

#: Colour of :data:`IGNORE_INDEX` (and of ids a set never produces) in :func:`~.lookup.colorize`.
IGNORE_COLOR: tuple[int, int, int] = (0, 0, 0)

#: Name given to ids that a set never produces (e.g. 0 in the 1-based sets).
UNUSED_NAME = "unused"

#: Names accepted by :func:`get_label_set`.
LABEL_SET_NAMES: tuple[str, ...] = ("replica", "nyu40", "nyu37", "nyu13")

#: NYU-40 colours as used by ScanNet's ``create_color_palette`` (row = NYU-40 id; row 0 unlabeled = black).
NYU40_COLORS: tuple[tuple[int, int, int], ...] = (
    (0, 0, 0),  # 0 unlabeled
    (174, 199, 232), (152, 223, 138), (31, 119, 180), (255, 187, 120), (188, 189, 34),  # 1-5 wall..chair
    (140, 86, 75), (255, 152, 150), (214, 39, 40), (197, 176, 213), (148, 103, 189),  # 6-10 sofa..bookshelf
    (196, 156, 148), (23, 190, 207), (178, 76, 76), (247, 182, 210), (66, 188, 102),  # 11-15 picture..shelves
    (219, 219, 141), (140, 57, 197), (202, 185, 52), (51, 176, 203), (200, 54, 131),  # 16-20 curtain..floor mat
    (92, 193, 61), (78, 71, 183), (172, 114, 82), (255, 127, 14), (91, 163, 138),  # 21-25 clothes..television
    (153, 98, 156), (140, 153, 101), (158, 218, 229), (100, 125, 154), (178, 127, 135),  # 26-30 paper..whiteboard
    (120, 185, 128), (146, 111, 194), (44, 160, 44), (112, 128, 144), (96, 207, 209),  # 31-35 person..lamp
    (227, 119, 194), (213, 92, 176), (94, 106, 211), (82, 84, 163), (100, 85, 144),  # 36-40 bathtub..otherprop
)

#: NYU-13 id -> NYU-40 id whose colour it borrows, so e.g. "bed" looks the same in both sets.
_NYU13_COLOR_FROM_NYU40: dict[int, int] = {
    1: 4, 2: 23, 3: 22, 4: 5, 5: 2, 6: 39, 7: 40, 8: 11, 9: 6, 10: 7, 11: 25, 12: 1, 13: 9,
}


@dataclass(frozen=True)
class LabelSet:
    """One vocabulary of class ids.

    Fields:
        name:        the set's name, one of :data:`LABEL_SET_NAMES`.
        class_names: name of every class id ``0 .. num_classes - 1``; ids never produced are named ``"unused"``.
        stuff_ids:   ids of wall, floor and ceiling in this set.
        valid_ids:   ids a class image of this set may hold besides :data:`IGNORE_INDEX` (the set's whole
                     vocabulary, whether or not Replica's table reaches every one of them).
        palette:     ``(num_classes, 3) uint8`` RGB, read-only; unique among ``valid_ids`` and never
                     :data:`IGNORE_COLOR`; rows of unused ids are black.
    """

    name: str
    class_names: tuple[str, ...]
    stuff_ids: frozenset[int]
    valid_ids: frozenset[int]
    palette: np.ndarray = field(compare=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.class_names)
        if not 0 < n <= IGNORE_INDEX:
            raise ValueError(f"label set {self.name!r}: {n} classes do not fit below IGNORE_INDEX={IGNORE_INDEX}")
        if not self.valid_ids <= set(range(n)):
            raise ValueError(f"label set {self.name!r}: valid_ids outside 0..{n - 1}")
        if not self.stuff_ids <= self.valid_ids:
            raise ValueError(f"label set {self.name!r}: stuff_ids {sorted(self.stuff_ids)} are not all valid")
        unused = [i for i in range(n) if (i in self.valid_ids) == (self.class_names[i] == UNUSED_NAME)]
        if unused:
            raise ValueError(f"label set {self.name!r}: ids {unused} must be named {UNUSED_NAME!r} iff never produced")
        palette = np.array(self.palette, dtype=np.uint8)  # copy, so the caller's array cannot change ours
        if palette.shape != (n, 3):
            raise ValueError(f"label set {self.name!r}: palette shape {palette.shape}, expected ({n}, 3)")
        valid_colors = palette[sorted(self.valid_ids)]  # (V, 3)
        if len(np.unique(valid_colors, axis=0)) != len(valid_colors) or (valid_colors == IGNORE_COLOR).all(1).any():
            raise ValueError(f"label set {self.name!r}: palette colours must be unique and not {IGNORE_COLOR}")
        palette.flags.writeable = False
        object.__setattr__(self, "palette", palette)

    @property
    def num_classes(self) -> int:
        """Number of class ids ``0 .. num_classes - 1``: the output size of a classifier for this set."""
        return len(self.class_names)

    @property
    def thing_ids(self) -> frozenset[int]:
        """Valid ids that are not stuff."""
        return self.valid_ids - self.stuff_ids

    def class_name(self, class_id: int) -> str:
        """Name of ``class_id``; ``"ignore"`` for :data:`IGNORE_INDEX`. Raises ``ValueError`` for other ids."""
        if class_id == IGNORE_INDEX:
            return "ignore"
        if not 0 <= class_id < self.num_classes:
            raise ValueError(f"class id {class_id} is not in label set {self.name!r} (0..{self.num_classes - 1})")
        return self.class_names[class_id]


def get_label_set(label_set: str | LabelSet) -> LabelSet:
    """The :class:`LabelSet` called ``label_set`` (a :class:`LabelSet` is returned unchanged).

    Raises:
        ValueError: for a name not in :data:`LABEL_SET_NAMES` (the message names it and lists the valid ones).
    """
    if isinstance(label_set, LabelSet):
        return label_set
    if not isinstance(label_set, str):
        raise TypeError(f"label set must be a name or a LabelSet, got {type(label_set).__name__}")
    if label_set not in LABEL_SET_NAMES:
        raise ValueError(f"unknown label set {label_set!r}; valid label sets: {', '.join(LABEL_SET_NAMES)}")
    return _build_label_set(label_set)


@lru_cache(maxsize=None)
def _build_label_set(name: str) -> LabelSet:
    if name == "replica":
        names = ("unused", *REPLICA_CLASSES)
        stuff = {REPLICA_CLASS_IDS[c] for c in ("wall", "floor", "ceiling")}
        fixed = {REPLICA_CLASS_IDS["wall"]: NYU40_COLORS[NYU40_WALL],
                 REPLICA_CLASS_IDS["floor"]: NYU40_COLORS[NYU40_FLOOR],
                 REPLICA_CLASS_IDS["ceiling"]: NYU40_COLORS[NYU40_CEILING]}
        palette = spread_palette(len(names), fixed, skip=(0,))
        return LabelSet(name, names, frozenset(stuff), frozenset(range(1, len(names))), palette)
    if name == "nyu40":
        names = ("unused", *NYU40_CLASSES)
        palette = np.array(NYU40_COLORS, dtype=np.uint8)
        stuff = {NYU40_WALL, NYU40_FLOOR, NYU40_CEILING}
        return LabelSet(name, names, frozenset(stuff), frozenset(range(1, len(names))), palette)
    if name == "nyu37":
        names = NYU40_CLASSES[:NYU37_NUM_CLASSES]
        palette = np.array(NYU40_COLORS[1 : NYU37_NUM_CLASSES + 1], dtype=np.uint8)
        stuff = {NYU40_WALL - 1, NYU40_FLOOR - 1, NYU40_CEILING - 1}
        return LabelSet(name, names, frozenset(stuff), frozenset(range(len(names))), palette)
    if name == "nyu13":
        names = ("unused", *NYU13_CLASSES)
        palette = np.array([NYU40_COLORS[_NYU13_COLOR_FROM_NYU40.get(i, 0)] for i in range(len(names))], np.uint8)
        stuff = {NYU13_WALL, NYU13_FLOOR, NYU13_CEILING}
        return LabelSet(name, names, frozenset(stuff), frozenset(range(1, len(names))), palette)
    raise AssertionError(name)  # unreachable: get_label_set checked the name


def spread_palette(
    n: int, fixed: dict[int, tuple[int, int, int]] | None = None, skip: tuple[int, ...] = ()
) -> np.ndarray:
    """Deterministic, well-spread colours: greedy farthest-point sampling in CIELAB.

    Candidates are the 16^3 RGB grid with step 17. Black (the ignore colour) and the ``fixed`` colours are
    placed first, then every other row takes the candidate farthest (in Lab) from all colours placed so far,
    so generated colours are distinct from each other, from the fixed ones and from black.

    Args:
        n:     number of rows.
        fixed: row -> RGB colour to keep as given.
        skip:  rows left black (ids a set never produces).

    Returns:
        ``(n, 3) uint8`` RGB.
    """
    fixed = dict(fixed or {})
    levels = np.arange(0, 256, 17, dtype=np.float64)  # (16,)
    cand_rgb = np.stack(np.meshgrid(levels, levels, levels, indexing="ij"), -1).reshape(-1, 3)  # (4096, 3)
    cand_lab = _srgb_to_lab(cand_rgb)  # (4096, 3)
    placed = np.array([IGNORE_COLOR, *fixed.values()], dtype=np.float64)  # (1 + len(fixed), 3)
    dist = np.linalg.norm(cand_lab[:, None] - _srgb_to_lab(placed)[None], axis=-1).min(1)  # (4096,)
    palette = np.zeros((n, 3), dtype=np.uint8)
    for row in range(n):
        if row in fixed:
            palette[row] = fixed[row]
        elif row not in skip:
            best = int(np.argmax(dist))
            palette[row] = cand_rgb[best]
            dist = np.minimum(dist, np.linalg.norm(cand_lab - cand_lab[best], axis=-1))
    return palette


def _srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """``(N, 3)`` sRGB in 0..255 -> ``(N, 3)`` CIELAB (D65)."""
    c = np.asarray(rgb, dtype=np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])  # (N, 3), relative to the D65 white
    d = 6.0 / 29.0
    f = np.where(xyz > d**3, np.cbrt(xyz), xyz / (3 * d * d) + 4.0 / 29.0)
    return np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], axis=-1)
