"""The paired bootstrap of viewseg.eval.bootstrap against hand-computed cases."""

import itertools

import numpy as np
import pytest

from viewseg.eval.bootstrap import (PairAccumulators, mean_interval, paired_bootstrap, resample_weights,
                                    run_bootstrap)
from viewseg.eval.metrics import DepthAccumulator, SemanticConfusion


def depth_pair(abs_error: float, pixels: int = 10) -> PairAccumulators:
    """A pair whose every pixel (true depth 2 m) has the given absolute error; one class, always right."""
    sem = SemanticConfusion(2)
    sem.update(np.zeros(pixels, dtype=np.int64), np.zeros(pixels, dtype=np.int64))
    depth = DepthAccumulator()
    depth.update(np.full(pixels, 2.0 + abs_error), np.full(pixels, 2.0))
    return PairAccumulators(sem, depth)


def l1(sem, depth) -> float:
    return depth.compute().l1


def test_resample_weights_draw_each_resample_P_times():
    w = resample_weights(5, 300, seed=1)
    assert w.shape == (300, 5) and (w.sum(axis=1) == 5).all() and (w >= 0).all()
    assert (w.mean(axis=0) > 0.8).all() and (w.mean(axis=0) < 1.2).all()  # each pair drawn once on average


def test_interval_matches_the_enumerated_bootstrap_distribution():
    """3 pairs with equal pixel counts and per-pair L1 differences 1, 2, 3 cm: the bootstrap distribution of the
    pooled difference is that of the mean of 3 draws with replacement, enumerated here exactly (27 outcomes)."""
    a = [depth_pair(e) for e in (0.01, 0.02, 0.03)]
    b = [depth_pair(0.0) for _ in range(3)]
    d = paired_bootstrap(a, b, l1, "l1", num_resamples=20000, seed=0)
    assert d.estimate == pytest.approx(0.02) and d.a == pytest.approx(0.02) and d.b == 0
    outcomes = np.sort([np.mean(c) for c in itertools.product((0.01, 0.02, 0.03), repeat=3)])  # (27,)
    # the 2.5% / 97.5% quantiles of the 27 equally likely means: the lowest mean 0.01 has mass 1/27 = 3.7% > 2.5%
    assert outcomes[0] == pytest.approx(0.01) and outcomes[-1] == pytest.approx(0.03)
    assert d.low == pytest.approx(0.01) and d.high == pytest.approx(0.03)
    assert d.excludes_zero and d.sign == 1
    # the 50% interval: the quartiles of the enumerated distribution (its CDF is >= 0.1 away from 0.25 and 0.75
    # at every jump, so 20000 resamples land on the same outcome)
    cdf = np.arange(1, 28) / 27
    q25, q75 = outcomes[np.searchsorted(cdf, 0.25)], outcomes[np.searchsorted(cdf, 0.75)]
    assert (q25, q75) == (pytest.approx(0.05 / 3), pytest.approx(0.07 / 3))
    half = paired_bootstrap(a, b, l1, "l1", num_resamples=20000, level=0.5, seed=0)
    assert half.low == pytest.approx(q25) and half.high == pytest.approx(q75)


def test_mean_interval_of_per_pair_numbers_matches_the_enumerated_distribution():
    """Per-pair values 1, 2, 3: the bootstrap means are those of 3 draws with replacement (27 outcomes), so the
    95% interval spans the lowest and highest, 1 and 3, and the 50% one the quartiles 5/3 and 7/3."""
    assert mean_interval([1.0, 2.0, 3.0], num_resamples=20000) == pytest.approx((2.0, 1.0, 3.0))
    assert mean_interval([1.0, 2.0, 3.0], num_resamples=20000, level=0.5) == pytest.approx((2.0, 5 / 3, 7 / 3))
    assert mean_interval([0.4] * 4) == pytest.approx((0.4, 0.4, 0.4))


def test_pairing_removes_shared_variation():
    """b is a plus a constant 1 cm on every pair: the paired interval is exactly [-1 cm, -1 cm] although the
    pairs themselves vary a lot."""
    errors = [0.0, 0.5, 2.0, 0.1, 1.0]
    a = [depth_pair(e) for e in errors]
    b = [depth_pair(e + 0.01) for e in errors]
    d = paired_bootstrap(a, b, l1, num_resamples=500)
    assert d.estimate == pytest.approx(-0.01)
    assert d.low == pytest.approx(-0.01) and d.high == pytest.approx(-0.01)
    assert d.excludes_zero and d.sign == -1


def test_same_method_gives_a_zero_interval_and_no_finding():
    a = [depth_pair(e) for e in (0.1, 0.3)]
    d = paired_bootstrap(a, a, l1)
    assert (d.estimate, d.low, d.high) == (0, 0, 0) and not d.excludes_zero and d.sign == 0


