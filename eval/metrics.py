"""Novel-view metrics: semantic (detectron2's SemSegEvaluator + ViewSeg's IoU^T / IoU^S) and depth (Eigen et al.).

Both metrics are *accumulated* over a whole evaluation set and computed once at the end: call ``update`` per
image (or per batch of rays), ``merge`` / ``+`` the accumulators of several processes, then ``compute``.
Everything here is numpy; torch tensors are accepted by ``update`` and moved to the CPU.

Semantic metrics (:class:`SemanticConfusion` -> :class:`SemanticMetrics`)
-----------------------------------------------------------------------
Confusion matrix ``conf[pred, gt]`` (int64, ``(K, K)``); pixels whose ground truth is the ignore label are
dropped. With ``tp = diag``, ``pos_gt`` = column sums, ``pos_pred`` = row sums, ``union = pos_gt + pos_pred - tp``
(detectron2's current ``SemSegEvaluator.evaluate``)::

    acc_valid = pos_gt > 0                  acc = tp / pos_gt     mACC  = mean(acc[acc_valid])
    iou_valid = acc_valid & (union > 0)     iou = tp / union      mIoU  = mean(iou[iou_valid])
    fwIoU = sum(iou[iou_valid] * pos_gt[iou_valid]) / sum(pos_gt)  pACC  = sum(tp) / sum(pos_gt)

so a class that is predicted but absent from the ground truth is *not* in the mIoU denominator. detectron2
v0.6 (the version ViewSeg's released ``sem_seg_evaluation.py`` copies) divided by the number of classes with
``pos_gt + pos_pred > 0`` instead, i.e. every predicted-only class counted as IoU 0;
``compute(..., count_predicted_only=True)`` reproduces that. mACC, fwIoU and pACC are the same in both.
IoU^T / IoU^S (ViewSeg ``eval.py``): predicted and true labels are both merged into "stuff" (wall, floor,
ceiling) and "things" (every other class), and the IoU of each merged class is reported.
Always pACC >= fwIoU (each class's IoU is at most its accuracy). All values are percent.

Depth metrics (:class:`DepthAccumulator` -> :class:`DepthMetrics`)
-----------------------------------------------------------------
Planar depth in metres. A pixel is valid when its true depth is finite and > ``min_depth`` (0.1 m). Sums are
pooled over every valid pixel of the dataset (not averaged per image) and predictions are not rescaled::

    L1 = mean |p - g| (m)    Rel = mean |p - g| / g    delta_k = % of pixels with max(p/g, g/p) < 1.25^k

each also over thing pixels (``_t``) and stuff pixels (``_s``), chosen by the *true* class label. Pixels with
the ignore label count in the overall numbers only (ViewSeg's ``eval.py`` counted them as things).

Methods that leave pixels without a prediction (CloudSeg's holes) pass :data:`~viewseg.labelmaps.NO_PREDICTION`
(-1) there: such a pixel counts in its true class's ``pos_gt`` (so it lowers that class's IoU and accuracy, and
pACC) but in no class's ``pos_pred``, i.e. it is wrong without being a false positive of any class
(``SemanticConfusion.missed``).

Tables (:func:`markdown_table`) follow the paper's column order; see :data:`PACC_MACC_NOTE`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from viewseg.labelmaps import IGNORE_INDEX, NO_PREDICTION

#: Predictions below this (metres) are clamped to it, for the delta ratio only (L1 / Rel use the raw value),
#: so a prediction <= 0 counts as a miss at every threshold instead of producing inf / NaN.
DEPTH_EPS: float = 1e-6

#: One line to print under any table that uses the paper's column labels.
PACC_MACC_NOTE = (
    "Note: the paper's tables swap the pACC and mACC labels (their 'pACC' 23.9 is below their fwIoU 44.8, impossible "
    "for pixel accuracy, which is always >= fwIoU); here pACC = correct/all pixels and mACC = mean per-class "
    "accuracy, so compare our mACC with the paper's 'pACC' column and vice versa."
)

#: Second table note: units of the delta columns.
DELTA_NOTE = "Depth deltas are in % (the paper's tables print them as fractions: 0.409 = 40.9 %); L1 in metres."


def _to_numpy(x) -> np.ndarray:
    """A numpy view of an array-like; torch tensors (any device) are detached and copied to the CPU."""
    if hasattr(x, "detach") and hasattr(x, "cpu"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def json_ready(v):
    """``v`` for JSON, recursively: NaN -> None (JSON has no NaN), dict keys -> str, tuples -> lists."""
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, dict):
        return {str(k): json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x) for x in v]
    return v


class _JsonRecord:
    """``to_dict`` / ``from_dict`` of a metrics dataclass (NaN <-> None), e.g. for ``metrics.json``."""

    def to_dict(self) -> dict:
        """JSON-ready: NaN -> None, dict keys -> str."""
        return json_ready(asdict(self))

    @classmethod
    def from_dict(cls, d: Mapping):
        """Inverse of :meth:`to_dict` (None -> NaN)."""
        return cls(**{k: (math.nan if d[k] is None else d[k]) for k in cls.__dataclass_fields__})


# ----------------------------------------------------------------------------------------------- semantics


@dataclass(frozen=True)
class SemanticMetrics(_JsonRecord):
    """Semantic segmentation results over a dataset. Percent; NaN where undefined (e.g. no pixels)."""

    miou: float
    """Mean IoU over the classes present in the ground truth (with ``count_predicted_only``: also the classes
    only predicted, as IoU 0)."""
    fwiou: float
    """Per-class IoU weighted by each class's share of the ground-truth pixels."""
    macc: float
    """Per-class accuracy (recall) averaged over the classes present in the ground truth."""
    pacc: float
    """Fraction of all counted pixels that are labelled correctly."""
    iou_things: float
    """IoU^T: IoU of the merged "things" class (every non-stuff class), predictions merged the same way."""
    iou_stuff: float
    """IoU^S: IoU of the merged "stuff" class (wall, floor, ceiling)."""
    per_class_iou: dict
    """IoU of every class in the mIoU mean, keyed by class name (or int id without names)."""
    per_class_acc: dict
    """Accuracy of every class present in the ground truth, same keys."""
    num_pixels: int
    """Pixels counted (ignored ground truth excluded)."""


