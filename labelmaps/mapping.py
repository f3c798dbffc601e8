"""From Replica class names to every label set, and between label sets.

The chain is fixed::

    Replica class name --REPLICA_TO_NYU40--> NYU-40 id --NYU40_TO_NYU37 / NYU40_TO_NYU13--> nyu37 / nyu13 id
    Replica class name --REPLICA_CLASS_IDS--> replica id            (pseudo-classes -> IGNORE_INDEX)

Replica has no official NYU-40 table. :data:`REPLICA_TO_NYU40` is the project's own: it starts from a
third-party table over the 88 names that occur in the 18 scenes (anything it leaves out -> 40 otherprop),
keeps it except where marked ``DEVIATION``, and extends it to the 17 Replica classes that never occur and to
all five pseudo-classes. Rows the third-party table lacks are marked ``ADDED``.
"""

from __future__ import annotations

import numpy as np

from .nyu import NYU37_NUM_CLASSES, NYU40_CLASSES, NYU40_TO_NYU13_LIST, NYU40_UNLABELED
from .replica import REPLICA_CLASS_IDS, REPLICA_PSEUDO_CLASSES
from .sets import IGNORE_INDEX, LabelSet, get_label_set


class UnknownClassError(KeyError, ValueError):
    """A class name that is neither a Replica class nor a pseudo-class (catchable as KeyError or ValueError)."""

    def __str__(self) -> str:  # KeyError would print the message in quotes
        return str(self.args[0]) if self.args else ""

# fmt: off
#: Replica class or pseudo-class name -> NYU-40 id (0 = unlabeled, which every set maps to IGNORE_INDEX).
#: In Replica id order; covers all 101 classes and the 5 pseudo-classes.
REPLICA_TO_NYU40: dict[str, int] = {
    "backpack": 37,           # ADDED: bag
    "base-cabinet": 3,
    "basket": 40,
    "bathtub": 36,
    "beam": 38,               # ADDED: otherstructure, like pillar
    "beanbag": 6,             # sofa: a seat for lounging, as the third-party table has it
    "bed": 4,
    "bench": 39,
    "bike": 40,
    "bin": 40,
    "blanket": 27,            # towel: NYU-40 has no bedding class; kept from the third-party table (textile)
    "blinds": 13,
    "book": 23,
    "bottle": 40,
    "box": 29,
    "bowl": 40,
    "camera": 40,
    "cabinet": 3,
    "candle": 40,
    "chair": 5,
    "chopping-board": 40,
    "clock": 40,
    "cloth": 21,              # clothes
    "clothing": 21,
    "coaster": 40,
    "comforter": 27,          # towel: same reasoning as blanket
    "computer-keyboard": 40,  # ADDED
    "cup": 40,
    "cushion": 18,            # pillow
    "curtain": 16,
    "ceiling": 22,
    "cooktop": 12,            # counter: a hob set into the counter surface
    "countertop": 12,
    "desk": 14,
    "desk-organizer": 40,
    "desktop-computer": 40,   # ADDED
    "door": 8,
    "exercise-ball": 40,      # ADDED
    "faucet": 40,             # DEVIATION (third party: 34 sink): NYU-v2 labels faucets apart from the basin, as props
    "floor": 2,
    "handbag": 37,
    "hair-dryer": 40,         # ADDED
    "handrail": 38,
    "indoor-plant": 40,
    "knife-block": 40,
    "kitchen-utensil": 40,
    "lamp": 35,
    "laptop": 40,             # ADDED
    "major-appliance": 39,    # DEVIATION (third party: 24 refrigerator): Replica has its own refrigerator class,
                              # so major-appliance is oven / dishwasher / washing machine: built-in furniture blocks
    "mat": 20,                # floor mat
    "microwave": 40,          # ADDED
    "monitor": 25,            # television
    "mouse": 40,              # ADDED
    "nightstand": 32,
    "pan": 40,
    "panel": 38,
    "paper-towel": 26,        # ADDED: paper, like tissue-paper
    "phone": 40,              # ADDED
    "picture": 11,
    "pillar": 38,
    "pillow": 18,
    "pipe": 38,
    "plant-stand": 39,
    "plate": 40,
    "pot": 40,
    "rack": 39,
    "refrigerator": 24,
    "remote-control": 40,
    "scarf": 21,
    "sculpture": 40,
    "shelf": 15,
    "shoe": 40,
    "shower-stall": 28,       # shower curtain: the stall's glass walls play the curtain's part
    "sink": 34,
    "small-appliance": 40,
    "sofa": 6,
    "stair": 38,
    "stool": 5,               # chair
    "switch": 40,
    "table": 7,
    "table-runner": 40,       # ADDED: table linen is a prop
    "tablet": 40,
    "tissue-paper": 26,
    "toilet": 33,
    "toothbrush": 40,         # ADDED
    "towel": 27,
    "tv-screen": 25,
    "tv-stand": 39,
    "umbrella": 40,
    "utensil-holder": 40,
    "vase": 40,
    "vent": 38,
    "wall": 1,
    "wall-cabinet": 3,
    "wall-plug": 40,
    "wardrobe": 39,           # ADDED: otherfurniture (NYU-40 has no wardrobe)
    "window": 9,
    "rug": 20,                # floor mat
    "logo": 40,               # ADDED
    "bag": 37,                # ADDED
    "set-of-clothing": 21,    # ADDED: clothes
    # pseudo-classes (class_id -1 in info_semantic.json)
    "undefined": NYU40_UNLABELED,  # ADDED: no class at all -> ignored in every set
    "non-plane": 38,          # unlabeled structure
    "plane": 38,              # unlabeled structure
    "anonymize_text": 40,     # blurred text on objects
    "anonymize_picture": 11,  # blurred pictures are still pictures
}
# fmt: on

