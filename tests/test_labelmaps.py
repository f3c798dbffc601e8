"""Tests for viewseg.labelmaps: the Replica -> NYU-40 table, label sets, palettes and whole-image lookups."""

from __future__ import annotations

import numpy as np
import pytest

from viewseg import labelmaps as lm
from viewseg.labelmaps.replica import REPLICA_CLASS_IDS, REPLICA_CLASSES, REPLICA_PSEUDO_CLASSES
from viewseg.scenes.types import SemanticInfo, SemanticObject

IGNORE = 255

# ---------------------------------------------------------------------------------------------------------------
# The mapping table


@pytest.mark.parametrize(
    "name, nyu40, nyu13",
    [
        ("bed", 4, 1),  # bed
        ("ceiling", 22, 3),  # ceiling
        ("wall", 1, 12),
        ("floor", 2, 5),
        ("door", 8, 12),  # door -> wall in NYU-13
        ("blinds", 13, 13),  # blinds -> window
        ("window", 9, 13),
        ("tv-screen", 25, 11),  # television -> tv
        ("monitor", 25, 11),
        ("cushion", 18, 7),  # pillow -> objects
        ("pillow", 18, 7),
        ("mat", 20, 5),  # floor mat -> floor
        ("rug", 20, 5),
        ("book", 23, 2),  # books
        ("chair", 5, 4),
        ("sofa", 6, 9),
        ("table", 7, 10),
        ("picture", 11, 8),
        ("cabinet", 3, 6),  # furniture
        ("countertop", 12, 6),
        ("lamp", 35, 7),
        ("nightstand", 32, 6),
        ("curtain", 16, 13),
        ("refrigerator", 24, 6),
        ("toilet", 33, 7),
        ("bin", 40, 7),  # otherprop
        ("indoor-plant", 40, 7),
        ("backpack", 37, 7),  # bag
        ("bag", 37, 7),
        ("handbag", 37, 7),
        ("set-of-clothing", 21, 7),  # clothes
        ("wardrobe", 39, 6),  # otherfurniture
        ("beam", 38, 7),  # otherstructure
        ("towel", 27, 7),
        ("blanket", 27, 7),
        ("comforter", 27, 7),
        ("anonymize_picture", 11, 8),  # pseudo-class kept as picture
        ("non-plane", 38, 7),
    ],
)
def test_important_rows(name, nyu40, nyu13):
    assert lm.REPLICA_TO_NYU40[name] == nyu40
    assert lm.class_id_of(name, "nyu40") == nyu40
    assert lm.class_id_of(name, "nyu13") == nyu13


@pytest.mark.parametrize(
    "name, nyu37",
    [("wall", 0), ("floor", 1), ("ceiling", 21), ("bed", 3), ("tv-screen", 24), ("backpack", 36), ("door", 7)]
    + [(n, IGNORE) for n in ("bin", "vase", "vent", "pillar", "tv-stand", "wardrobe", "undefined", "plane")],
)
def test_nyu37_rows(name, nyu37):
    assert lm.class_id_of(name, "nyu37") == nyu37


def test_nyu40_to_nyu37_rule():
    t = lm.NYU40_TO_NYU37
    assert t.shape == (41,) and t.dtype == np.uint8
    assert t[0] == IGNORE  # unlabeled
    assert list(t[1:38]) == list(range(37))
    assert list(t[38:]) == [IGNORE] * 3  # otherstructure, otherfurniture, otherprop


def test_nyu40_to_nyu13_table():
    t = lm.NYU40_TO_NYU13
    assert t.shape == (41,) and t.dtype == np.uint8
    assert t[0] == IGNORE
    assert set(t[1:].tolist()) == set(range(1, 14))  # every NYU-13 class is reached, nothing else
    assert (t[8], t[13], t[20], t[22], t[25], t[3]) == (12, 13, 5, 3, 11, 6)  # door, blinds, mat, ceiling, tv, cabinet


