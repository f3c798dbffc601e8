"""Training-step and inference speed of ViewSeg per preset, on synthetic inputs of each preset's shapes.

One step = encode the 4 source views once + coarse and fine passes over target and source-view rays + loss +
backward + Adam. Median of ``--steps`` timed steps after one warm-up. Full-image inference uses
``render_image`` (chunked, no grad); at 1024x768 only ``--chunks`` chunks are timed and the whole image is
extrapolated (marked as such). Prints markdown tables.

    python benchmarks/train_bench.py [--presets cpu-tiny cpu-small paper] [--paper-rays 256] [--steps 3]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

import torch


def make_inputs(cfg, B: int = 1):
    """Random source views around a room-sized volume, with the preset's resolution and ray counts."""
    from viewseg.model import Rays
    from viewseg.core.camera import Intrinsics, look_at_opencv

    W, H, V = cfg.data.width, cfg.data.height, 4
    intr = Intrinsics.from_hfov(W, H, 60.0)
    K = torch.tensor(intr.K, dtype=torch.float32)
    c2w = torch.stack([torch.tensor(look_at_opencv([2 * (v % 2) - 1, 2 * (v // 2) - 1, 1.5], [0, 0, 1.2]),
                                    dtype=torch.float32) for v in range(V)])  # (V, 4, 4)
    R = cfg.data.rays_per_image + V * cfg.data.source_rays_per_image
    g = torch.Generator().manual_seed(0)
    dirs = torch.nn.functional.normalize(torch.randn(B, R, 3, generator=g), dim=-1)
    rays = Rays(origins=torch.zeros(B, R, 3) + torch.tensor([0.0, 0.0, 1.5]), dirs=dirs)
    src_rgb = torch.rand(B, V, 3, H, W, generator=g)
    return src_rgb, K.expand(B, V, 3, 3), c2w.expand(B, V, 4, 4), rays, R


def time_steps(cfg, steps: int) -> tuple[float, int]:
    from viewseg.model import ViewSeg
    from viewseg.train.losses import viewseg_loss

    model = ViewSeg(cfg.model)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.optim.lr)
    src_rgb, K, c2w, rays, R = make_inputs(cfg)
    Rt = cfg.data.rays_per_image
    tgt_rgb, tgt_sem = torch.rand(1, R, 3), torch.randint(0, cfg.model.num_classes, (1, R))
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        out = model(src_rgb, K, c2w, rays, perturb=True)
        loss = viewseg_loss(out, tgt_rgb[:, :Rt], tgt_sem[:, :Rt], tgt_rgb[:, Rt:], tgt_sem[:, Rt:]).total
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i:  # the first step warms up
            times.append(time.perf_counter() - t0)
    return statistics.median(times), R


def time_image(cfg, width: int, height: int, max_chunks: int | None, chunk: int = 4096) -> tuple[float, bool]:
    """Seconds for one full target image at width x height (extrapolated from max_chunks chunks if given)."""
    from viewseg.model import ViewSeg, render_image
    from viewseg.core.camera import Intrinsics, look_at_opencv

    model = ViewSeg(cfg.model).eval()
    src_rgb, K, c2w, _, _ = make_inputs(cfg)
    intr = Intrinsics.from_hfov(width, height, 60.0)
    K_t = torch.tensor(intr.K, dtype=torch.float32)
    c2w_t = torch.tensor(look_at_opencv([0, 0, 1.5], [1, 1, 1.2]), dtype=torch.float32)
    total = width * height
    if max_chunks is None or max_chunks * chunk >= total:
        t0 = time.perf_counter()
        render_image(model, src_rgb[0], K[0], c2w[0], K_t, c2w_t, height, width, chunk=chunk)
        return time.perf_counter() - t0, False
    rows = max(1, (max_chunks * chunk) // width)  # time a band of full rows, same per-ray cost
    K_band = K_t.clone()
    t0 = time.perf_counter()
    render_image(model, src_rgb[0], K[0], c2w[0], K_band, c2w_t, rows, width, chunk=chunk)
    dt = time.perf_counter() - t0
    return dt * total / (rows * width), True


def main() -> None:
    from viewseg.core.config import apply_overrides
    from viewseg.train.config import preset

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presets", nargs="+", default=["cpu-tiny", "cpu-small", "paper"], help="presets to time")
    ap.add_argument("--paper-rays", type=int, default=256,
                    help="target rays of the paper preset on CPU (its source-view rays scaled alike)")
    ap.add_argument("--steps", type=int, default=3, help="timed steps per preset (median)")
    ap.add_argument("--chunks", type=int, default=2, help="chunks timed for the 1024x768 image (extrapolated)")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"# train_bench: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU\n")
    print("| preset | backbone | resolution | rays/step | samples | s/step | rays/s |")
    print("|---|---|---|---|---|---|---|")
    small = None
    for name in args.presets:
        cfg = preset(name)
        if name == "paper" and args.paper_rays:
            scale = args.paper_rays / cfg.data.rays_per_image
            cfg = apply_overrides(cfg, [f"data.rays_per_image={args.paper_rays}",
                                        f"data.source_rays_per_image={max(1, int(cfg.data.source_rays_per_image * scale))}"])
        if name == "cpu-small":
            small = cfg
        s, R = time_steps(cfg, args.steps)
        note = " (rays reduced)" if name == "paper" and args.paper_rays else ""
        print(f"| {name}{note} | {cfg.model.backbone} | {cfg.data.width}x{cfg.data.height} | {R} | "
              f"{cfg.model.n_coarse}+{cfg.model.n_fine} | {s:.2f} | {R / s:.0f} |")
    if small is not None:
        print("\n| full-image inference (cpu-small model) | seconds |")
        print("|---|---|")
        t, _ = time_image(small, small.data.width, small.data.height, None)
        print(f"| {small.data.width}x{small.data.height} | {t:.1f} |")
        t, extrap = time_image(small, 1024, 768, args.chunks)
        print(f"| 1024x768 | {t:.0f}{' (extrapolated from a band of rows)' if extrap else ''} |")


if __name__ == "__main__":
    main()
