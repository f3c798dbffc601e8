"""Paired bootstrap confidence intervals for differences of dataset-level metrics between two methods.

The metrics of :mod:`viewseg.eval.metrics` are pooled over a whole evaluation set (mIoU from the summed confusion
matrix, depth L1 from summed errors), so an interval cannot come from a standard deviation of per-pair numbers.
Instead (Efron's percentile bootstrap, paired): draw ``n_resamples`` resamples of the test pairs with replacement;
in each, sum the per-pair accumulators of BOTH methods over the same drawn pairs, compute the metric of each and
their difference ``a - b``. The interval is the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of those
differences; the estimate is the difference on the full set. Pairing (the same resample for both methods) removes
the variation that both methods share (hard and easy pairs).

Across training runs (:func:`run_bootstrap`): the runs of each method are drawn with replacement as well, so that
the interval also covers how much another training run of the same recipe would move the metric.

Per-pair accumulators come from :func:`viewseg.eval.evaluate.evaluate` (``EvalResult.per_pair``).
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from viewseg.core.io import atomic_write
from viewseg.eval.metrics import DepthAccumulator, SemanticConfusion
from viewseg.labelmaps import IGNORE_INDEX


@dataclass(frozen=True)
class PairAccumulators:
    """The evaluation counts of one test pair (a target view): its confusion matrix and its depth sums."""

    semantic: SemanticConfusion
    depth: DepthAccumulator


#: A dataset-level metric of summed accumulators, e.g. ``lambda s, d: s.compute(stuff_ids).miou``.
Metric = Callable[[SemanticConfusion, DepthAccumulator], float]


@dataclass(frozen=True)
class Difference:
    """``metric(a) - metric(b)`` on the test pairs with its paired-bootstrap interval."""

    metric: str
    a: float
    """The metric of method a on all pairs."""
    b: float
    estimate: float
    """``a - b`` on all pairs."""
    low: float
    high: float
    level: float
    """Coverage of [low, high], e.g. 0.95."""
    num_pairs: int
    num_resamples: int
    runs_a: int = 1
    """Training runs of method a averaged (:func:`run_bootstrap`; 1 for :func:`paired_bootstrap`)."""
    runs_b: int = 1

    @property
    def excludes_zero(self) -> bool:
        """The interval lies entirely above or entirely below 0."""
        return self.low > 0 or self.high < 0

    @property
    def sign(self) -> int:
        """+1 when a is larger, -1 when b is larger, 0 for a tie or an undefined metric."""
        if not math.isfinite(self.estimate) or self.estimate == 0:
            return 0
        return 1 if self.estimate > 0 else -1

    def to_dict(self) -> dict:
        return {"metric": self.metric, "a": self.a, "b": self.b, "difference": self.estimate, "low": self.low,
                "high": self.high, "level": self.level, "excludes_zero": self.excludes_zero,
                "num_pairs": self.num_pairs, "num_resamples": self.num_resamples, "runs_a": self.runs_a,
                "runs_b": self.runs_b}


def _stack(pairs: Sequence[PairAccumulators]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    conf = np.stack([p.semantic.conf for p in pairs]).astype(np.int64)  # (P, K, K)
    missed = np.stack([p.semantic.missed for p in pairs]).astype(np.int64)  # (P, K)
    counts = np.stack([p.depth.counts for p in pairs]).astype(np.int64)  # (P, 3, 4)
    sums = np.stack([p.depth.sums for p in pairs]).astype(np.float64)  # (P, 3, 2)
    return conf, missed, counts, sums


def _pooled(template: PairAccumulators, conf, missed, counts, sums) -> tuple[SemanticConfusion, DepthAccumulator]:
    sem = SemanticConfusion.from_conf(conf, template.semantic.ignore_index, missed)
    depth = DepthAccumulator(template.depth.min_depth)
    depth.counts[:] = counts
    depth.sums[:] = sums
    depth._sem_key = template.depth._sem_key
    return sem, depth


def metric_values(pairs: Sequence[PairAccumulators], metric: Metric, weights: np.ndarray) -> np.ndarray:
    """``metric`` of the pooled accumulators for each row of ``weights`` ((R, P) multiplicities of the pairs)."""
    conf, missed, counts, sums = _stack(pairs)
    P = len(pairs)
    w = np.asarray(weights)
    if w.ndim != 2 or w.shape[1] != P:
        raise ValueError(f"weights must be (R, {P}), got {w.shape}")
    pooled_conf = (w @ conf.reshape(P, -1)).reshape(len(w), *conf.shape[1:])  # (R, K, K)
    pooled_missed = w @ missed  # (R, K)
    pooled_counts = (w @ counts.reshape(P, -1)).reshape(len(w), *counts.shape[1:])  # (R, 3, 4)
    pooled_sums = (w.astype(np.float64) @ sums.reshape(P, -1)).reshape(len(w), *sums.shape[1:])  # (R, 3, 2)
    return np.array([metric(*_pooled(pairs[0], pooled_conf[r], pooled_missed[r], pooled_counts[r],
                                     pooled_sums[r])) for r in range(len(w))])


def resample_weights(num_pairs: int, num_resamples: int, seed: int) -> np.ndarray:
    """(R, P) int64 multiplicities: row r counts how often each pair was drawn in resample r (P draws)."""
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, num_pairs, size=(num_resamples, num_pairs))  # (R, P) drawn pair indices
    rows = np.repeat(np.arange(num_resamples), num_pairs)
    w = np.zeros((num_resamples, num_pairs), dtype=np.int64)
    np.add.at(w, (rows, draws.reshape(-1)), 1)
    return w


def _interval(diffs: np.ndarray, level: float) -> tuple[float, float]:
    """The percentile interval of the resampled differences ``diffs`` (R,), NaN resamples dropped (NaN, NaN when
    none is left)."""
    diffs = diffs[np.isfinite(diffs)]
    if not diffs.size:
        return math.nan, math.nan
    low, high = np.quantile(diffs, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def mean_interval(values, num_resamples: int = 2000, seed: int = 0,
                  level: float = 0.95) -> tuple[float, float, float]:
    """The mean of per-pair numbers ``values`` (P,) and its percentile bootstrap interval over the pairs (the same
    resamples as the metrics' intervals, :func:`resample_weights`): (mean, low, high)."""
    x = np.asarray(values, dtype=np.float64)
    w = resample_weights(len(x), num_resamples, seed)  # (R, P)
    return (float(x.mean()), *_interval(w @ x / len(x), level))


def paired_bootstrap(
    a: Sequence[PairAccumulators],
    b: Sequence[PairAccumulators],
    metric: Metric,
    name: str = "metric",
    num_resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> Difference:
    """The difference ``metric(a) - metric(b)`` over the same test pairs, with a paired percentile interval.

    Args:
        a, b: per-pair accumulators of the two methods, the same pairs in the same order.
        metric: dataset-level metric of pooled accumulators (see :data:`Metric`); NaN resamples (e.g. a class-free
            resample) are dropped from the quantiles.
        name: recorded in the result.
        num_resamples: bootstrap resamples (2000 gives quantiles to about +-0.01 of the interval's width).
        level: coverage of the interval.
        seed: of the resampling (results are reproducible).
    Raises:
        ValueError: different pair counts, no pairs, or a level outside (0, 1).
    """
    if len(a) != len(b):
        raise ValueError(f"paired bootstrap needs the same pairs for both methods, got {len(a)} and {len(b)}")
    if not a:
        raise ValueError("no test pairs")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    P = len(a)
    full = np.ones((1, P), dtype=np.int64)
    va, vb = float(metric_values(a, metric, full)[0]), float(metric_values(b, metric, full)[0])
    w = resample_weights(P, num_resamples, seed)
    diffs = metric_values(a, metric, w) - metric_values(b, metric, w)  # (R,)
    low, high = _interval(diffs, level)
    return Difference(name, va, vb, va - vb, low, high, level, P, num_resamples)


def run_bootstrap(
    a_runs: Sequence[Sequence[PairAccumulators]],
    b_runs: Sequence[Sequence[PairAccumulators]],
    metric: Metric,
    name: str = "metric",
    num_resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
    paired_runs: bool = False,
) -> Difference:
    """The difference of two methods' metrics averaged over their training runs, with an interval that covers
    both the test pairs and the spread between training runs (a two-level percentile bootstrap).

    The estimate is ``mean_k metric(a_runs[k]) - mean_k metric(b_runs[k])`` on all pairs. Each resample draws the
    test pairs with replacement (the same draw for every run of both methods, as :func:`paired_bootstrap`, whose
    weights it uses with the same ``seed``) and, independently, as many runs of each method as it has, with
    replacement; its difference is that of the drawn runs' mean metrics on the drawn pairs. With one run each
    this is :func:`paired_bootstrap` exactly. ``paired_runs``: run k of a and of b come from the same training
    (e.g. one model given 4 source views or 1), so one draw of run indices serves both.

    Args:
        a_runs, b_runs: per training run, the per-pair accumulators of the same test pairs in the same order.
        metric, name, num_resamples, level, seed: as :func:`paired_bootstrap`.
        paired_runs: draw the same runs for a and b (needs as many runs of each).
    Raises:
        ValueError: no runs, runs of different pairs, a level outside (0, 1), or ``paired_runs`` with different
            run counts.
    """
    if not a_runs or not b_runs:
        raise ValueError("run bootstrap needs at least one run of each method")
    if paired_runs and len(a_runs) != len(b_runs):
        raise ValueError(f"paired runs need as many runs of each method, got {len(a_runs)} and {len(b_runs)}")
    P = len(a_runs[0])
    if any(len(r) != P for r in (*a_runs, *b_runs)):
        raise ValueError(f"run bootstrap needs the same pairs in every run, got "
                         f"{sorted({len(r) for r in (*a_runs, *b_runs)})} pairs")
    if len(a_runs) == 1 and len(b_runs) == 1:
        return paired_bootstrap(a_runs[0], b_runs[0], metric, name, num_resamples, level, seed)
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if not P:
        raise ValueError("no test pairs")
    full = np.ones((1, P), dtype=np.int64)
    va = float(np.mean([metric_values(r, metric, full)[0] for r in a_runs]))
    vb = float(np.mean([metric_values(r, metric, full)[0] for r in b_runs]))
    w = resample_weights(P, num_resamples, seed)  # (R, P), as paired_bootstrap's
    ma = np.stack([metric_values(r, metric, w) for r in a_runs])  # (Ka, R): run k's metric on resample r
    mb = np.stack([metric_values(r, metric, w) for r in b_runs])  # (Kb, R)
    rng = np.random.default_rng([int(seed), 0x72756E73])  # the runs' draws, apart from the pairs'
    cols = np.arange(num_resamples)
    ia = rng.integers(0, len(a_runs), size=(len(a_runs), num_resamples))  # (Ka, R) drawn runs of a
    ib = ia if paired_runs else rng.integers(0, len(b_runs), size=(len(b_runs), num_resamples))  # (Kb, R)
    diffs = ma[ia, cols].mean(axis=0) - mb[ib, cols].mean(axis=0)  # (R,)
    low, high = _interval(diffs, level)
    return Difference(name, va, vb, va - vb, low, high, level, P, num_resamples, len(a_runs), len(b_runs))


def save_pairs(path: str | Path, pairs: Sequence[PairAccumulators]) -> Path:
    """Write per-pair accumulators as one ``.npz`` of plain arrays (conf (P, K, K), missed (P, K), depth counts
    (P, 3, 4) and sums (P, 3, 2)), atomically; :func:`load_pairs` reads it without pickle."""
    conf, missed, counts, sums = _stack(pairs)
    buf = io.BytesIO()
    np.savez(buf, conf=conf, missed=missed, counts=counts, sums=sums,
             min_depth=np.float64(pairs[0].depth.min_depth))
    path = Path(path)
    with atomic_write(path) as f:
        f.write(buf.getvalue())
    return path


def load_pairs(path: str | Path, stuff_ids: Iterable[int], ignore_index: int = IGNORE_INDEX) -> list[PairAccumulators]:
    """Inverse of :func:`save_pairs` (depth counts split by the given stuff ids, as when they were made)."""
    with np.load(Path(path), allow_pickle=False) as z:
        conf, missed, counts, sums = z["conf"], z["missed"], z["counts"], z["sums"]
        min_depth = float(z["min_depth"])
    key = (frozenset(int(i) for i in stuff_ids), int(ignore_index))
    out = []
    for i in range(len(conf)):
        depth = DepthAccumulator(min_depth)
        depth.counts[:] = counts[i]
        depth.sums[:] = sums[i]
        depth._sem_key = key
        out.append(PairAccumulators(SemanticConfusion.from_conf(conf[i], ignore_index, missed[i]), depth))
    return out
