"""Whole-image inference: each option of viewseg.model.inference, timed AND scored on a fixed checkpoint and pairs.

For every variant (exact = every sample in float32; then each option alone; then the default), the same checkpoint
renders the same pairs at the same target size through the evaluation loop (viewseg.eval.evaluate): seconds per
target, implicit-function evaluations per target (relative to the exact path), and mIoU / depth L1 with their
difference from the exact path. The variants run interleaved over ``--rounds`` rounds (these machines are noisy);
the table keeps each variant's fastest round (the metrics are the same in every round).

    python benchmarks/inference_bench.py RUN_OR_CHECKPOINT DATASET [--scenes synth_005] [--pairs 6] [--size 128x96]

For example after ``make demo``: ``outputs/demo/runs/finetune outputs/demo/dataset --scenes synth_005``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time

import torch


def variants():
    from viewseg.model.inference import EXACT, InferenceConfig

    return {
        "exact (fp32, every sample)": EXACT,
        "bf16 point MLP only": InferenceConfig(precision="bf16", coarse_stages=1, termination=0.0, fine_keep=0.0),
        "early termination only (fp32)": InferenceConfig(precision="fp32", fine_keep=0.0),
        "fine samples near coarse weight only (fp32)": InferenceConfig(precision="fp32", coarse_stages=1,
                                                                       termination=0.0),
        "both skips (fp32)": InferenceConfig(precision="fp32"),
        "default (both skips + bf16 where fast)": InferenceConfig(),
        "default, thresholds 1e-3": InferenceConfig(termination=1e-3, fine_keep=1e-3),
        "default + torch.compile": InferenceConfig(compile=True),
    }


def points_per_target(model, dataset, cfg) -> float:
    """Implicit-function evaluations for the dataset's first target (exact: every coarse and fine sample)."""
    from viewseg.eval.evaluate import source_poses
    from viewseg.model import render_image

    s = dataset.sample(0, epoch=0, include_full_target=True)
    out = render_image(model, s.src_rgb, s.src_K, source_poses(s, None), s.tgt_K, s.tgt_c2w, dataset.height,
                       dataset.width, inference=cfg)
    if out.points_evaluated is not None:
        return out.points_evaluated
    m = model.cfg
    return dataset.height * dataset.width * (2 * m.n_coarse + m.n_fine if m.n_fine else m.n_coarse)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", help="ViewSeg checkpoint file or training run folder")
    ap.add_argument("dataset", help="dataset folder (viewseg-render)")
    ap.add_argument("--scenes", nargs="+", default=None, help="scenes of the dataset (default all)")
    ap.add_argument("--pairs", type=int, default=6, help="first N pairs")
    ap.add_argument("--size", default="128x96", help="target size WxH")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved timing rounds (fastest kept)")
    ap.add_argument("--variants", nargs="+", type=int, default=None, metavar="I",
                    help="only these rows (0-based indices of the variant list; 0, the exact path, always runs)")
    args = ap.parse_args()
    from viewseg.eval.evaluate import eval_dataset, evaluate, load_model
    from viewseg.model import prepare_device

    device = prepare_device("cpu" if not torch.cuda.is_available() else "cuda")
    model, run_cfg = load_model(args.checkpoint, device)
    w, h = (int(x) for x in args.size.split("x"))
    ds = eval_dataset(args.dataset, run_cfg, args.scenes, None, (w, h), args.pairs)
    print(f"# inference_bench: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), torch "
          f"{torch.__version__}, {torch.get_num_threads()} threads, {device}; {args.checkpoint}, {len(ds)} pairs at "
          f"{w}x{h}, model {model.cfg.n_coarse}+{model.cfg.n_fine} samples\n")
    cfgs = variants()
    if args.variants:
        keep = {0, *args.variants}
        cfgs = {name: cfg for i, (name, cfg) in enumerate(cfgs.items()) if i in keep}
    best: dict[str, float] = {}
    first: dict[str, float] = {}
    metrics = {}
    for _ in range(args.rounds):
        for name, cfg in cfgs.items():
            model.inference = cfg
            t0 = time.perf_counter()
            res = evaluate(model, ds, progress=False)
            dt = (time.perf_counter() - t0) / len(ds)
            best[name] = min(best.get(name, float("inf")), dt)
            first.setdefault(name, dt * len(ds))
            metrics[name] = res
    ref = metrics[next(iter(cfgs))]
    exact_points = points_per_target(model, ds, next(iter(cfgs.values())))
    print("| variant | s/target | speed-up | points/target | mIoU | d mIoU | depth L1 (m) | d L1 (cm) |")
    print("|---|---|---|---|---|---|---|---|")
    t_ref = best[next(iter(cfgs))]
    for name, cfg in cfgs.items():
        res = metrics[name]
        pts = points_per_target(model, ds, cfg)
        print(f"| {name} | {best[name]:.2f} | {t_ref / best[name]:.1f}x | {pts / 1e6:.2f} M "
              f"({100 * pts / exact_points:.0f}%) | {res.semantic.miou:.2f} "
              f"| {res.semantic.miou - ref.semantic.miou:+.2f} "
              f"| {res.depth.l1:.3f} | {100 * (res.depth.l1 - ref.depth.l1):+.1f} |")
    print(f"\nfirst round, all {len(ds)} targets (includes torch.compile's compilation): "
          + ", ".join(f"{n}: {t:.1f} s" for n, t in first.items() if cfgs[n].compile))


if __name__ == "__main__":
    main()