def _ratio(num: float, den: float) -> float:
    return float(num) / float(den) if den > 0 else math.nan


def _merged_iou(conf: np.ndarray, group: np.ndarray, missed: np.ndarray) -> float:
    """Percent IoU of the union of the classes in boolean ``group`` (K,), treating them as one class."""
    tp = conf[np.ix_(group, group)].sum()
    pos_gt = conf[:, group].sum() + missed[group].sum()
    pos_pred = conf[group, :].sum()
    return 100.0 * _ratio(tp, pos_gt + pos_pred - tp) if pos_gt > 0 else math.nan


class SemanticConfusion:
    """Accumulates the confusion matrix ``conf[pred, gt]`` (int64, ``(K, K)``) of semantic predictions.

    Args:
        num_classes: K; predictions and valid labels are ids ``0 .. K-1``.
        ignore_index: ground-truth value to skip (viewseg's one void value, 255); must lie outside 0..K-1.

    ``missed[g]`` counts the pixels of true class g that got :data:`NO_PREDICTION`.
    """

    def __init__(self, num_classes: int, ignore_index: int = IGNORE_INDEX) -> None:
        if int(num_classes) <= 0:
            raise ValueError(f"num_classes must be positive, got {num_classes}")
        if 0 <= ignore_index < num_classes:
            raise ValueError(f"ignore_index {ignore_index} is a class id (num_classes={num_classes})")
        self.num_classes = int(num_classes)
        self.ignore_index = int(ignore_index)
        self.conf = np.zeros((self.num_classes, self.num_classes), dtype=np.int64)
        self.missed = np.zeros(self.num_classes, dtype=np.int64)

    @classmethod
    def from_conf(cls, conf: np.ndarray, ignore_index: int = IGNORE_INDEX,
                  missed: np.ndarray | None = None) -> "SemanticConfusion":
        """An accumulator holding a saved ``(K, K)`` ``conf[pred, gt]`` matrix (and ``(K,)`` missed counts)."""
        conf = np.asarray(conf)
        if conf.ndim != 2 or conf.shape[0] != conf.shape[1] or (conf < 0).any():
            raise ValueError(f"conf must be a square non-negative matrix, got shape {conf.shape}")
        out = cls(conf.shape[0], ignore_index)
        out.conf += conf.astype(np.int64)
        if missed is not None:
            missed = np.asarray(missed)
            if missed.shape != (conf.shape[0],) or (missed < 0).any():
                raise ValueError(f"missed must be ({conf.shape[0]},) non-negative counts, got shape {missed.shape}")
            out.missed += missed.astype(np.int64)
        return out

    @property
    def num_pixels(self) -> int:
        return int(self.conf.sum() + self.missed.sum())

    def reset(self) -> None:
        self.conf[:] = 0
        self.missed[:] = 0

    def update(self, pred, gt) -> None:
        """Count one image (``(H, W)``) or a set of rays (``(N,)``); ``pred`` and ``gt`` have the same shape.

        Args:
            pred: integer class ids in 0..K-1 (e.g. ``logits.argmax(channel)``), or :data:`NO_PREDICTION` where
                the method predicted nothing (counted as wrong).
            gt: integer class ids in 0..K-1, or ``ignore_index`` for pixels to skip.
        Raises:
            ValueError: shapes differ, a prediction is outside 0..K-1 or a label is neither a class nor ignore.
            TypeError: non-integer arrays (pass ``argmax`` of the logits, not the logits).
        """
        pred, gt = _to_numpy(pred), _to_numpy(gt)
        if pred.shape != gt.shape:
            raise ValueError(f"pred shape {pred.shape} != gt shape {gt.shape}")
        for name, a in (("pred", pred), ("gt", gt)):
            if not np.issubdtype(a.dtype, np.integer):
                raise TypeError(f"{name} must hold integer class ids, got dtype {a.dtype}")
        pred, gt = pred.reshape(-1).astype(np.int64), gt.reshape(-1).astype(np.int64)
        K = self.num_classes
        hole = pred == NO_PREDICTION
        bad = ((pred < 0) | (pred >= K)) & ~hole
        if bad.any():
            raise ValueError(f"{int(bad.sum())} predictions outside 0..{K - 1} (and not NO_PREDICTION = "
                             f"{NO_PREDICTION}), e.g. {int(pred[bad][0])}")
        keep = gt != self.ignore_index
        bad = keep & ((gt < 0) | (gt >= K))
        if bad.any():
            raise ValueError(
                f"{int(bad.sum())} labels are neither 0..{K - 1} nor ignore {self.ignore_index}, e.g. {int(gt[bad][0])}"
            )
        counted = keep & ~hole
        self.conf += np.bincount(pred[counted] * K + gt[counted], minlength=K * K).reshape(K, K)
        self.missed += np.bincount(gt[keep & hole], minlength=K)

    def _check_compatible(self, other: "SemanticConfusion") -> None:
        if not isinstance(other, SemanticConfusion):
            raise TypeError(f"cannot merge SemanticConfusion with {type(other).__name__}")
        if (other.num_classes, other.ignore_index) != (self.num_classes, self.ignore_index):
            raise ValueError(
                f"cannot merge confusions with (num_classes, ignore_index) {(self.num_classes, self.ignore_index)} "
                f"and {(other.num_classes, other.ignore_index)}"
            )

    def merge(self, other: "SemanticConfusion") -> "SemanticConfusion":
        """Add ``other``'s counts into this accumulator (in place, e.g. results of other processes); returns self."""
        self._check_compatible(other)
        self.conf += other.conf
        self.missed += other.missed
        return self

    def __add__(self, other: "SemanticConfusion") -> "SemanticConfusion":
        """A new accumulator holding both counts; ``sum(parts, start)`` works with an empty ``start``."""
        self._check_compatible(other)
        return SemanticConfusion.from_conf(self.conf + other.conf, self.ignore_index, self.missed + other.missed)

    def compute(
        self,
        stuff_ids: Iterable[int],
        class_names: Sequence[str] | None = None,
        *,
        thing_ids: Iterable[int] | None = None,
        count_predicted_only: bool = False,
    ) -> SemanticMetrics:
        """The metrics of everything counted so far (formulas in the module docstring).

        Args:
            stuff_ids: ids of wall, floor and ceiling (``LabelSet.stuff_ids``); merged into the IoU^S class.
            class_names: K names for the keys of ``per_class_iou`` / ``per_class_acc`` (``LabelSet.class_names``);
                ids default to int keys. Repeated names (e.g. "unused") are keyed ``"name#id"``.
            thing_ids: ids merged into the IoU^T class; default every id that is not stuff (as ViewSeg). Ids in
                neither group count as wrong for both merged classes.
            count_predicted_only: detectron2 v0.6 behaviour: classes that are predicted but absent from the
                ground truth join the mIoU mean (and ``per_class_iou``) with IoU 0.
        """
        K = self.num_classes
        stuff = np.zeros(K, dtype=bool)
        stuff[sorted(_check_ids(stuff_ids, K, "stuff_ids"))] = True
        if thing_ids is None:
            things = ~stuff
        else:
            things = np.zeros(K, dtype=bool)
            things[sorted(_check_ids(thing_ids, K, "thing_ids"))] = True
            if (things & stuff).any():
                raise ValueError(f"ids {np.flatnonzero(things & stuff).tolist()} are both stuff and things")
        if class_names is not None and len(class_names) != K:
            raise ValueError(f"{len(class_names)} class names for {K} classes")

        conf = self.conf.astype(np.float64)
        tp = np.diag(conf)
        pos_gt = conf.sum(axis=0) + self.missed  # holes are true pixels nobody predicted
        pos_pred = conf.sum(axis=1)
        union = pos_gt + pos_pred - tp
        total = pos_gt.sum()
        acc_valid = pos_gt > 0
        iou_valid = acc_valid & (union > 0)
        acc = np.divide(tp, pos_gt, out=np.zeros(K), where=acc_valid)
        iou = np.divide(tp, union, out=np.zeros(K), where=iou_valid)  # 0 where not valid
        mean_ids = iou_valid | (count_predicted_only & (pos_pred > 0))

        def mean(values: np.ndarray, mask: np.ndarray) -> float:
            return 100.0 * float(values[mask].mean()) if mask.any() else math.nan

        def key(i: int):
            if class_names is None:
                return i
            name = class_names[i]
            return f"{name}#{i}" if list(class_names).count(name) > 1 else name

        return SemanticMetrics(
            miou=mean(iou, mean_ids),
            fwiou=100.0 * _ratio((iou[iou_valid] * pos_gt[iou_valid]).sum(), total),
            macc=mean(acc, acc_valid),
            pacc=100.0 * _ratio(tp.sum(), total),
            iou_things=_merged_iou(self.conf, things, self.missed),
            iou_stuff=_merged_iou(self.conf, stuff, self.missed),
            per_class_iou={key(i): 100.0 * float(iou[i]) for i in np.flatnonzero(mean_ids)},
            per_class_acc={key(i): 100.0 * float(acc[i]) for i in np.flatnonzero(acc_valid)},
            num_pixels=int(total),
        )