def test_table_is_complete():
    names = set(REPLICA_CLASSES) | set(REPLICA_PSEUDO_CLASSES)
    assert len(REPLICA_CLASSES) == 101 and len(REPLICA_PSEUDO_CLASSES) == 5
    assert set(lm.REPLICA_TO_NYU40) == names
    for name, v in lm.REPLICA_TO_NYU40.items():
        assert isinstance(v, int) and 0 <= v <= 40, name
    # Only "undefined" means "no class"; every real Replica class has an NYU-40 class.
    assert [n for n, v in lm.REPLICA_TO_NYU40.items() if v == 0] == ["undefined"]
    for name in names:
        for s in lm.LABEL_SET_NAMES:
            cid = lm.class_id_of(name, s)
            assert cid == IGNORE or cid in lm.get_label_set(s).valid_ids, (name, s)


def test_replica_set_uses_replica_ids_and_ignores_pseudo_classes():
    for name, cid in REPLICA_CLASS_IDS.items():
        assert lm.class_id_of(name, "replica") == cid
    assert lm.class_id_of("bed", "replica") == 7 and lm.class_id_of("set-of-clothing", "replica") == 101
    for name in REPLICA_PSEUDO_CLASSES:
        assert lm.class_id_of(name, "replica") == IGNORE
    assert all(lm.class_id_of("undefined", s) == IGNORE for s in lm.LABEL_SET_NAMES)


def test_unknown_class_name_error_names_it():
    with pytest.raises(KeyError, match="not-a-class"):
        lm.class_id_of("not-a-class", "nyu40")
    with pytest.raises(ValueError, match="Bed"):  # also a ValueError; names are case-sensitive
        lm.class_id_of("Bed", "replica")


def test_conversion_tables_agree_with_class_id_of():
    for dst in ("nyu40", "nyu37", "nyu13"):
        t = lm.conversion_table("replica", dst)
        assert t.shape == (256,) and t.dtype == np.uint8
        for name, cid in REPLICA_CLASS_IDS.items():
            assert t[cid] == lm.class_id_of(name, dst), (name, dst)
        assert t[0] == IGNORE and t[IGNORE] == IGNORE
    assert lm.conversion_table("nyu37", "nyu13")[0] == 12  # wall
    assert lm.conversion_table("nyu37", "nyu40")[21] == 22  # ceiling
    assert lm.conversion_table("nyu40", "nyu37")[40] == IGNORE
    same = lm.conversion_table("nyu13", "nyu13")
    assert list(same[1:14]) == list(range(1, 14)) and same[0] == IGNORE and same[14] == IGNORE
    with pytest.raises(ValueError, match="nyu13"):
        lm.conversion_table("nyu13", "nyu40")
    with pytest.raises(ValueError, match="replica"):
        lm.conversion_table("nyu40", "replica")


# ---------------------------------------------------------------------------------------------------------------
# Label sets


@pytest.mark.parametrize(
    "name, num_classes, stuff",
    [("replica", 102, {93, 40, 31}), ("nyu40", 41, {1, 2, 22}), ("nyu37", 37, {0, 1, 21}), ("nyu13", 14, {12, 5, 3})],
)
def test_label_set_shapes_and_stuff(name, num_classes, stuff):
    ls = lm.get_label_set(name)
    assert ls.name == name
    assert ls.num_classes == num_classes == len(ls.class_names)
    assert ls.stuff_ids == frozenset(stuff)
    assert {ls.class_names[i] for i in ls.stuff_ids} == {"wall", "floor", "ceiling"}
    assert ls.thing_ids == ls.valid_ids - ls.stuff_ids and not (ls.thing_ids & ls.stuff_ids)
    assert IGNORE not in ls.valid_ids and max(ls.valid_ids) == num_classes - 1
    one_based = name != "nyu37"
    assert (0 not in ls.valid_ids) == one_based
    assert (ls.class_names[0] == "unused") == one_based
    assert all(ls.class_names[i] != "unused" for i in ls.valid_ids)


def test_label_set_names_line_up_with_vocabularies():
    assert lm.get_label_set("nyu37").class_names == lm.NYU40_CLASSES[:37]
    assert lm.get_label_set("nyu40").class_names[1:] == lm.NYU40_CLASSES
    assert lm.get_label_set("nyu13").class_names[12] == "wall"
    assert lm.get_label_set("replica").class_names[7] == "bed"
    assert lm.get_label_set("nyu37").class_name(IGNORE) == "ignore"


