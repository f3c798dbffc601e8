"""Evaluation speed: full-image ViewSeg inference per target size and the CloudSeg z-buffer, fast vs reference.

- ViewSeg: ``render_image`` of the cpu-small model (ResNet-34, 32 + 32 samples, random weights) for one target
  from 4 source views at 128x96, median of ``--repeats``, with glibc's default allocator settings and again after
  :func:`viewseg.model.tune_cpu_allocator` (process-wide, so that column is measured second, in the same run).
- CloudSeg: :func:`viewseg.model.cloudseg.splat` (vectorised) vs ``splat_reference`` (a Python loop, in
  ``tests/reference/cloudseg.py``) for the points of 4 source views lifted into one target, radius 1; the two outputs
  are checked equal.

    python benchmarks/eval_bench.py [--sizes 32x24 64x48 128x96] [--repeats 2]     (from the repository root)
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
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


def time_render(model, sizes, repeats: int) -> dict:
    from viewseg.model import render_image
    from viewseg.core.camera import Intrinsics, look_at_opencv

    g = torch.Generator().manual_seed(0)
    src = torch.rand(4, 3, 96, 128, generator=g)
    K = torch.tensor(Intrinsics.from_hfov(128, 96, 60.0).K, dtype=torch.float32).expand(4, 3, 3)
    c2w = torch.tensor(_cameras(), dtype=torch.float32)
    tgt = torch.tensor(look_at_opencv([0.0, -1.5, 1.5], [0, 0, 1.2]), dtype=torch.float32)
    out = {}
    for W, H in sizes:
        Kt = torch.tensor(Intrinsics.from_hfov(W, H, 60.0).K, dtype=torch.float32)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            render_image(model, src, K, c2w, Kt, tgt, H, W)
            times.append(time.perf_counter() - t0)
        out[(W, H)] = statistics.median(times)
    return out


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
    p.add_argument("--sizes", nargs="+", default=["32x24", "64x48", "128x96"], help="target sizes WxH")
    p.add_argument("--repeats", type=int, default=2, help="timed renders per size (median)")
    args = p.parse_args()
    if str(REPO_ROOT) not in sys.path:  # `python benchmarks/eval_bench.py` puts benchmarks/, not the root, first
        sys.path.insert(0, str(REPO_ROOT))
    from viewseg.model import ModelConfig, ViewSeg, tune_cpu_allocator

    sizes = [tuple(int(x) for x in s.split("x")) for s in args.sizes]
    torch.manual_seed(0)
    model = ViewSeg(ModelConfig(backbone="resnet34", num_classes=41, n_coarse=32, n_fine=32)).eval()
    print(f"{datetime.date.today()}, {platform.machine()}, {os.cpu_count()} CPUs, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads\n")
    default = time_render(model, sizes, args.repeats)
    tuned = time_render(model, sizes, args.repeats) if tune_cpu_allocator() else {}
    print("| target | rays | default allocator (s) | tuned allocator (s) |\n|---|---|---|---|")
    for W, H in sizes:
        t = tuned.get((W, H))
        print(f"| {W}x{H} | {W * H} | {default[(W, H)]:.2f} | {'-' if t is None else f'{t:.2f}'} |")
    n, t_fast, t_ref = time_splat()
    print(f"\n| CloudSeg z-buffer, 64x48 target, radius 1 | points | seconds |\n|---|---|---|\n"
          f"| splat (vectorised) | {n} | {t_fast:.4f} |\n| splat_reference (loop) | {n} | {t_ref:.2f} |")


if __name__ == "__main__":
    main()
