"""Lookups through the label sets: class ids of Replica names, set-to-set tables, instance and class images.

- :func:`class_id_of`: a Replica class or pseudo-class name -> its id in a set (through NYU-40, or directly in
  the source vocabulary, Replica's own set).
- :func:`conversion_table` / :func:`nyu40_to`: ``(256,)`` / ``(41,)`` uint8 lookup tables between sets.
- :func:`instance_to_class_table`, :func:`classes_from_instances`: instance images -> class images.
- :func:`colorize`: class images -> RGB.

Instance images (from the renderer, one Replica instance id per pixel) use **instance id 0 for "no object /
no hit"**; ids that no object of the scene carries, ids beyond the scene's table (e.g. a ray caster's
``0xFFFFFFFF`` miss) and negative ids mean the same. All of them become :data:`~.sets.IGNORE_INDEX`::

    table = instance_to_class_table(scene.info, "nyu37")   # once per scene
    classes = classes_from_instances(instance_image, table)  # per frame; or table[instance_image] when in range
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from .mapping import REPLICA_TO_NYU40
from .registry import LABEL_SETS, get_label_set
from .replica import REPLICA_PSEUDO_CLASSES
from .sets import IGNORE_COLOR, IGNORE_INDEX, LabelSet

#: Instance id meaning "no object / no hit"; it never names an object.
NO_INSTANCE = 0


class SceneObject(Protocol):
    """What :func:`instance_to_class_table` reads of one object (e.g. ``viewseg.scenes.types.SemanticObject``)."""

    @property
    def id(self) -> int: ...

    @property
    def class_name(self) -> str: ...


class SceneObjects(Protocol):
    """What :func:`instance_to_class_table` reads of a scene's ``info_semantic.json`` (e.g.
    ``viewseg.scenes.types.SemanticInfo``): its objects and its instance id -> class id list."""

    @property
    def objects(self) -> Sequence[SceneObject]: ...

    @property
    def id_to_label(self) -> Sequence[int]: ...


class UnknownClassError(KeyError, ValueError):
    """A class name that is neither a Replica class nor a pseudo-class (catchable as KeyError or ValueError)."""

    def __str__(self) -> str:  # KeyError would print the message in quotes
        return str(self.args[0]) if self.args else ""


def class_id_of(class_name: str, label_set: str | LabelSet) -> int:
    """Id of the Replica class or pseudo-class ``class_name`` in ``label_set``; IGNORE_INDEX when it has none.

    In the source vocabulary (``"replica"``) this is Replica's own class id (1..101; pseudo-classes ->
    IGNORE_INDEX); in every other set it is ``from_nyu40[REPLICA_TO_NYU40[class_name]]``.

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
    if ls.from_nyu40 is None:  # the source vocabulary: Replica's own ids, none for pseudo-classes
        cid = ls.class_id(class_name)
        return IGNORE_INDEX if cid is None else cid
    return int(ls.from_nyu40[REPLICA_TO_NYU40[class_name]])


def nyu40_to(label_set: str | LabelSet) -> np.ndarray:
    """Lookup table NYU-40 id -> id in ``label_set`` (every set but the source vocabulary ``"replica"``).

    Returns:
        ``(41,) uint8``, read-only, index = NYU-40 id 0..40; unlabeled (0) and ids outside the set -> IGNORE_INDEX.
    """
    ls = get_label_set(label_set)
    if ls.from_nyu40 is None:
        reached = ", ".join(s.name for s in LABEL_SETS if s.from_nyu40 is not None)
        raise ValueError(f"no mapping from NYU-40 to label set {ls.name!r} (NYU-40 reaches {reached})")
    return ls.from_nyu40


def conversion_table(src: str | LabelSet, dst: str | LabelSet) -> np.ndarray:
    """Lookup table from class ids of ``src`` to class ids of ``dst``: ``dst_image = table[src_image]``.

    Any set converts to itself. Otherwise the table goes through NYU-40, ``dst.from_nyu40[src.to_nyu40[id]]``:
    ``src`` needs a way to NYU-40 (``replica``, ``nyu40``, ``nyu37``) and ``dst`` a table from it (``nyu40``,
    ``nyu37``, ``nyu13``). Other directions lose information and raise ``ValueError``.

    Returns:
        ``(256,) uint8`` indexed by any uint8 value; IGNORE_INDEX and ids ``src`` never produces -> IGNORE_INDEX.
    """
    s, d = get_label_set(src), get_label_set(dst)
    table = np.full(256, IGNORE_INDEX, dtype=np.uint8)
    valid = np.array(sorted(s.valid_ids))  # (V,)
    if s.name == d.name:
        table[valid] = valid
        return table
    if s.to_nyu40 is None or d.from_nyu40 is None:
        raise ValueError(f"no conversion from label set {s.name!r} to {d.name!r}")
    table[valid] = d.from_nyu40[s.to_nyu40[valid]]
    return table


def instance_to_class_table(info: SceneObjects, label_set: str | LabelSet) -> np.ndarray:
    """Per-scene lookup table instance id -> class id of ``label_set``.

    Built from ``info.objects[].class_name`` (not ``info.id_to_label``, which gives -1 for every
    pseudo-object), so pseudo-objects get their NYU-40 class where the set has one (e.g. ``anonymize_picture``
    -> picture) and IGNORE_INDEX otherwise.

    Args:
        info:      the scene's ``info_semantic.json`` (:class:`SceneObjects`); object ids must be unique, >= 1.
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