@pytest.mark.parametrize("name", ["replica", "nyu40", "nyu37", "nyu13"])
def test_palette_unique_and_never_black(name):
    ls = lm.get_label_set(name)
    assert ls.palette.shape == (ls.num_classes, 3) and ls.palette.dtype == np.uint8
    colors = ls.palette[sorted(ls.valid_ids)]
    assert len(np.unique(colors, axis=0)) == len(colors)
    assert not (colors == 0).all(axis=1).any()
    with pytest.raises(ValueError):  # shared, cached: must be read-only
        ls.palette[1] = 0


def test_label_sets_share_wall_floor_ceiling_colours():
    def colour(set_name, class_name):
        ls = lm.get_label_set(set_name)
        return tuple(ls.palette[ls.class_names.index(class_name)])

    for c in ("wall", "floor", "ceiling"):
        assert len({colour(s, c) for s in lm.LABEL_SET_NAMES}) == 1, c


def test_unknown_label_set_error_names_it_and_lists_valid():
    with pytest.raises(ValueError, match="nyu41") as e:
        lm.get_label_set("nyu41")
    assert all(n in str(e.value) for n in lm.LABEL_SET_NAMES)
    with pytest.raises(ValueError, match="ade20k"):
        lm.class_id_of("bed", "ade20k")


# ---------------------------------------------------------------------------------------------------------------
# Instance images -> class images -> colours


def _info() -> SemanticInfo:
    """A tiny scene: ids 1..9 with gaps (3, 6, 8) and three pseudo-objects (class_id -1)."""
    objects = [
        SemanticObject(id=1, class_id=93, class_name="wall"),
        SemanticObject(id=2, class_id=7, class_name="bed"),
        SemanticObject(id=4, class_id=-1, class_name="anonymize_picture"),
        SemanticObject(id=5, class_id=-1, class_name="undefined"),
        SemanticObject(id=7, class_id=-1, class_name="non-plane"),
        SemanticObject(id=9, class_id=87, class_name="tv-screen"),
    ]
    id_to_label = [-2, 93, 7, -1, -1, -1, -1, -1, -1, 87]  # as in info_semantic.json: pseudo/gaps are -1
    classes = [(i, n) for n, i in REPLICA_CLASS_IDS.items()]
    return SemanticInfo(classes=classes, objects=objects, id_to_label=id_to_label)


def _reference_classes(instance_image: np.ndarray, info: SemanticInfo, label_set: str | lm.LabelSet) -> np.ndarray:
    """Slow, obvious per-pixel version of instance_to_class_table + classes_from_instances."""
    by_id = info.class_name_by_instance()
    out = np.empty(instance_image.shape, dtype=np.uint8)
    for idx, inst in np.ndenumerate(instance_image):
        name = by_id.get(int(inst))
        out[idx] = IGNORE if name is None else lm.class_id_of(name, label_set)
    return out


def test_instance_table_from_class_names():
    info = _info()
    t = lm.instance_to_class_table(info, "nyu40")
    assert t.shape == (10,) and t.dtype == np.uint8
    assert t.tolist() == [IGNORE, 1, 4, IGNORE, 11, IGNORE, IGNORE, 38, IGNORE, 25]
    # id_to_label says -1 for the anonymized picture; the table goes through class_name and keeps it.
    assert t[4] == 11
    r = lm.instance_to_class_table(info, lm.get_label_set("replica"))
    assert r.tolist() == [IGNORE, 93, 7, IGNORE, IGNORE, IGNORE, IGNORE, IGNORE, IGNORE, 87]
    n37 = lm.instance_to_class_table(info, "nyu37")
    assert n37.tolist() == [IGNORE, 0, 3, IGNORE, 10, IGNORE, IGNORE, IGNORE, IGNORE, 24]


def test_instance_table_covers_ids_beyond_id_to_label():
    info = _info()
    info.objects.append(SemanticObject(id=14, class_id=40, class_name="floor"))
    t = lm.instance_to_class_table(info, "nyu13")
    assert t.shape == (15,) and t[14] == 5 and t[10:14].tolist() == [IGNORE] * 4


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.uint16, np.uint32, np.uint64])
def test_classes_from_instances_matches_reference(dtype):
    info = _info()
    rng = np.random.default_rng(0)
    image = rng.integers(0, 13, size=(6, 7)).astype(dtype)  # ids 10..12 are past the table (size 10)
    image[0, :4] = [0, 3, 12, 9]  # no hit, a gap, out of range, tv
    if np.issubdtype(dtype, np.signedinteger):
        image[1, 0] = -1
    else:
        image[1, 0] = np.iinfo(dtype).max  # e.g. a ray caster's 0xFFFFFFFF miss
    for s in lm.LABEL_SET_NAMES:
        table = lm.instance_to_class_table(info, s)
        got = lm.classes_from_instances(image, table)
        assert got.shape == image.shape and got.dtype == np.uint8
        np.testing.assert_array_equal(got, _reference_classes(image, info, s))
    got = lm.classes_from_instances(image, lm.instance_to_class_table(info, "nyu40"))
    assert got[0, :4].tolist() == [IGNORE, IGNORE, IGNORE, 25] and got[1, 0] == IGNORE


