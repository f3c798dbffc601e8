"""Semantic metrics (detectron2 SemSegEvaluator + IoU^T/IoU^S) and pooled depth metrics, on hand-worked examples."""

import json
import math

import numpy as np
import pytest
import torch

from viewseg.eval.metrics import (
    PACC_MACC_NOTE,
    DepthMetrics,
    SemanticMetrics,
    DepthAccumulator,
    SemanticConfusion,
    markdown_row,
    markdown_table,
)
from viewseg.labelmaps import IGNORE_INDEX, NO_PREDICTION, get_label_set


def pixels(pairs):
    """[(pred, gt), ...] -> (pred, gt) int arrays."""
    a = np.array(pairs, dtype=np.int64)
    return a[:, 0], a[:, 1]


# 3 classes, 10 counted pixels + 2 ignored ones. (pred, gt):
#   gt 0 (4 px): pred 0, 0, 0, 1      gt 1 (3 px): pred 1, 1, 2      gt 2 (3 px): pred 2, 0, 0
HAND_3 = [(0, 0), (0, 0), (0, 0), (1, 0), (1, 1), (1, 1), (2, 1), (2, 2), (0, 2), (0, 2), (2, 255), (1, 255)]


def test_three_class_example_by_hand():
    pred, gt = pixels(HAND_3)
    conf = SemanticConfusion(3)
    conf.update(pred, gt)
    # conf[pred, gt]
    np.testing.assert_array_equal(conf.conf, [[3, 0, 2], [1, 2, 0], [0, 1, 1]])
    m = conf.compute(stuff_ids=[0])
    # tp = (3, 2, 1); pos_gt = (4, 3, 3); pos_pred = (5, 3, 2); union = pos_gt + pos_pred - tp = (6, 4, 4)
    # IoU = (3/6, 2/4, 1/4) = (0.5, 0.5, 0.25)        mIoU = 1.25 / 3             = 41.6667 %
    # fwIoU = (0.5*4 + 0.5*3 + 0.25*3) / 10 = 4.25/10                           = 42.5 %
    # acc = (3/4, 2/3, 1/3)                         mACC = (0.75 + 1) / 3 = 1.75/3 = 58.3333 %
    # pACC = (3 + 2 + 1) / 10                                                   = 60 %
    assert m.miou == pytest.approx(41.666667, abs=1e-4)
    assert m.fwiou == pytest.approx(42.5)
    assert m.macc == pytest.approx(58.333333, abs=1e-4)
    assert m.pacc == pytest.approx(60.0)
    assert m.per_class_iou == pytest.approx({0: 50.0, 1: 50.0, 2: 25.0})
    assert m.per_class_acc == pytest.approx({0: 75.0, 1: 200 / 3, 2: 100 / 3})
    assert m.num_pixels == 10  # the two ignored pixels are dropped
    # IoU^S = class 0 alone = 50 %. IoU^T merges {1, 2}: tp = 2 + 0 + 1 + 1 = 4, gt 6, pred 5,
    # union = 6 + 5 - 4 = 7 -> 4/7 = 57.1429 % (the 1 <-> 2 confusion is no error once merged).
    assert m.iou_stuff == pytest.approx(50.0)
    assert m.iou_things == pytest.approx(400 / 7)
    named = conf.compute([0], class_names=("wall", "chair", "table"))
    assert set(named.per_class_iou) == {"wall", "chair", "table"}


def test_ignored_pixels_are_dropped_whatever_is_predicted():
    pred, gt = pixels(HAND_3)
    conf = SemanticConfusion(3)
    conf.update(pred[:10], gt[:10])
    other = SemanticConfusion(3)
    other.update(np.r_[pred[:10], [0, 1, 2]], np.r_[gt[:10], [IGNORE_INDEX] * 3])
    np.testing.assert_array_equal(conf.conf, other.conf)
    assert other.num_pixels == 10


