"""NYU-Depth-v2 vocabularies: NYU-40 (Gupta et al. 2013) and NYU-13 (Eigen & Fergus 2015).

Both are 1-based: NYU-40 ids 1..40 (0 = unlabeled), NYU-13 ids 1..13 (0 = void, as in Semantic-NeRF).
ViewSeg's 37-class set is NYU-40 with ids 1..37 shifted to 0..36; it has no vocabulary of its own here, see
:mod:`.sets` and :mod:`.mapping`.

This module holds names and ids only; how they are folded into one another is in :mod:`.mapping`.
"""

from __future__ import annotations

#: NYU-40 class names; the class with id ``i`` is ``NYU40_CLASSES[i - 1]`` (ids 1..40).
NYU40_CLASSES: tuple[str, ...] = (
    "wall", "floor", "cabinet", "bed", "chair", "sofa", "table", "door", "window", "bookshelf",
    "picture", "counter", "blinds", "desk", "shelves", "curtain", "dresser", "pillow", "mirror", "floor mat",
    "clothes", "ceiling", "books", "refrigerator", "television", "paper", "towel", "shower curtain", "box",
    "whiteboard", "person", "night stand", "toilet", "sink", "lamp", "bathtub", "bag", "otherstructure",
    "otherfurniture", "otherprop",
)

#: NYU-40 id of "unlabeled" (never a class; label sets map it to the ignore index).
NYU40_UNLABELED = 0

#: NYU-40 ids of the stuff classes wall, floor, ceiling.
NYU40_WALL, NYU40_FLOOR, NYU40_CEILING = 1, 2, 22

#: NYU-40 ids 38, 39, 40: the catch-all classes ViewSeg's 37-class set drops.
NYU40_OTHERSTRUCTURE, NYU40_OTHERFURNITURE, NYU40_OTHERPROP = 38, 39, 40

#: Number of NYU-40 ids that ViewSeg keeps (1..37, trained as 0..36).
NYU37_NUM_CLASSES = 37

#: NYU-13 ("eigen13") class names; the class with id ``i`` is ``NYU13_CLASSES[i - 1]`` (ids 1..13).
NYU13_CLASSES: tuple[str, ...] = (
    "bed", "books", "ceiling", "chair", "floor", "furniture", "objects", "picture", "sofa", "table", "tv",
    "wall", "window",
)

#: NYU-13 id of "void".
NYU13_VOID = 0

#: NYU-13 ids of the stuff classes wall, floor, ceiling.
NYU13_WALL, NYU13_FLOOR, NYU13_CEILING = 12, 5, 3

#: NYU-40 id 1..40 -> NYU-13 id, in NYU-40 order: ``labels13`` of nyuv2-meta-data ``class13Mapping.mat``.
#: (door -> wall, blinds -> window, floor mat -> floor, cabinet/counter/desk/shelves/... -> furniture.)
NYU40_TO_NYU13_LIST: tuple[int, ...] = (
    12, 5, 6, 1, 4, 9, 10, 12, 13, 6, 8, 6, 13, 10, 6, 13, 6, 7, 7, 5,
    7, 3, 2, 6, 11, 7, 7, 7, 7, 7, 7, 6, 7, 7, 7, 7, 7, 7, 6, 7,
)