def _check_ids(ids: Iterable[int], K: int, what: str) -> set[int]:
    ids = {int(i) for i in ids}
    bad = sorted(i for i in ids if not 0 <= i < K)
    if bad:
        raise ValueError(f"{what} {bad} outside 0..{K - 1}")
    return ids


# ----------------------------------------------------------------------------------------------- depth

_GROUPS = ("", "_t", "_s")  # all valid pixels, things, stuff


@dataclass(frozen=True)
class DepthMetrics(_JsonRecord):
    """Depth results pooled over every valid pixel of a dataset; NaN where a group has no pixels.

    Suffix ``_t``: pixels whose true label is a thing; ``_s``: wall / floor / ceiling pixels.
    """

    l1: float
    """Mean |pred - gt|, metres."""
    rel: float
    """Mean |pred - gt| / gt."""
    delta1: float
    """% of pixels with max(pred/gt, gt/pred) < 1.25."""
    delta2: float
    """Same, < 1.25^2."""
    delta3: float
    """Same, < 1.25^3."""
    l1_t: float
    rel_t: float
    delta1_t: float
    delta2_t: float
    delta3_t: float
    l1_s: float
    rel_s: float
    delta1_s: float
    delta2_s: float
    delta3_s: float
    num_pixels: int
    """Valid pixels counted."""
    num_pixels_t: int
    num_pixels_s: int