def test_predicted_but_absent_class_v0_6_flag_and_class_absent_from_both():
    # K = 4. gt 0: pred 0, 0, 2; gt 1: pred 1. Class 2 is predicted but never true; class 3 appears nowhere.
    pred, gt = pixels([(0, 0), (0, 0), (2, 0), (1, 1)])
    conf = SemanticConfusion(4)
    conf.update(pred, gt)
    # tp = (2, 1, 0, 0); pos_gt = (3, 1, 0, 0); pos_pred = (2, 1, 1, 0); IoU(0) = 2/3, IoU(1) = 1/1.
    m = conf.compute(stuff_ids=[0])
    # current detectron2: only classes in the gt:   mIoU = (2/3 + 1) / 2 = 83.3333 %
    assert m.miou == pytest.approx(250 / 3)
    assert set(m.per_class_iou) == {0, 1}
    old = conf.compute(stuff_ids=[0], count_predicted_only=True)
    # detectron2 v0.6: class 2 counts as IoU 0:     mIoU = (2/3 + 1 + 0) / 3 = 55.5556 %
    assert old.miou == pytest.approx(500 / 9)
    assert old.per_class_iou == pytest.approx({0: 200 / 3, 1: 100.0, 2: 0.0})
    # class 3 (absent from both) is in neither mean; the other metrics do not depend on the flag:
    # mACC = (2/3 + 1) / 2 = 83.33 %, pACC = 3/4 = 75 %, fwIoU = (2/3 * 3 + 1 * 1) / 4 = 75 %
    for r in (m, old):
        assert 3 not in r.per_class_iou and 3 not in r.per_class_acc
        assert r.macc == pytest.approx(250 / 3)
        assert r.pacc == pytest.approx(75.0)
        assert r.fwiou == pytest.approx(75.0)
    # the same pixels with K = 3 give the same numbers: an absent class changes nothing
    k3 = SemanticConfusion(3)
    k3.update(pred, gt)
    assert k3.compute([0]).miou == pytest.approx(m.miou)
    assert k3.compute([0], count_predicted_only=True).miou == pytest.approx(old.miou)


def test_iou_things_and_stuff_by_hand():
    # 4 classes, stuff = {0, 1} (wall, floor), things = {2, 3}. (pred, gt):
    #   gt 0: pred 1, 0   gt 1: pred 1, 2   gt 2: pred 3, 2, 0   gt 3: pred 3, 0, 3
    pred, gt = pixels([(1, 0), (0, 0), (1, 1), (2, 1), (3, 2), (2, 2), (0, 2), (3, 3), (0, 3), (3, 3)])
    conf = SemanticConfusion(4)
    conf.update(pred, gt)
    m = conf.compute(stuff_ids={0, 1})
    # merged: tp_S = 3 (gt 0 -> 1, 0 -> 0, 1 -> 1), tp_T = 4 (2 -> 3, 2 -> 2, 3 -> 3 twice),
    # pred T / gt S = 1 (1 -> 2), pred S / gt T = 2 (2 -> 0, 3 -> 0)
    # IoU^S = 3 / (3 + 1 + 2) = 50 %;  IoU^T = 4 / (4 + 1 + 2) = 57.1429 %
    assert m.iou_stuff == pytest.approx(50.0)
    assert m.iou_things == pytest.approx(400 / 7)
    # explicit thing ids give the same here; overlapping groups are refused
    assert conf.compute({0, 1}, thing_ids={2, 3}).iou_things == pytest.approx(400 / 7)
    with pytest.raises(ValueError, match="both stuff and things"):
        conf.compute({0, 1}, thing_ids={1, 2})


def test_two_updates_equal_one_update_of_the_concatenation_and_merge():
    rng = np.random.default_rng(0)
    K = 6
    preds = [rng.integers(0, K, size=(7, 9)), rng.integers(0, K, size=(5, 4))]
    gts = [np.where(rng.random(p.shape) < 0.1, IGNORE_INDEX, rng.integers(0, K, size=p.shape)) for p in preds]
    two = SemanticConfusion(K)
    for p, g in zip(preds, gts):
        two.update(p, g)
    one = SemanticConfusion(K)
    one.update(np.concatenate([p.ravel() for p in preds]), np.concatenate([g.ravel() for g in gts]))
    np.testing.assert_array_equal(two.conf, one.conf)
    assert two.compute([0]) == one.compute([0])

    a, b = SemanticConfusion(K), SemanticConfusion(K)  # e.g. two processes
    a.update(preds[0], gts[0])
    b.update(preds[1], gts[1])
    summed = a + b
    np.testing.assert_array_equal(summed.conf, one.conf)
    np.testing.assert_array_equal(a.conf, SemanticConfusion.from_conf(a.conf).conf)  # `+` left a untouched
    a.merge(b)
    np.testing.assert_array_equal(a.conf, one.conf)
    with pytest.raises(ValueError, match="cannot merge"):
        a.merge(SemanticConfusion(K + 1))


