"""The registry of label sets: one :class:`~.sets.LabelSet` record per set, looked up by name.

============  ============  =====================  ===========================================
name          ids produced  num_classes            stuff (wall, floor, ceiling)
============  ============  =====================  ===========================================
``replica``   1..101        102 (0 unused)         93, 40, 31
``nyu40``     1..40         41 (0 unused)          1, 2, 22
``nyu37``     0..36         37                     0, 1, 21
``nyu13``     1..13         14 (0 unused)          12, 5, 3
============  ============  =====================  ===========================================

Every other produced id is a *thing*. To add a set, write its record below (its table from NYU-40 beside the
others in :mod:`.mapping`, or inline) and append it to :data:`LABEL_SETS`; see :mod:`viewseg.labelmaps`.
"""

from __future__ import annotations

from types import MappingProxyType

from .mapping import NYU40_TO_NYU13, NYU40_TO_NYU37, REPLICA_TO_NYU40
from .nyu import (
    NYU13_CLASSES,
    NYU37_NUM_CLASSES,
    NYU40_CEILING,
    NYU40_CLASSES,
    NYU40_FLOOR,
    NYU40_UNLABELED,
    NYU40_WALL,
)
from .replica import REPLICA_CLASS_IDS, REPLICA_CLASSES
from .sets import IGNORE_INDEX, UNUSED_NAME, LabelSet

#: Replica's own class ids 1..101: the source vocabulary, reaching NYU-40 through REPLICA_TO_NYU40.
REPLICA = LabelSet(
    name="replica",
    class_names=(UNUSED_NAME, *REPLICA_CLASSES),
    to_nyu40=[NYU40_UNLABELED, *(REPLICA_TO_NYU40[c] for c in REPLICA_CLASSES)],
    palette_from_nyu40={REPLICA_CLASS_IDS["wall"]: NYU40_WALL, REPLICA_CLASS_IDS["floor"]: NYU40_FLOOR,
                        REPLICA_CLASS_IDS["ceiling"]: NYU40_CEILING},
    description="Replica's own class ids 1..101 (102 logits, 0 unused); its pseudo-classes -> 255",
)

#: NYU-40 ids 1..40 with ScanNet's colours.
NYU40 = LabelSet(
    name="nyu40",
    class_names=(UNUSED_NAME, *NYU40_CLASSES),
    from_nyu40=[IGNORE_INDEX, *range(1, len(NYU40_CLASSES) + 1)],
    palette_from_nyu40={i: i for i in range(1, len(NYU40_CLASSES) + 1)},
    description="NYU-40 ids 1..40 (41 logits, 0 unused); unlabeled -> 255",
)

#: ViewSeg's 37 classes: NYU-40 ids 1..37 shifted to 0..36, with their NYU-40 colours.
NYU37 = LabelSet(
    name="nyu37",
    class_names=NYU40_CLASSES[:NYU37_NUM_CLASSES],
    from_nyu40=NYU40_TO_NYU37,
    palette_from_nyu40={i: i + 1 for i in range(NYU37_NUM_CLASSES)},
    description="ViewSeg's set: NYU-40 ids 1..37 as 0..36 (37 logits); 38, 39, 40 and unlabeled -> 255",
)

#: Eigen & Fergus's 13 classes; each borrows the colour of one NYU-40 class, so e.g. "bed" looks the same in both.
NYU13 = LabelSet(
    name="nyu13",
    class_names=(UNUSED_NAME, *NYU13_CLASSES),
    from_nyu40=NYU40_TO_NYU13,
    palette_from_nyu40={1: 4, 2: 23, 3: 22, 4: 5, 5: 2, 6: 39, 7: 40, 8: 11, 9: 6, 10: 7, 11: 25, 12: 1, 13: 9},
    description="eigen13 ids 1..13 (14 logits, 0 unused); void -> 255",
)

#: The registry: every label set a name can select, in this order.
LABEL_SETS: tuple[LabelSet, ...] = (REPLICA, NYU40, NYU37, NYU13)

#: Names accepted by :func:`get_label_set` (the choice list of every ``--label-set`` option).
LABEL_SET_NAMES: tuple[str, ...] = tuple(s.name for s in LABEL_SETS)

_BY_NAME = MappingProxyType({s.name: s for s in LABEL_SETS})  # names are unique (tests/test_labelmaps.py)


def get_label_set(label_set: str | LabelSet) -> LabelSet:
    """The registered :class:`LabelSet` called ``label_set`` (a :class:`LabelSet` is returned unchanged, so a
    record that is not in :data:`LABEL_SETS` works everywhere a name does).

    Raises:
        ValueError: for a name not in :data:`LABEL_SET_NAMES` (the message names it and lists the valid ones).
    """
    if isinstance(label_set, LabelSet):
        return label_set
    if not isinstance(label_set, str):
        raise TypeError(f"label set must be a name or a LabelSet, got {type(label_set).__name__}")
    if label_set not in _BY_NAME:
        raise ValueError(f"unknown label set {label_set!r}; valid label sets: {', '.join(LABEL_SET_NAMES)}")
    return _BY_NAME[label_set]