#: NYU-40 id (index 0..40) -> nyu37 id: 1..37 -> 0..36; 0 and 38, 39, 40 -> IGNORE_INDEX. ``(41,) uint8``, read-only.
NYU40_TO_NYU37: np.ndarray = np.array(
    [IGNORE_INDEX] + [i - 1 if i <= NYU37_NUM_CLASSES else IGNORE_INDEX for i in range(1, len(NYU40_CLASSES) + 1)],
    dtype=np.uint8,
)
NYU40_TO_NYU37.flags.writeable = False

#: NYU-40 id (index 0..40) -> NYU-13 id 1..13; 0 -> IGNORE_INDEX. ``(41,) uint8``, read-only.
NYU40_TO_NYU13: np.ndarray = np.array([IGNORE_INDEX, *NYU40_TO_NYU13_LIST], dtype=np.uint8)
NYU40_TO_NYU13.flags.writeable = False


def nyu40_to(label_set: str | LabelSet) -> np.ndarray:
    """Lookup table NYU-40 id -> id in ``label_set`` (``"nyu40"``, ``"nyu37"`` or ``"nyu13"``).

    Returns:
        ``(41,) uint8``, read-only, index = NYU-40 id 0..40; unlabeled (0) and ids outside the set -> IGNORE_INDEX.
    """
    ls = get_label_set(label_set)
    if ls.name == "nyu40":
        table = np.arange(len(NYU40_CLASSES) + 1, dtype=np.uint8)
        table[NYU40_UNLABELED] = IGNORE_INDEX
        table.flags.writeable = False
        return table
    if ls.name == "nyu37":
        return NYU40_TO_NYU37
    if ls.name == "nyu13":
        return NYU40_TO_NYU13
    raise ValueError(f"no mapping from NYU-40 to label set {ls.name!r} (NYU-40 reaches nyu40, nyu37, nyu13)")


def class_id_of(class_name: str, label_set: str | LabelSet) -> int:
    """Id of the Replica class or pseudo-class ``class_name`` in ``label_set``; IGNORE_INDEX when it has none.

    In ``"replica"`` this is Replica's own class id (1..101; pseudo-classes -> IGNORE_INDEX); in the NYU sets it
    goes through :data:`REPLICA_TO_NYU40`.

    Raises:
        UnknownClassError: (a ``KeyError`` and a ``ValueError``) ``class_name`` is neither a Replica class nor a
            pseudo-class; the message names it.
        ValueError: unknown label set.
    """
    ls = get_label_set(label_set)
    if class_name not in REPLICA_TO_NYU40:
        raise UnknownClassError(
            f"unknown Replica class name {class_name!r}: not one of the 101 Replica classes nor a pseudo-class "
            f"({', '.join(REPLICA_PSEUDO_CLASSES)})"
        )
    if ls.name == "replica":
        return REPLICA_CLASS_IDS.get(class_name, IGNORE_INDEX)
    return int(nyu40_to(ls)[REPLICA_TO_NYU40[class_name]])


def conversion_table(src: str | LabelSet, dst: str | LabelSet) -> np.ndarray:
    """Lookup table from class ids of ``src`` to class ids of ``dst``: ``dst_image = table[src_image]``.

    Supported: any set to itself; ``replica`` -> ``nyu40`` / ``nyu37`` / ``nyu13``; ``nyu40`` -> ``nyu37`` /
    ``nyu13``; ``nyu37`` -> ``nyu40`` / ``nyu13``. Other directions lose information and raise ``ValueError``.

    Returns:
        ``(256,) uint8`` indexed by any uint8 value; IGNORE_INDEX and ids ``src`` never produces -> IGNORE_INDEX.
    """
    s, d = get_label_set(src), get_label_set(dst)
    table = np.full(256, IGNORE_INDEX, dtype=np.uint8)
    valid = np.array(sorted(s.valid_ids))  # (V,)
    if s.name == d.name:
        table[valid] = valid
        return table
    if s.name == "replica":
        src_to_nyu40 = {i: REPLICA_TO_NYU40[s.class_names[i]] for i in s.valid_ids}
    elif s.name == "nyu40":
        src_to_nyu40 = {i: i for i in s.valid_ids}
    elif s.name == "nyu37":
        src_to_nyu40 = {i: i + 1 for i in s.valid_ids}
    else:
        src_to_nyu40 = None
    if src_to_nyu40 is None or d.name == "replica":
        raise ValueError(f"no conversion from label set {s.name!r} to {d.name!r}")
    to_dst = nyu40_to(d)  # (41,)
    for i, j in src_to_nyu40.items():
        table[i] = to_dst[j]
    return table