def test_pacc_is_never_below_fwiou_on_random_data():
    rng = np.random.default_rng(1)
    for _ in range(50):
        K = int(rng.integers(2, 12))
        gt = rng.integers(0, K, size=400)
        pred = np.where(rng.random(400) < rng.random(), gt, rng.integers(0, K, size=400))
        conf = SemanticConfusion(K)
        conf.update(pred, gt)
        m = conf.compute([0])
        assert m.pacc >= m.fwiou - 1e-9
        assert m.macc >= m.miou - 1e-9  # per class, IoU <= accuracy


def test_bad_inputs_raise_clear_errors():
    conf = SemanticConfusion(3)
    with pytest.raises(ValueError, match="predictions outside 0..2"):
        conf.update(np.array([0, 3]), np.array([0, 1]))
    with pytest.raises(ValueError, match="predictions outside"):
        conf.update(np.array([-2, 0]), np.array([0, 1]))
    with pytest.raises(ValueError, match="neither 0..2 nor ignore 255"):
        conf.update(np.array([0, 1]), np.array([0, 7]))
    with pytest.raises(ValueError, match="shape"):
        conf.update(np.zeros((2, 2), int), np.zeros(4, int))
    with pytest.raises(TypeError, match="integer"):
        conf.update(np.zeros(2), np.zeros(2, int))  # logits / float ids
    with pytest.raises(ValueError, match="is a class id"):
        SemanticConfusion(3, ignore_index=2)
    assert conf.num_pixels == 0  # nothing was counted by the failed updates


def test_torch_inputs_empty_results_and_json():
    conf = SemanticConfusion(3)
    empty = conf.compute([0])
    assert math.isnan(empty.miou) and empty.num_pixels == 0
    assert json.loads(json.dumps(empty.to_dict(), allow_nan=False))["miou"] is None
    pred, gt = pixels(HAND_3)
    conf.update(torch.from_numpy(pred), torch.from_numpy(gt).to(torch.uint8))
    ls = get_label_set("nyu37")
    big = SemanticConfusion(ls.num_classes)
    big.update(pred, gt)
    d = json.loads(json.dumps(big.compute(ls.stuff_ids, ls.class_names).to_dict(), allow_nan=False))
    assert d["per_class_iou"] == pytest.approx({"wall": 50.0, "floor": 50.0, "cabinet": 25.0})
    assert conf.compute([0]).miou == pytest.approx(125 / 3)


# ----------------------------------------------------------------------------------------------- depth

# gt (1, 2, 4, 5) m, pred (1.1, 1.5, 4, 8) m:
#   |p - g| = (0.1, 0.5, 0, 3)         L1  = 3.6 / 4   = 0.9 m
#   |p - g| / g = (0.1, 0.25, 0, 0.6)  Rel = 0.95 / 4  = 0.2375
#   max(p/g, g/p) = (1.1, 1.333, 1, 1.6): < 1.25 -> 2/4 = 50 %; < 1.5625 -> 3/4 = 75 %; < 1.953 -> 100 %
GT = np.array([1.0, 2.0, 4.0, 5.0])
PRED = np.array([1.1, 1.5, 4.0, 8.0])


def check_hand_depth(m):
    assert m.l1 == pytest.approx(0.9)
    assert m.rel == pytest.approx(0.2375)
    assert (m.delta1, m.delta2, m.delta3) == pytest.approx((50.0, 75.0, 100.0))
    assert m.num_pixels == 4


def test_depth_hand_example():
    acc = DepthAccumulator()
    acc.update(PRED, GT)
    check_hand_depth(acc.compute())


