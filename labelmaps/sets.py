"""Label-value conventions and the label-set record.

A class image is ``(H, W) uint8``; every pixel holds either a class id of one label set or
:data:`IGNORE_INDEX` (255). There is no other "void" value anywhere in viewseg: unlabeled, undefined,
pseudo-classes, classes outside the set and "no object hit" all become 255, and losses / metrics ignore 255.
A *prediction* may also hold :data:`NO_PREDICTION` (-1) where a method produced nothing (CloudSeg's holes).

A label set is one :class:`LabelSet` record: its class names, how NYU-40 ids map onto its ids (every set is
reached through NYU-40), its stuff classes and the seed of its palette; everything else (valid ids, stuff ids,
the conversion back to NYU-40 where one exists, the palette) is derived and checked here. The records of the
project's sets and the registry they are looked up in are in :mod:`.registry`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from .nyu import NYU40_CLASSES, NYU40_UNLABELED
from .replica import REPLICA_CLASS_IDS

#: The single ignore / void value of every class image (uint8). Losses use ``ignore_index=IGNORE_INDEX``.
IGNORE_INDEX: int = 255

#: The prediction value of a pixel a method left empty (a hole): wrong for its true class, no class's false positive.
#: Only predictions carry it (int arrays); ground truth never does. See :mod:`viewseg.eval.metrics`.
NO_PREDICTION: int = -1

#: Colour of :data:`IGNORE_INDEX` (and of ids a set never produces) in :func:`~.lookup.colorize`.
IGNORE_COLOR: tuple[int, int, int] = (0, 0, 0)

#: Name given to ids that a set never produces (e.g. 0 in the 1-based sets).
UNUSED_NAME = "unused"

#: Number of rows of a table indexed by NYU-40 id (0 unlabeled, 1..40).
NYU40_TABLE_SIZE = len(NYU40_CLASSES) + 1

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


@dataclass(frozen=True)
class LabelSet:
    """One label set: a vocabulary of class ids and how it is reached from NYU-40.

    Every set but one is defined by a table *from* NYU-40 (``from_nyu40``); Replica class names reach it as
    ``name -> NYU-40 id (REPLICA_TO_NYU40) -> from_nyu40``. The exception is the *source vocabulary*, Replica's
    own set: NYU-40 cannot reach it, so it has no ``from_nyu40``; its class names are Replica class names (its
    ids are Replica's class ids) and it states ``to_nyu40`` instead, the first leg of a conversion out of it.

    Given fields (what a record states):
        name:              registry key, e.g. ``"nyu37"``.
        class_names:       name of every class id ``0 .. num_classes - 1``; ids the set never produces are named
                           ``"unused"``. ``num_classes`` (the classifier's output size) is its length.
        from_nyu40:        ``(41,)`` NYU-40 id 0..40 -> id of this set, or :data:`IGNORE_INDEX` for NYU-40 ids
                           the set ignores (always unlabeled 0; e.g. 38..40 in ``nyu37``). ``None`` only for the
                           source vocabulary.
        to_nyu40:          only for the source vocabulary: ``(num_classes,)`` id -> NYU-40 id (0 for unused
                           ids). For every other set it is derived: the inverse of ``from_nyu40`` where that is
                           one-to-one onto the set's ids (``nyu40``, ``nyu37``), else ``None`` (no conversion
                           out of the set, e.g. ``nyu13``).
        palette_from_nyu40: palette seed: id -> NYU-40 id whose colour (:data:`NYU40_COLORS`) the id takes.
                           Other produced ids get generated colours (:func:`spread_palette`, distinct from the
                           seeded ones and from black); unused ids are black.
        stuff_names:       class names of the stuff classes (wall, floor, ceiling unless the set lacks one).
        description:       one line for documentation.

    Derived fields:
        valid_ids:  ids a class image of this set may hold besides :data:`IGNORE_INDEX`: every id not named
                    ``"unused"`` (the whole vocabulary, whether or not Replica's classes reach every one of them).
        stuff_ids:  ids of ``stuff_names``.
        palette:    ``(num_classes, 3) uint8`` RGB, read-only; unique among ``valid_ids`` and never
                    :data:`IGNORE_COLOR`; rows of unused ids are black.
        ``from_nyu40`` and ``to_nyu40`` are stored as read-only uint8 arrays.

    Raises:
        ValueError: at construction, naming the set and the problem (tables of the wrong shape or reaching ids
            the set does not have, unknown stuff names, colliding colours, ...).
    """

    name: str
    class_names: tuple[str, ...]
    from_nyu40: np.ndarray | None = field(default=None, compare=False, repr=False)
    to_nyu40: np.ndarray | None = field(default=None, compare=False, repr=False)
    palette_from_nyu40: Mapping[int, int] = field(default_factory=dict, compare=False, repr=False)
    stuff_names: tuple[str, ...] = ("wall", "floor", "ceiling")
    description: str = field(default="", compare=False)
    valid_ids: frozenset[int] = field(init=False)
    stuff_ids: frozenset[int] = field(init=False)
    palette: np.ndarray = field(init=False, compare=False, repr=False)
    _id_by_name: Mapping[str, int] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.class_names)
        where = f"label set {self.name!r}"
        if not 0 < n <= IGNORE_INDEX:
            raise ValueError(f"{where}: {n} classes do not fit below IGNORE_INDEX={IGNORE_INDEX}")
        object.__setattr__(self, "class_names", tuple(self.class_names))
        valid = frozenset(i for i, c in enumerate(self.class_names) if c != UNUSED_NAME)
        if not valid:
            raise ValueError(f"{where}: every class is named {UNUSED_NAME!r}")
        id_by_name = {self.class_names[i]: i for i in sorted(valid)}
        if len(id_by_name) != len(valid):
            raise ValueError(f"{where}: class names of produced ids must be unique")
        missing = [c for c in self.stuff_names if c not in id_by_name]
        if missing:
            raise ValueError(f"{where}: stuff names {missing} are not class names of the set")
        object.__setattr__(self, "valid_ids", valid)
        object.__setattr__(self, "stuff_ids", frozenset(id_by_name[c] for c in self.stuff_names))
        object.__setattr__(self, "_id_by_name", MappingProxyType(id_by_name))

        if (self.from_nyu40 is None) == (self.to_nyu40 is None):
            raise ValueError(f"{where}: give from_nyu40 (a set reached from NYU-40) or to_nyu40 (the source "
                             "vocabulary), exactly one of them")
        if self.from_nyu40 is not None:
            from_nyu40 = _table(self.from_nyu40, NYU40_TABLE_SIZE, valid | {IGNORE_INDEX}, f"{where}: from_nyu40")
            if from_nyu40[NYU40_UNLABELED] != IGNORE_INDEX:
                raise ValueError(f"{where}: from_nyu40 must map NYU-40 unlabeled (0) to IGNORE_INDEX")
            to_nyu40 = _inverse(from_nyu40, valid, n)
        else:
            not_replica = sorted(c for c in id_by_name if c not in REPLICA_CLASS_IDS)
            if not_replica:
                raise ValueError(f"{where}: a set without from_nyu40 is the source vocabulary, so its class names "
                                 f"must be Replica class names; not: {not_replica[:5]}")
            from_nyu40 = None
            to_nyu40 = _table(self.to_nyu40, n, set(range(NYU40_TABLE_SIZE)), f"{where}: to_nyu40")
        object.__setattr__(self, "from_nyu40", from_nyu40)
        object.__setattr__(self, "to_nyu40", to_nyu40)

        seed = dict(self.palette_from_nyu40)
        bad = {i: j for i, j in seed.items() if i not in valid or not 0 < j < NYU40_TABLE_SIZE}
        if bad:
            raise ValueError(f"{where}: palette_from_nyu40 entries {bad} are not produced id -> NYU-40 id 1..40")
        object.__setattr__(self, "palette_from_nyu40", MappingProxyType(seed))
        fixed = {i: NYU40_COLORS[j] for i, j in sorted(seed.items())}
        palette = spread_palette(n, fixed, skip=tuple(i for i in range(n) if i not in valid))
        valid_colors = palette[sorted(valid)]  # (V, 3)
        if len(np.unique(valid_colors, axis=0)) != len(valid_colors) or (valid_colors == IGNORE_COLOR).all(1).any():
            raise ValueError(f"{where}: palette colours must be unique and not {IGNORE_COLOR}")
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

    @property
    def is_source(self) -> bool:
        """True for the source vocabulary (Replica's own set): class names are Replica names, no ``from_nyu40``."""
        return self.from_nyu40 is None

    def class_name(self, class_id: int) -> str:
        """Name of ``class_id``; ``"ignore"`` for :data:`IGNORE_INDEX`. Raises ``ValueError`` for other ids."""
        if class_id == IGNORE_INDEX:
            return "ignore"
        if not 0 <= class_id < self.num_classes:
            raise ValueError(f"class id {class_id} is not in label set {self.name!r} (0..{self.num_classes - 1})")
        return self.class_names[class_id]

    def class_id(self, class_name: str) -> int | None:
        """Id of the produced class called ``class_name``; ``None`` when the set has no such class."""
        return self._id_by_name.get(class_name)


def _table(values: Sequence[int] | np.ndarray, size: int, allowed: set[int] | frozenset[int], what: str) -> np.ndarray:
    """Checked ``(size,) uint8`` read-only copy of a lookup table whose values must lie in ``allowed``."""
    raw = np.asarray(values)
    if raw.shape != (size,) or not np.issubdtype(raw.dtype, np.integer):
        raise ValueError(f"{what}: expected {size} integer entries, got shape {raw.shape} dtype {raw.dtype}")
    bad = sorted({int(v) for v in raw.tolist()} - set(allowed))
    if bad:
        raise ValueError(f"{what}: values {bad[:5]} are not ids of the target vocabulary")
    table = raw.astype(np.uint8)  # a copy: the caller's array cannot change ours
    table.flags.writeable = False
    return table


def _inverse(from_nyu40: np.ndarray, valid: frozenset[int], n: int) -> np.ndarray | None:
    """``(n,) uint8`` id -> the one NYU-40 id mapping to it, when ``from_nyu40`` is one-to-one onto ``valid``."""
    to_nyu40 = np.full(n, NYU40_UNLABELED, dtype=np.uint8)  # (n,): unused ids -> unlabeled
    for i in valid:
        sources = np.flatnonzero(from_nyu40 == i)  # NYU-40 ids reaching id i
        if len(sources) != 1:
            return None
        to_nyu40[i] = sources[0]
    to_nyu40.flags.writeable = False
    return to_nyu40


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
    palette = np.zeros((n, 3), dtype=np.uint8)
    for row, color in fixed.items():
        palette[row] = color
    free = [row for row in range(n) if row not in fixed and row not in skip]  # rows that get generated colours
    if not free:
        return palette
    levels = np.arange(0, 256, 17, dtype=np.float64)  # (16,)
    cand_rgb = np.stack(np.meshgrid(levels, levels, levels, indexing="ij"), -1).reshape(-1, 3)  # (4096, 3)
    cand_lab = _srgb_to_lab(cand_rgb)  # (4096, 3)
    placed = np.array([IGNORE_COLOR, *fixed.values()], dtype=np.float64)  # (1 + len(fixed), 3)
    dist = np.linalg.norm(cand_lab[:, None] - _srgb_to_lab(placed)[None], axis=-1).min(1)  # (4096,)
    for row in free:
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