def test_pooled_metric_weights_pairs_by_pixels():
    """The pooled L1 of a 10-pixel pair with error 1 and a 30-pixel pair with error 0 is 0.25, not 0.5."""
    a = [depth_pair(1.0, pixels=10), depth_pair(0.0, pixels=30)]
    b = [depth_pair(0.0, pixels=10), depth_pair(0.0, pixels=30)]
    assert paired_bootstrap(a, b, l1, num_resamples=10).estimate == pytest.approx(0.25)


def test_mismatched_pairs_are_refused():
    with pytest.raises(ValueError, match="same pairs"):
        paired_bootstrap([depth_pair(0.0)], [depth_pair(0.0), depth_pair(0.0)], l1)
    with pytest.raises(ValueError, match="no test pairs"):
        paired_bootstrap([], [], l1)


def test_run_bootstrap_with_one_run_each_is_the_paired_bootstrap():
    a = [depth_pair(e) for e in (0.1, 0.0, 0.4, 0.2)]
    b = [depth_pair(e) for e in (0.0, 0.3, 0.1, 0.1)]
    assert run_bootstrap([a], [b], l1, "l1", num_resamples=300, seed=4) == paired_bootstrap(
        a, b, l1, "l1", num_resamples=300, seed=4)


def test_run_bootstrap_covers_the_spread_between_runs():
    """Two runs of a, one with no error and one 2 cm off on every pair, against b with no error: the estimate is
    the runs' mean, 1 cm; the pairs do not matter (every pair alike within a run) and the two drawn runs' mean is
    0, 1 or 2 cm with probabilities 1/4, 1/2, 1/4, so the 95% interval is [0, 2 cm] and the 40% one [1 cm, 1 cm]."""
    a_runs = [[depth_pair(0.0) for _ in range(5)], [depth_pair(0.02) for _ in range(5)]]
    b_runs = [[depth_pair(0.0) for _ in range(5)]]
    d = run_bootstrap(a_runs, b_runs, l1, "l1", num_resamples=20000, seed=0)
    assert d.estimate == pytest.approx(0.01) and d.a == pytest.approx(0.01) and d.b == 0
    assert (d.runs_a, d.runs_b, d.num_pairs) == (2, 1, 5)
    assert d.low == pytest.approx(0.0) and d.high == pytest.approx(0.02) and not d.excludes_zero
    mid = run_bootstrap(a_runs, b_runs, l1, "l1", num_resamples=20000, level=0.4, seed=0)
    assert mid.low == pytest.approx(0.01) and mid.high == pytest.approx(0.01)
    # the same with one run only: the paired bootstrap of run 1 alone, a zero-width interval at 2 cm
    one = run_bootstrap(a_runs[1:], b_runs, l1, num_resamples=200)
    assert one.low == pytest.approx(0.02) and one.high == pytest.approx(0.02)


def test_paired_runs_draw_the_same_run_of_both_methods():
    """Run k of b is run k of a plus 1 cm everywhere; the runs differ a lot. Drawn together, the difference is
    exactly -1 cm in every resample; drawn apart, the runs' spread widens the interval."""
    a_runs = [[depth_pair(e) for _ in range(4)] for e in (0.0, 0.5, 1.0)]
    b_runs = [[depth_pair(e + 0.01) for _ in range(4)] for e in (0.0, 0.5, 1.0)]
    d = run_bootstrap(a_runs, b_runs, l1, num_resamples=500, paired_runs=True)
    assert d.estimate == pytest.approx(-0.01) and d.low == pytest.approx(-0.01) and d.high == pytest.approx(-0.01)
    apart = run_bootstrap(a_runs, b_runs, l1, num_resamples=500)
    assert apart.estimate == pytest.approx(-0.01) and apart.low < -0.2 and apart.high > 0.2
    with pytest.raises(ValueError, match="as many runs"):
        run_bootstrap(a_runs, b_runs[:2], l1, paired_runs=True)
    with pytest.raises(ValueError, match="same pairs in every run"):
        run_bootstrap(a_runs, [b_runs[0][:3]], l1)
    with pytest.raises(ValueError, match="at least one run"):
        run_bootstrap([], b_runs, l1)


def test_per_pair_accumulators_round_trip_through_npz(tmp_path):
    from viewseg.eval.bootstrap import load_pairs, save_pairs

    pairs = [depth_pair(e, pixels=n) for e, n in ((0.1, 5), (0.4, 7))]
    path = save_pairs(tmp_path / "a.npz", pairs)
    back = load_pairs(path, stuff_ids=[])
    assert len(back) == 2
    for p, q in zip(pairs, back):
        assert np.array_equal(p.semantic.conf, q.semantic.conf) and np.array_equal(p.depth.sums, q.depth.sums)
    assert paired_bootstrap(pairs, back, l1, num_resamples=20).estimate == 0