def test_invalid_ground_truth_is_excluded():
    # 0 (nothing hit), NaN, inf, below and exactly at 0.1 m, negative: none counts, whatever is predicted there
    bad_gt = np.array([0.0, np.nan, np.inf, 0.05, 0.1, -2.0])
    bad_pred = np.array([5.0, np.nan, 1.0, np.inf, 3.0, 1.0])
    acc = DepthAccumulator()
    acc.update(np.r_[PRED, bad_pred].reshape(2, 5), np.r_[GT, bad_gt].reshape(2, 5))
    check_hand_depth(acc.compute())


def test_pooled_over_pixels_not_averaged_per_image():
    acc = DepthAccumulator()
    acc.update(np.array([2.0]), np.array([1.0]))  # image A, 1 pixel: L1 1, Rel 1, delta1 0 %
    acc.update(np.ones(3), np.ones(3))  # image B, 3 pixels: all exact
    m = acc.compute()
    # pooled: L1 = (1 + 0 + 0 + 0) / 4 = 0.25 (a per-image mean would give (1 + 0) / 2 = 0.5)
    assert m.l1 == pytest.approx(0.25)
    assert m.rel == pytest.approx(0.25)
    assert m.delta1 == pytest.approx(75.0)  # per image: (0 + 100) / 2 = 50


def test_nonpositive_predictions_stay_finite():
    acc = DepthAccumulator()
    acc.update(np.array([0.0, -1.0]), np.array([2.0, 2.0]))
    m = acc.compute()
    # L1 = (2 + 3) / 2 = 2.5; Rel = (1 + 1.5) / 2 = 1.25; both miss every delta threshold
    assert (m.l1, m.rel) == pytest.approx((2.5, 1.25))
    assert (m.delta1, m.delta2, m.delta3) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="non-finite predictions"):
        acc.update(np.array([np.nan]), np.array([1.0]))


def test_things_stuff_split_by_true_label():
    # labels (wall=0, wall=0, thing=3, ignore) for the hand example, plus an invalid-depth stuff pixel
    sem = np.array([0, 0, 3, IGNORE_INDEX, 0])
    acc = DepthAccumulator()
    acc.update(np.r_[PRED, 9.0], np.r_[GT, 0.0], sem, stuff_ids={0})
    m = acc.compute()
    check_hand_depth(m)  # the ignored pixel still counts overall
    # stuff = pixels 0, 1: L1 = (0.1 + 0.5)/2 = 0.3, Rel = (0.1 + 0.25)/2 = 0.175, delta1 = 1/2, delta2 = 2/2
    assert (m.l1_s, m.rel_s, m.delta1_s, m.delta2_s) == pytest.approx((0.3, 0.175, 50.0, 100.0))
    # things = pixel 2 only (exact)
    assert (m.l1_t, m.rel_t, m.delta1_t) == pytest.approx((0.0, 0.0, 100.0))
    assert (m.num_pixels, m.num_pixels_t, m.num_pixels_s) == (4, 1, 2)
    with pytest.raises(ValueError, match="every update"):
        acc.update(PRED, GT)  # labels in some updates only would skew _t / _s
    with pytest.raises(ValueError, match="stuff_ids is required"):
        DepthAccumulator().update(PRED, GT, sem[:4])


def test_depth_merge_equals_single_update_and_torch_inputs():
    rng = np.random.default_rng(2)
    gt = rng.uniform(0.0, 6.0, size=(2, 50))
    pred = gt * rng.uniform(0.6, 1.6, size=gt.shape)
    sem = rng.integers(0, 5, size=gt.shape)
    a, b, one = DepthAccumulator(), DepthAccumulator(), DepthAccumulator()
    a.update(pred[0], gt[0], sem[0], stuff_ids=[0, 1])
    b.update(torch.from_numpy(pred[1]).float(), torch.from_numpy(gt[1]).float(), torch.from_numpy(sem[1]),
             stuff_ids=[0, 1])
    one.update(pred, gt, sem, stuff_ids=[0, 1])
    for x, y in zip(((a + b).compute().to_dict()).values(), one.compute().to_dict().values()):
        assert x == pytest.approx(y, rel=1e-6)  # float32 tensors
    assert json.dumps(DepthAccumulator().compute().to_dict(), allow_nan=False)


# ----------------------------------------------------------------------------------------------- table