def test_classes_from_instances_negative_ids_ignore_whatever_table0_holds():
    table = np.array([5, 6], dtype=np.uint8)  # a table whose entry 0 is not IGNORE
    got = lm.classes_from_instances(np.array([-1, 0, 1, 2, -7], dtype=np.int16), table)
    assert got.tolist() == [IGNORE, 5, 6, IGNORE, IGNORE]


def test_classes_from_instances_rejects_float_images():
    with pytest.raises(TypeError):
        lm.classes_from_instances(np.zeros((2, 2), np.float32), lm.instance_to_class_table(_info(), "nyu40"))


def test_instance_table_errors():
    info = _info()
    info.objects.append(SemanticObject(id=11, class_id=-1, class_name="mystery-thing"))
    with pytest.raises(KeyError, match="mystery-thing"):
        lm.instance_to_class_table(info, "nyu40")
    dup = _info()
    dup.objects.append(SemanticObject(id=2, class_id=20, class_name="chair"))
    with pytest.raises(ValueError, match="duplicate"):
        lm.instance_to_class_table(dup, "nyu40")
    zero = _info()
    zero.objects.append(SemanticObject(id=0, class_id=20, class_name="chair"))
    with pytest.raises(ValueError, match="no object"):
        lm.instance_to_class_table(zero, "nyu40")


def test_colorize():
    ls = lm.get_label_set("nyu40")
    classes = np.array([[1, 22, IGNORE], [0, 40, 2]], dtype=np.uint8)
    rgb = lm.colorize(classes, "nyu40")
    assert rgb.shape == (2, 3, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[0, 0], ls.palette[1])
    np.testing.assert_array_equal(rgb[0, 1], ls.palette[22])
    np.testing.assert_array_equal(rgb[1, 1], ls.palette[40])
    assert rgb[0, 2].tolist() == [0, 0, 0]  # ignore
    assert rgb[1, 0].tolist() == [0, 0, 0]  # unused id 0
    assert not (rgb[[0, 0, 1], [0, 1, 1]] == 0).all(axis=1).any()
    wide = lm.colorize(classes.astype(np.int64), lm.get_label_set("nyu40"))
    np.testing.assert_array_equal(wide, rgb)
    with pytest.raises(ValueError):
        lm.colorize(np.array([[256]]), "nyu40")
    with pytest.raises(ValueError):
        lm.colorize(np.array([[-1]]), "nyu40")


# ---------------------------------------------------------------------------------------------------------------
# The registry and a new set defined by one record


def test_registry_lists_every_set_once():
    assert lm.LABEL_SET_NAMES == tuple(s.name for s in lm.LABEL_SETS) == ("replica", "nyu40", "nyu37", "nyu13")
    for record in lm.LABEL_SETS:
        assert lm.get_label_set(record.name) is record and lm.get_label_set(record) is record
    assert [s.name for s in lm.LABEL_SETS if s.is_source] == ["replica"]  # the one set NYU-40 cannot reach
    assert lm.NO_PREDICTION == -1 and lm.NO_PREDICTION != IGNORE


def _toy_set() -> lm.LabelSet:
    """wall / floor / other: one record and its table from NYU-40, nothing else."""
    from_nyu40 = [IGNORE] + [2] * 40  # unlabeled -> ignore, every class -> other ...
    from_nyu40[1], from_nyu40[2] = 0, 1  # ... but wall and floor
    return lm.LabelSet(
        name="toy3",
        class_names=("wall", "floor", "other"),
        from_nyu40=from_nyu40,
        palette_from_nyu40={0: 1, 1: 2},  # NYU-40's wall and floor colours; "other" gets a generated one
        stuff_names=("wall", "floor"),
        description="wall, floor and everything else",
    )


