"""CUDA timings for benchmarks/gpu_check.sh: a training step with mixed precision per setting, and whole-image
inference (exact and fast) at 128x96, on synthetic inputs of benchmarks/train_bench.py's shapes.

    python benchmarks/gpu_timings.py [--settings cpu-small pixelnerf] [--steps 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import train_bench  # noqa: E402


def _timed(fn, n: int) -> float:
    fn()
    torch.cuda.synchronize()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", nargs="+", default=["cpu-small", "pixelnerf"], help="train_bench settings")
    ap.add_argument("--steps", type=int, default=5, help="timed steps / images (median)")
    args = ap.parse_args()
    from viewseg.core.camera import Intrinsics, look_at_opencv
    from viewseg.model import Rays, ViewSeg, render_image
    from viewseg.model.inference import EXACT, InferenceConfig
    from viewseg.model.losses import viewseg_loss
    from viewseg.train.trainer import make_optimizer

    dev = torch.device("cuda")
    dtype = torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    print(f"# gpu_timings: {torch.cuda.get_device_name()}, torch {torch.__version__}, autocast {dtype}\n")
    print("| setting | rays/step | samples | s/step | rays/s |\n|---|---|---|---|---|")
    for name in args.settings:
        cfg = train_bench.setting(name, 0)
        torch.manual_seed(0)
        model = ViewSeg(cfg.model).to(dev)
        opt = make_optimizer(model, cfg.optim.lr, dev)
        src, K, c2w, rays, R = train_bench.make_inputs(cfg)
        src, K, c2w, rays = src.to(dev), K.to(dev), c2w.to(dev), Rays(rays.origins.to(dev), rays.dirs.to(dev))
        Rt = cfg.data.rays_per_image
        rgb, sem = torch.rand(1, R, 3, device=dev), torch.randint(0, cfg.model.num_classes, (1, R), device=dev)
        scaler = torch.amp.GradScaler("cuda", enabled=dtype == torch.float16)

        def step():
            with torch.autocast("cuda", dtype):
                out = model(src, K, c2w, rays)
                loss = viewseg_loss(out, rgb[:, :Rt], sem[:, :Rt], rgb[:, Rt:], sem[:, Rt:]).total
            opt.zero_grad()
            scaler.scale(loss).backward()
            scaler.step(opt)
            scaler.update()

        s = _timed(step, args.steps)
        print(f"| {name} | {R} | {cfg.model.n_coarse}+{cfg.model.n_fine} | {s:.3f} | {R / s:.0f} |")
    cfg = train_bench.setting("cpu-small", 0)
    torch.manual_seed(0)
    model = ViewSeg(cfg.model).to(dev).eval()
    src, K, c2w, _, _ = train_bench.make_inputs(cfg)
    K_t = torch.tensor(Intrinsics.from_hfov(128, 96, 60.0).K, dtype=torch.float32)
    c2w_t = torch.tensor(look_at_opencv([0, 0, 1.5], [1, 1, 1.2]), dtype=torch.float32)
    print("\n| inference, cpu-small model, 128x96 | s/image |\n|---|---|")
    for label, inf in (("exact", EXACT), ("fast (default)", InferenceConfig())):
        s = _timed(lambda: render_image(model, src[0], K[0], c2w[0], K_t, c2w_t, 96, 128, inference=inf), args.steps)
        print(f"| {label} | {s:.3f} |")


if __name__ == "__main__":
    main()