def test_table_uses_the_papers_column_order_and_explains_the_swap():
    pred, gt = pixels(HAND_3)
    conf = SemanticConfusion(3)
    conf.update(pred, gt)
    sem = conf.compute([0])
    acc = DepthAccumulator()
    acc.update(PRED, GT)
    table = markdown_table({"ours": (sem, acc.compute()), "sem only": (sem, None)})
    header, _, row, sem_only = table.splitlines()[:4]
    labels = [c.strip() for c in header.strip("|").split("|")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert labels[:8] == ["model", "mIoU", "IoU^T", "IoU^S", "fwIoU", "pACC", "mACC", "L1"]
    assert labels[10:14] == ["Rel", "Rel^T", "Rel^S", "δ<1.25"]
    by = dict(zip(labels, cells))
    assert (by["mIoU"], by["fwIoU"], by["pACC"], by["mACC"]) == ("41.7", "42.5", "60.0", "58.3")
    assert (by["L1"], by["Rel"], by["δ<1.25"]) == ("0.900", "0.238", "50.0")
    assert sem_only.endswith("| - | - | - |")
    assert PACC_MACC_NOTE in table and "23.9" in PACC_MACC_NOTE
    compact = markdown_row("ours", sem, acc.compute(), compact=True)
    assert compact.count("|") == 1 + 6 + 6 + 1


def test_holes_are_wrong_for_the_true_class_but_no_false_positive():
    # K = 2; gt [0, 0, 1, 1], pred [0, hole, 1, 0]: conf[pred, gt] = [[1, 1], [0, 1]], missed = [1, 0].
    # tp = [1, 1], pos_gt = [2, 2], pos_pred = [2, 1], union = [3, 2]: IoU = [1/3, 1/2].
    conf = SemanticConfusion(2)
    conf.update(np.array([0, NO_PREDICTION, 1, 0]), np.array([0, 0, 1, 1]))
    np.testing.assert_array_equal(conf.conf, [[1, 1], [0, 1]])
    np.testing.assert_array_equal(conf.missed, [1, 0])
    m = conf.compute(stuff_ids=[0])
    assert m.miou == pytest.approx(100 * (1 / 3 + 1 / 2) / 2)
    assert m.pacc == pytest.approx(50.0) and m.macc == pytest.approx(50.0) and m.num_pixels == 4
    assert m.fwiou == pytest.approx(100 * (1 / 3 * 2 + 1 / 2 * 2) / 4)
    assert m.iou_stuff == pytest.approx(100 / 3) and m.iou_things == pytest.approx(50.0)
    # Had the hole been predicted as class 1, class 1 would have a false positive: its IoU drops to 1/3.
    as_one = SemanticConfusion(2)
    as_one.update(np.array([0, 1, 1, 0]), np.array([0, 0, 1, 1]))
    assert as_one.compute(stuff_ids=[0]).per_class_iou[1] == pytest.approx(100 / 3)
    assert m.per_class_iou[1] == pytest.approx(50.0)
    # holes on ignored pixels are dropped; merging keeps the missed counts
    conf2 = SemanticConfusion(2)
    conf2.update(np.array([NO_PREDICTION]), np.array([IGNORE_INDEX]))
    assert conf2.num_pixels == 0
    np.testing.assert_array_equal((conf + conf2).missed, [1, 0])
    with pytest.raises(ValueError, match="outside"):
        conf.update(np.array([-2]), np.array([0]))


def test_metrics_round_trip_through_json():
    conf = SemanticConfusion(3)
    conf.update(np.array([0, 1, 2, 2]), np.array([0, 1, 1, IGNORE_INDEX]))
    sem = conf.compute(stuff_ids=[0], class_names=["wall", "chair", "bed"])
    back = SemanticMetrics.from_dict(json.loads(json.dumps(sem.to_dict())))
    assert back.miou == sem.miou and back.per_class_iou == sem.per_class_iou
    acc = DepthAccumulator()
    acc.update(np.array([1.0, 2.0]), np.array([1.5, 0.0]))
    dm = acc.compute()
    back_d = DepthMetrics.from_dict(json.loads(json.dumps(dm.to_dict())))
    assert back_d.l1 == dm.l1 and math.isnan(back_d.l1_t) == math.isnan(dm.l1_t)
