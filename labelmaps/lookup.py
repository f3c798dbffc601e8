"""Whole-image lookups: instance images -> class images -> colours.

Instance images (from the renderer, one Replica instance id per pixel) use **instance id 0 for "no object /
no hit"**; ids that no object of the scene carries, ids beyond the scene's table (e.g. a ray caster's
``0xFFFFFFFF`` miss) and negative ids mean the same. All of them become :data:`~.sets.IGNORE_INDEX`::

    table = instance_to_class_table(scene.info, "nyu37")   # once per scene
    classes = classes_from_instances(instance_image, table)  # per frame; or table[instance_image] when in range
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .mapping import class_id_of
from .sets import IGNORE_COLOR, IGNORE_INDEX, LabelSet, get_label_set

if TYPE_CHECKING:  # only for annotations: labelmaps does not depend on the scenes stage at run time
    from viewseg.scenes.types import SemanticInfo

#: Instance id meaning "no object / no hit"; it never names an object.
NO_INSTANCE = 0


def instance_to_class_table(info: SemanticInfo, label_set: str | LabelSet) -> np.ndarray:
    """Per-scene lookup table instance id -> class id of ``label_set``.

    Built from ``info.objects[].class_name`` (not ``info.id_to_label``, which gives -1 for every
    pseudo-object), so pseudo-objects get their NYU-40 class where the set has one (e.g. ``anonymize_picture``
    -> picture) and IGNORE_INDEX otherwise.

    Args:
        info:      the scene's ``info_semantic.json``; object ids must be unique and >= 1.
        label_set: target set (name or :class:`~.sets.LabelSet`).

    Returns:
        ``(M + 1,) uint8`` with M = the largest instance id in ``info.objects`` or ``info.id_to_label``
        (at least 0). Entry 0 (:data:`NO_INSTANCE`) and ids no object carries are IGNORE_INDEX.

    Raises:
        ValueError: duplicate or non-positive object id; unknown label set.
        UnknownClassError: an object's class name is neither a Replica class nor a pseudo-class.
    """
    ls = get_label_set(label_set)
    ids = [int(o.id) for o in info.objects]
    if any(i <= NO_INSTANCE for i in ids):
        raise ValueError(f"object ids must be >= 1 (id {NO_INSTANCE} means no object); got {min(ids)}")
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"duplicate object ids in info_semantic.json: {dup}")
    size = max([0, len(info.id_to_label) - 1, *ids]) + 1
    table = np.full(size, IGNORE_INDEX, dtype=np.uint8)  # (M + 1,)
    for obj in info.objects:
        table[obj.id] = class_id_of(obj.class_name, ls)
    return table


def classes_from_instances(instance_image: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Class image from an instance image and a table from :func:`instance_to_class_table`.

    Like ``table[instance_image]``, but instance ids ``>= len(table)`` and negative ids give IGNORE_INDEX
    instead of an ``IndexError`` or a wrap-around.

    Args:
        instance_image: integer array of any shape, e.g. ``(H, W)`` uint16 / int32 / uint32 instance ids.
        table:          ``(M + 1,) uint8`` instance id -> class id.

    Returns:
        uint8 array of ``instance_image``'s shape.
    """
    ids = np.asarray(instance_image)
    if not np.issubdtype(ids.dtype, np.integer):
        raise TypeError(f"instance image must be an integer array, got dtype {ids.dtype}")
    table = np.asarray(table)
    if table.ndim != 1 or table.dtype != np.uint8:
        raise ValueError(f"table must be 1-D uint8, got shape {table.shape} dtype {table.dtype}")
    n = len(table)
    ext = np.append(table, np.uint8(IGNORE_INDEX))  # (n + 1,): index n is "beyond the table"
    if ids.dtype.kind == "u" and ids.dtype.itemsize >= np.dtype(np.intp).itemsize:
        ids = np.minimum(ids, n).astype(np.intp)  # uint64 does not cast safely to an index
    out = np.take(ext, ids, mode="clip")  # ids > n clip to n -> IGNORE_INDEX
    if ids.dtype.kind == "i":
        out[ids < 0] = IGNORE_INDEX  # negatives clipped to 0; make them IGNORE whatever table[0] holds
    return out


def colorize(class_image: np.ndarray, label_set: str | LabelSet) -> np.ndarray:
    """RGB visualisation of a class image with the set's palette.

    IGNORE_INDEX and ids the set never produces (e.g. an argmax landing on the unused id 0) are black
    (:data:`~.sets.IGNORE_COLOR`).

    Args:
        class_image: integer array of any shape ``S`` (usually ``(H, W) uint8``) with values in 0..255.
        label_set:   name or :class:`~.sets.LabelSet`.

    Returns:
        ``S + (3,)`` uint8 RGB.

    Raises:
        ValueError: values outside 0..255. TypeError: non-integer input.
    """
    ls = get_label_set(label_set)
    img = np.asarray(class_image)
    if not np.issubdtype(img.dtype, np.integer):
        raise TypeError(f"class image must be an integer array, got dtype {img.dtype}")
    if img.dtype != np.uint8 and img.size and (img.min() < 0 or img.max() > 255):
        raise ValueError(f"class image values must lie in 0..255, got {img.min()}..{img.max()}")
    lut = np.empty((256, 3), dtype=np.uint8)
    lut[:] = IGNORE_COLOR
    valid = np.array(sorted(ls.valid_ids))  # (V,)
    lut[valid] = ls.palette[valid]
    return lut[img]