class DepthAccumulator:
    """Pools depth errors over a dataset (definitions in the module docstring).

    Args:
        min_depth: a pixel counts only when its true depth is finite and > ``min_depth`` metres (0 = nothing hit).
    """

    def __init__(self, min_depth: float = 0.1) -> None:
        self.min_depth = float(min_depth)
        self.counts = np.zeros((3, 4), dtype=np.int64)  # per group: pixels, delta1, delta2, delta3 hits
        self.sums = np.zeros((3, 2), dtype=np.float64)  # per group: sum |p-g|, sum |p-g|/g
        self._sem_key: tuple | None = None  # (stuff_ids, ignore_index) once labels were given; () without

    def update(
        self,
        pred_depth,
        gt_depth,
        gt_sem=None,
        *,
        stuff_ids: Iterable[int] | None = None,
        ignore_index: int = IGNORE_INDEX,
    ) -> None:
        """Count one image (``(H, W)``) or a set of rays (``(N,)``), all arrays the same shape.

        Args:
            pred_depth: predicted planar depth, metres; must be finite where the ground truth is valid. Values
                <= 0 are kept for L1 / Rel and clamped to :data:`DEPTH_EPS` for the delta ratio.
            gt_depth: true planar depth, metres; 0, NaN, inf or <= ``min_depth`` = not counted.
            gt_sem: true class ids for the things / stuff split (optional, but then in every update).
            stuff_ids: wall / floor / ceiling ids; required with ``gt_sem``, the same in every update.
            ignore_index: label of pixels that count in the overall numbers only.
        """
        pred, gt = _to_numpy(pred_depth).astype(np.float64), _to_numpy(gt_depth).astype(np.float64)
        if pred.shape != gt.shape:
            raise ValueError(f"pred_depth shape {pred.shape} != gt_depth shape {gt.shape}")
        if gt_sem is None:
            sem_key: tuple = ()
        else:
            if stuff_ids is None:
                raise ValueError("stuff_ids is required with gt_sem")
            sem_key = (frozenset(int(i) for i in stuff_ids), int(ignore_index))
        if self._sem_key is None:
            self._sem_key = sem_key
        elif sem_key != self._sem_key:
            raise ValueError("every update must give gt_sem (with the same stuff_ids / ignore_index) or none")

        valid = np.isfinite(gt) & (gt > self.min_depth)
        if not np.isfinite(pred[valid]).all():
            raise ValueError(f"{int((~np.isfinite(pred[valid])).sum())} non-finite predictions at valid pixels")
        groups = [valid]
        if gt_sem is not None:
            sem = _to_numpy(gt_sem)
            if sem.shape != gt.shape:
                raise ValueError(f"gt_sem shape {sem.shape} != gt_depth shape {gt.shape}")
            stuff = np.isin(sem, list(sem_key[0]))
            groups += [valid & ~stuff & (sem != sem_key[1]), valid & stuff]
        for g, mask in enumerate(groups):
            p, t = pred[mask], gt[mask]
            err = np.abs(p - t)
            pc = np.maximum(p, DEPTH_EPS)
            ratio = np.maximum(pc / t, t / pc)
            self.counts[g] += [p.size] + [int((ratio < 1.25**k).sum()) for k in (1, 2, 3)]
            self.sums[g] += [err.sum(), (err / t).sum()]

    def merge(self, other: "DepthAccumulator") -> "DepthAccumulator":
        """Add ``other``'s sums into this accumulator (in place); returns self."""
        if not isinstance(other, DepthAccumulator):
            raise TypeError(f"cannot merge DepthAccumulator with {type(other).__name__}")
        if other.min_depth != self.min_depth:
            raise ValueError(f"cannot merge accumulators with min_depth {self.min_depth} and {other.min_depth}")
        if None not in (self._sem_key, other._sem_key) and self._sem_key != other._sem_key:
            raise ValueError("cannot merge accumulators with and without labels (or with other stuff_ids)")
        self.counts += other.counts
        self.sums += other.sums
        self._sem_key = self._sem_key if self._sem_key is not None else other._sem_key
        return self

    def __add__(self, other: "DepthAccumulator") -> "DepthAccumulator":
        out = DepthAccumulator(self.min_depth)
        return out.merge(self).merge(other)

    def compute(self) -> DepthMetrics:
        values = {}
        for g, suffix in enumerate(_GROUPS):
            n = int(self.counts[g, 0])
            values[f"l1{suffix}"] = _ratio(self.sums[g, 0], n)
            values[f"rel{suffix}"] = _ratio(self.sums[g, 1], n)
            for k in (1, 2, 3):
                values[f"delta{k}{suffix}"] = 100.0 * _ratio(self.counts[g, k], n)
            values[f"num_pixels{suffix}"] = n
        return DepthMetrics(**values)