def test_a_new_set_is_one_record_plus_its_table():
    toy = lm.get_label_set(_toy_set())
    assert toy.num_classes == 3 and toy.valid_ids == {0, 1, 2}
    assert toy.stuff_ids == {0, 1} and toy.thing_ids == {2}
    assert toy.to_nyu40 is None  # many NYU-40 ids -> "other": no way back
    assert lm.nyu40_to(toy).tolist() == [IGNORE, 0, 1] + [2] * 38

    # Replica names through NYU-40; pseudo-classes as NYU-40 has them.
    assert [lm.class_id_of(n, toy) for n in ("wall", "floor", "ceiling", "bed", "anonymize_picture", "undefined")] \
        == [0, 1, 2, 2, 2, IGNORE]
    # Conversions into the set from every set with a way to NYU-40, none out of it.
    t = lm.conversion_table("replica", toy)
    assert (t[93], t[40], t[31], t[7], t[0], t[IGNORE]) == (0, 1, 2, 2, IGNORE, IGNORE)
    t = lm.conversion_table("nyu37", toy)
    assert (t[0], t[1], t[21], t[36], t[37]) == (0, 1, 2, 2, IGNORE)
    assert lm.conversion_table(toy, toy)[:4].tolist() == [0, 1, 2, IGNORE]
    with pytest.raises(ValueError, match="toy3"):
        lm.conversion_table(toy, "nyu40")
    with pytest.raises(ValueError, match="toy3"):
        lm.conversion_table("nyu13", toy)

    table = lm.instance_to_class_table(_info(), toy)
    assert table.tolist() == [IGNORE, 0, 2, IGNORE, 2, IGNORE, IGNORE, 2, IGNORE, 2]
    image = np.array([[0, 1, 2], [4, 5, 9]], dtype=np.int32)
    np.testing.assert_array_equal(lm.classes_from_instances(image, table), _reference_classes(image, _info(), toy))

    rgb = lm.colorize(np.array([[0, 1, 2, IGNORE]], dtype=np.uint8), toy)
    nyu40 = lm.get_label_set("nyu40")
    assert rgb[0, 0].tolist() == nyu40.palette[1].tolist() and rgb[0, 1].tolist() == nyu40.palette[2].tolist()
    assert rgb[0, 3].tolist() == [0, 0, 0] and rgb[0, 2].tolist() not in (rgb[0, 0].tolist(), rgb[0, 1].tolist(),
                                                                           [0, 0, 0])


def test_a_one_to_one_table_gives_the_way_back():
    from_nyu40 = [IGNORE] * 41
    from_nyu40[1], from_nyu40[22] = 1, 2  # wall, ceiling; id 0 unused
    ls = lm.LabelSet("wc", (lm.UNUSED_NAME, "wall", "ceiling"), from_nyu40=from_nyu40, stuff_names=("wall", "ceiling"))
    assert ls.to_nyu40.tolist() == [0, 1, 22]
    assert lm.conversion_table(ls, "nyu13")[:3].tolist() == [IGNORE, 12, 3]
    assert lm.conversion_table(ls, "nyu37")[:3].tolist() == [IGNORE, 0, 21]


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(from_nyu40=[IGNORE] + [3] * 40), "from_nyu40"),  # id 3 is not in the set
        (dict(from_nyu40=[0] + [2] * 40), "unlabeled"),
        (dict(from_nyu40=[IGNORE] * 40), "41 integer entries"),
        (dict(stuff_names=("wall", "ceiling")), "stuff names"),
        (dict(palette_from_nyu40={0: 41}), "palette_from_nyu40"),
        (dict(palette_from_nyu40={0: 1, 1: 1}), "unique"),
        (dict(from_nyu40=None), "exactly one"),
        (dict(from_nyu40=None, to_nyu40=[1, 2, 40]), "Replica class names"),
    ],
)
def test_bad_records_fail_naming_the_set_and_the_problem(change, message):
    fields = {k: getattr(_toy_set(), k) for k in ("name", "class_names", "from_nyu40", "palette_from_nyu40",
                                                    "stuff_names")}
    with pytest.raises(ValueError, match=message) as e:
        lm.LabelSet(**{**fields, **change})
    assert "toy3" in str(e.value)
