"""Evaluation speed against the machine's limit: full-image ViewSeg inference (exact and fast paths) and the
CloudSeg z-buffer, fast vs reference.

- ViewSeg: ``render_image`` of the cpu-small model (ResNet-34, 32 + 32 samples, random weights) for one target
  from 4 source views, per target size, for the exact path (every sample in float32) and the default fast path
  (:mod:`viewseg.model.inference`; with random weights its skips say little about a trained model's: see
  benchmarks/inference_bench.py for a checkpoint's speed and metrics). Best of ``--repeats`` renders, interleaved.
  Roofline columns: FLOPs of the image (torch.utils.flop_counter: matmuls and convolutions), achieved GFLOP/s and
  the fraction of the GEMM peak measured in the same run (bf16 peak for the bf16 path); then a per-part profile
  (encoder, feature sampling, MLP, rendering) of one 128x96 image per path.
- CloudSeg: :func:`viewseg.model.cloudseg.splat` (vectorised) vs ``splat_reference`` (a Python loop, in
  ``tests/reference/cloudseg.py``) for the points of 4 source views lifted into one target, radius 1; the two outputs
  are checked equal.

    python benchmarks/eval_bench.py [--sizes 64x48 128x96] [--repeats 2]     (from the repository root)
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

#: The repository root, for ``tests.reference`` (the slow references live beside the tests).
REPO_ROOT = Path(__file__).resolve().parents[1]


def _cameras(V: int = 4):
    from viewseg.core.camera import look_at_opencv

    return np.stack([look_at_opencv([2 * (v % 2) - 1, 2 * (v // 2) - 1, 1.5], [0, 0, 1.2]) for v in range(V)])


def render_fn(model, size, inference):
    """A closure rendering one (W, H) target of the fixed synthetic rig under ``inference``."""
    from viewseg.core.camera import Intrinsics, look_at_opencv
    from viewseg.model import render_image

    g = torch.Generator().manual_seed(0)
    src = torch.rand(4, 3, 96, 128, generator=g)
    K = torch.tensor(Intrinsics.from_hfov(128, 96, 60.0).K, dtype=torch.float32).expand(4, 3, 3)
    c2w = torch.tensor(_cameras(), dtype=torch.float32)
    tgt = torch.tensor(look_at_opencv([0.0, -1.5, 1.5], [0, 0, 1.2]), dtype=torch.float32)
    W, H = size
    Kt = torch.tensor(Intrinsics.from_hfov(W, H, 60.0).K, dtype=torch.float32)
    return lambda: render_image(model, src, K, c2w, Kt, tgt, H, W, inference=inference)


def time_splat(size=(64, 48), radius: int = 1) -> tuple[int, float, float]:
    from tests.reference.cloudseg import splat_reference
    from viewseg.model.cloudseg import lift_points, splat
    from viewseg.core.camera import Intrinsics, look_at_opencv

    W, H = size
    rng = np.random.default_rng(0)
    K = Intrinsics.from_hfov(W, H, 60.0).K
    depth = rng.uniform(1.0, 5.0, size=(4, H, W))
    labels = rng.integers(0, 41, size=(4, H, W))
    pts, labs = lift_points(labels, depth, np.stack([K] * 4), _cameras())
    tgt = look_at_opencv([0.0, -1.5, 1.5], [0, 0, 1.2])
    t0 = time.perf_counter()
    fast = splat(pts, labs, K, tgt, H, W, radius)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = splat_reference(pts, labs, K, tgt, H, W, radius)
    t_ref = time.perf_counter() - t0
    assert np.array_equal(fast.semantic, ref.semantic), "fast and reference splats differ"
    return len(pts), t_fast, t_ref


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", nargs="+", default=["64x48", "128x96"], help="target sizes WxH")
    p.add_argument("--repeats", type=int, default=2, help="timed renders per size and path (best, interleaved)")
    args = p.parse_args()
    if str(REPO_ROOT) not in sys.path:  # `python benchmarks/eval_bench.py` puts benchmarks/, not the root, first
        sys.path.insert(0, str(REPO_ROOT))
    sys.path.insert(0, str(REPO_ROOT / "benchmarks"))
    import roofline
    from viewseg.model import ModelConfig, ViewSeg, tune_cpu_allocator
    from viewseg.model.inference import EXACT, InferenceConfig

    tune_cpu_allocator()  # as every evaluation command does on a CPU
    sizes = [tuple(int(x) for x in s.split("x")) for s in args.sizes]
    torch.manual_seed(0)
    model = ViewSeg(ModelConfig(backbone="resnet34", num_classes=41, n_coarse=32, n_fine=32)).eval()
    print(f"{datetime.date.today()}, {platform.machine()}, {os.cpu_count()} CPUs, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, tuned allocator\n")
    peaks = roofline.gemm_peak()
    print("| GEMM (same run) | GFLOP/s |\n|---|---|")
    for k, v in peaks.items():
        print(f"| {k} | {v:.0f} |")
    paths = {"exact": EXACT, "fast (default)": InferenceConfig()}
    fns = {(size, name): render_fn(model, size, cfg) for size in sizes for name, cfg in paths.items()}
    best = {key: float("inf") for key in fns}
    for key, fn in fns.items():
        fn()  # warm-up
    for _ in range(args.repeats):
        for key, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[key] = min(best[key], time.perf_counter() - t0)
    print("\n| target | path | s/image | points evaluated | GFLOP/image | GFLOP/s | % of peak |")
    print("|---|---|---|---|---|---|---|")
    for (size, name), fn in fns.items():
        out = fn()
        flops = roofline.count_flops(fn)
        pts = out.points_evaluated or size[0] * size[1] * (2 * 32 + 32)
        pk = roofline.peak(peaks, "bf16" if paths[name].mlp_dtype(torch.device("cpu")) == torch.bfloat16 else "fp32")
        s = best[(size, name)]
        print(f"| {size[0]}x{size[1]} | {name} | {s:.2f} | {pts / 1e6:.2f} M | {flops / 1e9:.0f} | "
              f"{flops / s / 1e9:.1f} | {100 * flops / s / 1e9 / pk:.0f}% |")
    size = sizes[-1]
    parts = {name: roofline.part_times(fns[(size, name)]) for name in paths}
    print(f"\n| {size[0]}x{size[1]}: seconds per part, one profiled image | " + " | ".join(paths) + " |")
    print("|---|" + "---|" * len(paths))
    for row in next(iter(parts.values())):
        if row != "backward":
            print(f"| {row} | " + " | ".join(f"{parts[n][row]:.2f}" for n in paths) + " |")
    n, t_fast, t_ref = time_splat()
    print(f"\n| CloudSeg z-buffer, 64x48 target, radius 1 | points | seconds |\n|---|---|---|\n"
          f"| splat (vectorised) | {n} | {t_fast:.4f} |\n| splat_reference (loop) | {n} | {t_ref:.2f} |")


if __name__ == "__main__":
    main()
