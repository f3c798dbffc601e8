"""Roofline helpers shared by the benchmarks: the machine's measured GEMM peak, FLOP counts, per-part profiles.

- :func:`gemm_peak`: GFLOP/s of a large square matmul and of the implicit function's own shape (points x 128 @
  128 x 128), in float32 and bfloat16, measured in the calling run (never a copied figure).
- :func:`count_flops`: FLOPs of one call through ``torch.utils.flop_counter`` (matrix products and convolutions,
  forward and backward; elementwise work is not counted).
- :func:`mlp_flops`: the implicit function's matmul FLOPs counted by hand, to check the counter once.
- :func:`part_times`: seconds per model part (the ``viewseg.*`` profiler ranges of :mod:`viewseg.model.viewseg`:
  encoder, feature sampling, MLP, rendering) and in backward, from one profiled call.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch

#: The model's profiler ranges (viewseg.model.viewseg) and their row names.
PARTS = {"viewseg.encoder": "encoder", "viewseg.feature_sampling": "feature sampling", "viewseg.mlp": "MLP",
         "viewseg.rendering": "rendering"}


def _best(fn: Callable[[], object], repeats: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def gemm_peak(repeats: int = 5) -> dict[str, float]:
    """GFLOP/s (best of ``repeats``): ``{"fp32 2048^3": .., "fp32 262144x128x128": .., "bf16 ...": ..}``."""
    out = {}
    for name, dtype in (("fp32", torch.float32), ("bf16", torch.bfloat16)):
        for m, k, n in ((2048, 2048, 2048), (262144, 128, 128)):
            a, b = torch.randn(m, k, dtype=dtype), torch.randn(k, n, dtype=dtype)
            c = torch.empty(m, n, dtype=dtype)
            t = _best(lambda: torch.mm(a, b, out=c), repeats)
            out[f"{name} {m}x{k}x{n}"] = 2 * m * k * n / t / 1e9
    return out


def peak(peaks: dict[str, float], dtype: str) -> float:
    """The larger of the two measured GEMM rates of ``dtype`` ('fp32' or 'bf16'), GFLOP/s."""
    return max(v for k, v in peaks.items() if k.startswith(dtype))


def count_flops(fn: Callable[[], object]) -> int:
    """FLOPs of ``fn()`` (forward, and backward if it calls it) as counted by ``torch.utils.flop_counter``."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        fn()
    return counter.get_total_flops()


def mlp_flops(cfg, points: int, views: int) -> int:
    """Forward matmul FLOPs of the implicit function at ``points`` points seen by ``views`` source views (by hand:
    lin_in and the per-view trunk blocks for each point-view, the rest once per point)."""
    from viewseg.model.encoding import encoding_dim

    h = cfg.hidden
    d_in = encoding_dim(cfg.num_freqs, cfg.use_viewdirs)
    per_view = d_in * h + cfg.combine_layer * 2 * h * h
    after = (cfg.trunk_blocks - cfg.combine_layer) * 2 * h * h + 2 * cfg.n_head_blocks * 2 * h * h
    outputs = h * 4 + h * cfg.num_classes
    return 2 * points * (views * per_view + after + outputs)


def part_times(fn: Callable[[], object]) -> dict[str, float]:
    """Seconds of one profiled ``fn()`` per part (:data:`PARTS`), ``backward`` (autograd engine) and ``total``."""
    from torch.profiler import ProfilerActivity, profile

    t0 = time.perf_counter()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        fn()
    total = time.perf_counter() - t0
    out = {row: 0.0 for row in PARTS.values()}
    backward = 0.0
    for ev in prof.key_averages():
        if ev.key in PARTS:
            out[PARTS[ev.key]] += ev.cpu_time_total / 1e6
        elif ev.key.startswith("autograd::engine::evaluate_function"):
            backward += ev.cpu_time_total / 1e6
    out["backward"] = backward
    out["total"] = total
    return out