# ----------------------------------------------------------------------------------------------- tables

#: (label, SemanticMetrics field), the paper's order. Labels follow *our* definitions (see PACC_MACC_NOTE).
SEMANTIC_COLUMNS: tuple[tuple[str, str], ...] = (
    ("mIoU", "miou"), ("IoU^T", "iou_things"), ("IoU^S", "iou_stuff"), ("fwIoU", "fwiou"), ("pACC", "pacc"),
    ("mACC", "macc"),
)
#: (label, DepthMetrics field), the order of the paper's extended (supplementary) tables.
DEPTH_COLUMNS: tuple[tuple[str, str], ...] = (
    ("L1", "l1"), ("L1^T", "l1_t"), ("L1^S", "l1_s"), ("Rel", "rel"), ("Rel^T", "rel_t"), ("Rel^S", "rel_s"),
    *(
        (f"δ{s}<1.25{p}", f"delta{k}{f}")
        for k, p in ((1, ""), (2, "^2"), (3, "^3"))
        for s, f in (("", ""), ("^T", "_t"), ("^S", "_s"))
    ),
)
#: The main paper's shorter depth columns (Table 1): L1, Rel, Rel^T, Rel^S, delta1, delta2.
DEPTH_COLUMNS_COMPACT: tuple[tuple[str, str], ...] = tuple(
    c for c in DEPTH_COLUMNS if c[1] in ("l1", "rel", "rel_t", "rel_s", "delta1", "delta2")
)


