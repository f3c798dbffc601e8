"""Label vocabularies and the maps between them: Replica -> NYU-40 -> every label set.

Label-value conventions
-----------------------
There is exactly one void value: :data:`IGNORE_INDEX` = 255. Class images are ``(H, W) uint8``; every pixel
is a class id of one label set or 255. Unlabeled / undefined objects, Replica's pseudo-classes where the set
has no class for them, NYU-40's otherstructure/otherfurniture/otherprop in ``nyu37``, instance id 0
("no object / no hit") and instance ids no object carries all become 255. Losses use ``ignore_index=255`` and
metrics skip it; :func:`colorize` paints it black. A *prediction* may hold one more value,
:data:`NO_PREDICTION` = -1, where a method produced nothing (CloudSeg's holes): wrong for the true class and
no class's false positive (see :mod:`viewseg.eval.metrics`).

Label sets (:func:`get_label_set`, :data:`LABEL_SETS`)
-----------------------------------------------------
Each set is one :class:`LabelSet` record in the registry :mod:`.registry`. Every set is reached through NYU-40:
a Replica class name goes to an NYU-40 id (:data:`REPLICA_TO_NYU40`), then through the set's ``from_nyu40``
table. Replica's own set is the source vocabulary: it has no table from NYU-40, its ids are Replica's class ids,
and its ``to_nyu40`` table is the first leg of every conversion out of it.

- ``"replica"``: Replica's own class ids 1..101 (102 logits, 0 unused, as ViewSeg's ``n_classes: 102``);
  pseudo-classes ``undefined``, ``non-plane``, ``plane``, ``anonymize_text``, ``anonymize_picture`` -> 255.
- ``"nyu40"``: NYU-40 ids 1..40 (41 logits, 0 unused); unlabeled -> 255.
- ``"nyu37"``: ViewSeg's set, NYU-40 ids 1..37 as 0..36 (37 logits); 38, 39, 40 and unlabeled -> 255.
- ``"nyu13"``: eigen13 ids 1..13 (14 logits, 0 unused); void -> 255.

Stuff is wall, floor and ceiling in every set (``LabelSet.stuff_ids``: replica {93, 40, 31}, nyu40 {1, 2, 22},
nyu37 {0, 1, 21}, nyu13 {12, 5, 3}); every other valid id is a thing (``LabelSet.thing_ids``).

Adding a label set
------------------
A new set is one record plus its table from NYU-40; no function changes. E.g. ScanNet-20:

1. In :mod:`.mapping`, its table ``NYU40_TO_SCANNET20``: 41 entries, NYU-40 id 0..40 -> the set's id, or
   ``IGNORE_INDEX`` for NYU-40 ids it drops (entry 0, unlabeled, is always ``IGNORE_INDEX``).
2. In :mod:`.registry`, its record, appended to :data:`LABEL_SETS`::

       SCANNET20 = LabelSet(
           name="scannet20",
           class_names=(UNUSED_NAME, "wall", "floor", ...),   # id -> name; "unused" for ids never produced
           from_nyu40=NYU40_TO_SCANNET20,
           palette_from_nyu40={1: 1, 2: 2, ...},              # id -> NYU-40 id whose colour it takes
           stuff_names=("wall", "floor"),                     # default wall, floor, ceiling
           description="ScanNet's 20 benchmark classes (21 logits, 0 unused)",
       )

   The record derives and checks the rest (valid ids, stuff ids, palette: ids without a seed get generated
   colours; the way back to NYU-40 when the table is one-to-one). :data:`LABEL_SET_NAMES` (every
   ``--label-set`` choice list) follows the registry. A record also works unregistered: every function takes a
   :class:`LabelSet` wherever it takes a name (``tests/test_labelmaps.py`` runs a toy set that way).

Typical use::

    from viewseg import labelmaps as lm
    table = lm.instance_to_class_table(scene.info, "nyu37")   # (M + 1,) uint8, once per scene
    classes = lm.classes_from_instances(instance_image, table)  # (H, W) uint8
    rgb = lm.colorize(classes, "nyu37")                         # (H, W, 3) uint8

Modules: :mod:`.replica` and :mod:`.nyu` (vocabularies), :mod:`.sets` (IGNORE_INDEX, NO_PREDICTION, the
LabelSet record, palettes), :mod:`.mapping` (Replica -> NYU-40 and NYU-40 -> set tables), :mod:`.registry`
(the records, get_label_set), :mod:`.lookup` (class ids of names, conversions, instance tables, colorize).
"""

from .lookup import (
    NO_INSTANCE,
    SceneObjects,
    UnknownClassError,
    class_id_of,
    classes_from_instances,
    colorize,
    conversion_table,
    instance_to_class_table,
    nyu40_to,
)
from .mapping import NYU40_TO_NYU13, NYU40_TO_NYU37, REPLICA_TO_NYU40
from .nyu import NYU13_CLASSES, NYU40_CLASSES
from .registry import LABEL_SET_NAMES, LABEL_SETS, get_label_set
from .replica import REPLICA_CLASS_IDS, REPLICA_CLASSES, REPLICA_PSEUDO_CLASSES
from .sets import IGNORE_COLOR, IGNORE_INDEX, NO_PREDICTION, UNUSED_NAME, LabelSet

__all__ = [
    "IGNORE_COLOR",
    "IGNORE_INDEX",
    "LABEL_SETS",
    "LABEL_SET_NAMES",
    "NO_INSTANCE",
    "NO_PREDICTION",
    "NYU13_CLASSES",
    "NYU40_CLASSES",
    "NYU40_TO_NYU13",
    "NYU40_TO_NYU37",
    "REPLICA_CLASSES",
    "REPLICA_CLASS_IDS",
    "REPLICA_PSEUDO_CLASSES",
    "REPLICA_TO_NYU40",
    "UNUSED_NAME",
    "LabelSet",
    "SceneObjects",
    "UnknownClassError",
    "class_id_of",
    "classes_from_instances",
    "colorize",
    "conversion_table",
    "get_label_set",
    "instance_to_class_table",
    "nyu40_to",
]
