"""Label vocabularies and the maps between them: Replica -> NYU-40 -> ViewSeg's 37 classes / NYU-13.

Ignore convention
-----------------
There is exactly one void value: :data:`IGNORE_INDEX` = 255. Class images are ``(H, W) uint8``; every pixel
is a class id of one label set or 255. Unlabeled / undefined objects, Replica's pseudo-classes where the set
has no class for them, NYU-40's otherstructure/otherfurniture/otherprop in ``nyu37``, instance id 0
("no object / no hit") and instance ids no object carries all become 255. Losses use ``ignore_index=255`` and
metrics skip it; :func:`colorize` paints it black.

Label sets (:func:`get_label_set`)
---------------------------------
- ``"replica"``: Replica's own class ids 1..101 (102 logits, 0 unused, as ViewSeg's ``n_classes: 102``);
  pseudo-classes ``undefined``, ``non-plane``, ``plane``, ``anonymize_text``, ``anonymize_picture`` -> 255.
- ``"nyu40"``: NYU-40 ids 1..40 (41 logits, 0 unused); unlabeled -> 255.
- ``"nyu37"``: ViewSeg's set, NYU-40 ids 1..37 as 0..36 (37 logits); 38, 39, 40 and unlabeled -> 255.
- ``"nyu13"``: eigen13 ids 1..13 (14 logits, 0 unused); void -> 255.

Stuff is wall, floor and ceiling in every set (``LabelSet.stuff_ids``: replica {93, 40, 31}, nyu40 {1, 2, 22},
nyu37 {0, 1, 21}, nyu13 {12, 5, 3}); every other valid id is a thing (``LabelSet.thing_ids``).

Typical use::

    from viewseg import labelmaps as lm
    table = lm.instance_to_class_table(scene.info, "nyu37")   # (M + 1,) uint8, once per scene
    classes = lm.classes_from_instances(instance_image, table)  # (H, W) uint8
    rgb = lm.colorize(classes, "nyu37")                         # (H, W, 3) uint8

Modules: :mod:`.replica` and :mod:`.nyu` (vocabularies), :mod:`.sets` (LabelSet, palettes, IGNORE_INDEX),
:mod:`.mapping` (Replica -> NYU-40 table, set conversions), :mod:`.lookup` (instance tables, colorize).
"""

from .lookup import NO_INSTANCE, classes_from_instances, colorize, instance_to_class_table
from .mapping import (
    NYU40_TO_NYU13,
    NYU40_TO_NYU37,
    REPLICA_TO_NYU40,
    UnknownClassError,
    class_id_of,
    conversion_table,
    nyu40_to,
)
from .nyu import NYU13_CLASSES, NYU40_CLASSES
from .replica import REPLICA_CLASS_IDS, REPLICA_CLASSES, REPLICA_PSEUDO_CLASSES
from .sets import IGNORE_COLOR, IGNORE_INDEX, LABEL_SET_NAMES, LabelSet, get_label_set

__all__ = [
    "IGNORE_COLOR",
    "IGNORE_INDEX",
    "LABEL_SET_NAMES",
    "NO_INSTANCE",
    "NYU13_CLASSES",
    "NYU40_CLASSES",
    "NYU40_TO_NYU13",
    "NYU40_TO_NYU37",
    "REPLICA_CLASSES",
    "REPLICA_CLASS_IDS",
    "REPLICA_PSEUDO_CLASSES",
    "REPLICA_TO_NYU40",
    "LabelSet",
    "UnknownClassError",
    "class_id_of",
    "classes_from_instances",
    "colorize",
    "conversion_table",
    "get_label_set",
    "instance_to_class_table",
    "nyu40_to",
]
