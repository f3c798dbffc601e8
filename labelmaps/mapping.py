"""The tables between vocabularies: Replica class names -> NYU-40, and NYU-40 -> ViewSeg's 37 classes / NYU-13.

Every label set is reached through NYU-40::

    Replica class name --REPLICA_TO_NYU40--> NYU-40 id --LabelSet.from_nyu40--> id of the set
    Replica class name --(the source vocabulary, Replica's own set)--> replica id   (pseudo-classes -> IGNORE_INDEX)

The records that use these tables are in :mod:`.registry`; the functions that follow the chain in :mod:`.lookup`.

Replica has no official NYU-40 table. :data:`REPLICA_TO_NYU40` is the project's own: it starts from a
third-party table over the 88 names that occur in the 18 scenes (anything it leaves out -> 40 otherprop),
keeps it except where marked ``DEVIATION``, and extends it to the 17 Replica classes that never occur and to
all five pseudo-classes. Rows the third-party table lacks are marked ``ADDED``.
"""

from __future__ import annotations

import numpy as np

from .nyu import NYU37_NUM_CLASSES, NYU40_CLASSES, NYU40_TO_NYU13_LIST, NYU40_UNLABELED
from .sets import IGNORE_INDEX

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
