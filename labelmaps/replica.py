"""Replica's semantic classes, exactly as every ``habitat/info_semantic.json`` lists them.

Class ids 1..101 are identical in every Replica scene. Objects whose class is not one of them carry
``class_id = -1`` and one of the pseudo-class names in :data:`REPLICA_PSEUDO_CLASSES`; a label set must
therefore be looked up by *class name* (``objects[].class_name``), never by class id alone.
"""

from __future__ import annotations

#: Replica class names; the class with id ``i`` is ``REPLICA_CLASSES[i - 1]`` (ids 1..101).
REPLICA_CLASSES: tuple[str, ...] = (
    "backpack", "base-cabinet", "basket", "bathtub", "beam", "beanbag", "bed", "bench", "bike", "bin",
    "blanket", "blinds", "book", "bottle", "box", "bowl", "camera", "cabinet", "candle", "chair",
    "chopping-board", "clock", "cloth", "clothing", "coaster", "comforter", "computer-keyboard", "cup",
    "cushion", "curtain", "ceiling", "cooktop", "countertop", "desk", "desk-organizer", "desktop-computer",
    "door", "exercise-ball", "faucet", "floor", "handbag", "hair-dryer", "handrail", "indoor-plant",
    "knife-block", "kitchen-utensil", "lamp", "laptop", "major-appliance", "mat", "microwave", "monitor",
    "mouse", "nightstand", "pan", "panel", "paper-towel", "phone", "picture", "pillar", "pillow", "pipe",
    "plant-stand", "plate", "pot", "rack", "refrigerator", "remote-control", "scarf", "sculpture", "shelf",
    "shoe", "shower-stall", "sink", "small-appliance", "sofa", "stair", "stool", "switch", "table",
    "table-runner", "tablet", "tissue-paper", "toilet", "toothbrush", "towel", "tv-screen", "tv-stand",
    "umbrella", "utensil-holder", "vase", "vent", "wall", "wall-cabinet", "wall-plug", "wardrobe", "window",
    "rug", "logo", "bag", "set-of-clothing",
)

#: Names used by Replica objects whose ``class_id`` is -1.
REPLICA_PSEUDO_CLASSES: tuple[str, ...] = ("undefined", "non-plane", "plane", "anonymize_text", "anonymize_picture")

#: class name -> Replica class id (1..101).
REPLICA_CLASS_IDS: dict[str, int] = {name: i + 1 for i, name in enumerate(REPLICA_CLASSES)}

