"""Training-step speed of ViewSeg against the machine's limit, per setting and per speed option.

One step = encode the 4 source views once + coarse and fine passes over target and source-view rays + loss +
backward + Adam, on synthetic inputs of the setting's shapes. Settings: the presets, and ``pixelnerf`` (the side by
side setting of benchmarks/pixelnerf_bench.py: 4 sources 96x128, ResNet-34, 512 target rays, 64 + 64 samples).
Variants: float32 eager, CPU bfloat16 autocast, torch.compile of the point MLP, both. The variants run interleaved
over ``--rounds`` rounds (the machines are noisy); each row keeps its best round's median step.

Roofline columns: FLOPs of a step (torch.utils.flop_counter: matmuls and convolutions, forward + backward; the
MLP's forward count is checked against a hand count), achieved GFLOP/s, and the fraction of the GEMM peak measured
in the same run (float32 peak for float32 rows, bfloat16 peak for bfloat16 rows). Then a per-part profile of one
step of the fastest and the plain variant: encoder, feature sampling, MLP, rendering, backward.

    python benchmarks/train_bench.py [--settings cpu-small pixelnerf] [--steps 2] [--rounds 2]
    python benchmarks/train_bench.py --settings cpu-quality cpu-quality+model.n_fine=16 cpu-quality
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # roofline.py beside this script
import roofline  # noqa: E402


@dataclass(frozen=True)
class Variant:
    name: str
    bf16: bool
    compile: bool


VARIANTS = (Variant("fp32", False, False), Variant("bf16 autocast", True, False),
            Variant("compile", False, True), Variant("compile + bf16", True, True))


def setting(name: str, paper_rays: int):
    from viewseg.core.config import apply_overrides
    from viewseg.train.config import preset

    if "+" in name:  # PRESET+KEY=VALUE,KEY=VALUE: a preset with overrides, e.g. cpu-quality+model.n_fine=16
        base, sets = name.split("+", 1)
        return apply_overrides(setting(base, paper_rays), sets.split(","))
    if name == "pixelnerf":
        return apply_overrides(preset("cpu-small"), ["model.n_coarse=64", "model.n_fine=64",
                                                     "data.rays_per_image=512", "data.source_rays_per_image=0"])
    cfg = preset(name)
    if name == "paper" and paper_rays:
        scale = paper_rays / cfg.data.rays_per_image
        cfg = apply_overrides(cfg, [f"data.rays_per_image={paper_rays}",
                                    f"data.source_rays_per_image={max(1, int(cfg.data.source_rays_per_image * scale))}"])
    return cfg


def make_inputs(cfg, B: int = 1):
    """Random source views around a room-sized volume, with the setting's resolution and ray counts."""
    from viewseg.core.camera import Intrinsics, look_at_opencv
    from viewseg.model import Rays

    W, H, V = cfg.data.width, cfg.data.height, 4
    K = torch.tensor(Intrinsics.from_hfov(W, H, 60.0).K, dtype=torch.float32)
    c2w = torch.stack([torch.tensor(look_at_opencv([2 * (v % 2) - 1, 2 * (v // 2) - 1, 1.5], [0, 0, 1.2]),
                                    dtype=torch.float32) for v in range(V)])  # (V, 4, 4)
    R = cfg.data.rays_per_image + V * cfg.data.source_rays_per_image
    g = torch.Generator().manual_seed(0)
    dirs = torch.nn.functional.normalize(torch.randn(B, R, 3, generator=g), dim=-1)
    rays = Rays(origins=torch.zeros(B, R, 3) + torch.tensor([0.0, 0.0, 1.5]), dirs=dirs)
    src_rgb = torch.rand(B, V, 3, H, W, generator=g)
    return src_rgb, K.expand(B, V, 3, 3), c2w.expand(B, V, 4, 4), rays, R


def make_step(cfg, variant: Variant):
    """(step function, rays per step); the model and Adam are built with seed 0."""
    from viewseg.model import ViewSeg
    from viewseg.model.losses import viewseg_loss
    from viewseg.train.trainer import make_optimizer

    torch.manual_seed(0)
    model = ViewSeg(cfg.model)
    if variant.compile:
        model.compile_point_mlps()
    opt = make_optimizer(model, cfg.optim.lr, torch.device("cpu"))  # viewseg-train's optimizer
    src_rgb, K, c2w, rays, R = make_inputs(cfg)
    Rt = cfg.data.rays_per_image
    tgt_rgb, tgt_sem = torch.rand(1, R, 3), torch.randint(0, cfg.model.num_classes, (1, R))

    def step():
        with torch.autocast("cpu", torch.bfloat16, enabled=variant.bf16):
            out = model(src_rgb, K, c2w, rays, perturb=True)
            loss = viewseg_loss(out, tgt_rgb[:, :Rt], tgt_sem[:, :Rt], tgt_rgb[:, Rt:], tgt_sem[:, Rt:]).total
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step, R, model


def median_step(step, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def check_flop_count(cfg) -> tuple[int, int]:
    """(flop_counter, hand count) of one forward of the implicit function at 1000 points seen by 4 views."""
    from viewseg.model.encoding import encoding_dim
    from viewseg.model.mlp import ResnetFC

    m = cfg.model
    mlp = ResnetFC(encoding_dim(m.num_freqs, m.use_viewdirs), m.feature_dim, m.hidden, m.num_classes,
                   m.trunk_blocks, m.combine_layer, m.n_head_blocks)
    x = torch.randn(1, 4, 1000, encoding_dim(m.num_freqs, m.use_viewdirs))
    z = torch.randn(1, 4, 1000, mlp.latent_dim)
    with torch.no_grad():
        counted = roofline.count_flops(lambda: mlp(x, z))
    return counted, roofline.mlp_flops(m, 1000, 4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", nargs="+", default=["cpu-small", "pixelnerf"],
                    help="presets (cpu-tiny, cpu-small, cpu-quality, paper) and/or pixelnerf, each optionally with "
                         "overrides: PRESET+KEY=VALUE[,KEY=VALUE...] (e.g. cpu-quality+model.n_fine=16); "
                         "list the plain setting again after it to re-time it in the same run")
    ap.add_argument("--variants", nargs="+", default=[v.name for v in VARIANTS], choices=[v.name for v in VARIANTS],
                    help="speed options to compare")
    ap.add_argument("--paper-rays", type=int, default=256,
                    help="target rays of the paper preset on CPU (its source-view rays scaled alike)")
    ap.add_argument("--steps", type=int, default=2, help="timed steps per variant and round (median)")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds (best kept)")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    from viewseg.model import tune_cpu_allocator

    tune_cpu_allocator()  # as viewseg-train does on a CPU
    print(f"# train_bench: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU, tuned allocator\n")
    peaks = roofline.gemm_peak()
    print("| GEMM (same run) | GFLOP/s |\n|---|---|")
    for k, v in peaks.items():
        print(f"| {k} | {v:.0f} |")
    counted, by_hand = check_flop_count(setting(args.settings[0], args.paper_rays))
    print(f"\nMLP forward, 1000 points x 4 views: flop_counter {counted / 1e9:.3f} GFLOP, by hand "
          f"{by_hand / 1e9:.3f} GFLOP\n")
    variants = [v for v in VARIANTS if v.name in args.variants]
    print("| setting | variant | rays/step | samples | GFLOP/step | warm-up (s) | s/step | rays/s | GFLOP/s | "
          "% of peak |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.settings:
        cfg = setting(name, args.paper_rays)
        steps, warm = {}, {}
        for v in variants:
            steps[v.name], R, _ = make_step(cfg, v)
            t0 = time.perf_counter()
            steps[v.name]()  # warm-up (compilation for the compiled variants)
            warm[v.name] = time.perf_counter() - t0
        flops = roofline.count_flops(make_step(cfg, VARIANTS[0])[0])
        best = {v.name: float("inf") for v in variants}
        for _ in range(args.rounds):
            for v in variants:
                best[v.name] = min(best[v.name], median_step(steps[v.name], args.steps))
        for v in variants:
            s = best[v.name]
            pk = roofline.peak(peaks, "bf16" if v.bf16 else "fp32")
            print(f"| {name} | {v.name} | {R} | {cfg.model.n_coarse}+{cfg.model.n_fine} | {flops / 1e9:.0f} | "
                  f"{warm[v.name]:.1f} | {s:.2f} | {R / s:.0f} | {flops / s / 1e9:.1f} | "
                  f"{100 * flops / s / 1e9 / pk:.0f}% |")
        fastest = min(variants, key=lambda v: best[v.name])
        print(f"\n| {name}: seconds per part, one profiled step | " + " | ".join(
            f"{v.name}" for v in dict.fromkeys([variants[0], fastest])) + " |")
        print("|---|" + "---|" * len(dict.fromkeys([variants[0], fastest])))
        parts = [roofline.part_times(steps[v.name]) for v in dict.fromkeys([variants[0], fastest])]
        for row in parts[0]:
            print(f"| {row} | " + " | ".join(f"{p[row]:.2f}" for p in parts) + " |")
        print()


if __name__ == "__main__":
    main()