def format_metric(v) -> str:
    """Three significant digits like the paper (17.1, 2.29, 0.646), never scientific; '-' for missing."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v == 0:
        return "0"
    decimals = min(4, max(0, 2 - math.floor(math.log10(abs(v)))))
    return f"{v:.{decimals}f}"


def _depth_columns(compact: bool):
    return DEPTH_COLUMNS_COMPACT if compact else DEPTH_COLUMNS


def markdown_header(compact: bool = False) -> str:
    """Header and separator lines of a results table (semantic columns, then depth columns)."""
    labels = ["model"] + [c[0] for c in SEMANTIC_COLUMNS] + [c[0] for c in _depth_columns(compact)]
    return "| " + " | ".join(labels) + " |\n|" + "---|" * len(labels)


def markdown_row(
    name: str, semantic: SemanticMetrics | None = None, depth: DepthMetrics | None = None, compact: bool = False
) -> str:
    """One table row; missing metrics print as '-'."""
    cells = [name]
    cells += [format_metric(getattr(semantic, f) if semantic else None) for _, f in SEMANTIC_COLUMNS]
    cells += [format_metric(getattr(depth, f) if depth else None) for _, f in _depth_columns(compact)]
    return "| " + " | ".join(cells) + " |"


def markdown_table(
    rows: Mapping[str, tuple[SemanticMetrics | None, DepthMetrics | None]], compact: bool = False
) -> str:
    """A markdown table ``{model name: (semantic, depth)}`` in the paper's column order, with the two notes."""
    lines = [markdown_header(compact)] + [markdown_row(n, s, d, compact) for n, (s, d) in rows.items()]
    return "\n".join(lines + ["", PACC_MACC_NOTE, DELTA_NOTE]) + "\n"
