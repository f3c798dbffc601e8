"""``viewseg-train-2d``: train the baselines' 2D segmentation + depth network (see :mod:`viewseg.train.seg2d`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    from viewseg.model.seg2d import Seg2DConfig
    from viewseg.train.seg2d import Seg2DTrainConfig

    d, m = Seg2DTrainConfig(), Seg2DConfig()
    p = argparse.ArgumentParser(
        prog="viewseg-train-2d",
        description="Train the 2D network of the baselines (the ViewSeg encoder, DeepLabv3+, with a classifier and "
                    "a metric depth head) on every rendered view of the training scenes. viewseg-baselines uses it "
                    "for the CloudSeg-style baseline (source views lifted to 3D) and the target-view oracle.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog="example:\n  viewseg-train-2d --data out/dataset --scenes synth_000 synth_001 --out runs/seg2d",
    )
    p.add_argument("--data", type=Path, required=True, help="dataset folder written by viewseg-render")
    p.add_argument("--scenes", nargs="+", default=None, metavar="NAME", help="training scenes (default: all)")
    p.add_argument("--out", type=Path, required=True, help="run folder (config.yaml, checkpoints/, metrics.jsonl)")
    p.add_argument("--backbone", default=m.backbone, choices=["resnet18", "resnet34", "resnet50"],
                   help="DeepLabv3+ encoder")
    p.add_argument("--encoder-weights", default=None,
                   help="backbone initialisation: none (random), 'imagenet' (download) or a local state-dict file")
    p.add_argument("--label-set", default=d.label_set, help="label set of the targets (replica, nyu40, nyu37, nyu13)")
    p.add_argument("--width", type=int, default=d.width, help="training width (multiple of 16)")
    p.add_argument("--height", type=int, default=d.height, help="training height (multiple of 16)")
    p.add_argument("--steps", type=int, default=d.steps, help="optimiser steps")
    p.add_argument("--batch-size", type=int, default=d.batch_size, help="views per step (>= 2)")
    p.add_argument("--lr", type=float, default=d.lr, help="Adam learning rate")
    p.add_argument("--depth-weight", type=float, default=d.depth_weight, help="weight of the depth L1 term")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the initialisation and the view order")
    p.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every, help="checkpoint every N steps")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from checkpoints/last.ckpt")
    p.add_argument("--device", default="auto", help="cpu, cuda, cuda:1 ... or auto")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = torch's default)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import torch

    from viewseg.labelmaps import get_label_set
    from viewseg.model import resolve_device
    from viewseg.model.seg2d import Seg2DConfig
    from viewseg.train.checkpoint import CheckpointError
    from viewseg.train.data import DatasetFolderError
    from viewseg.train.seg2d import Seg2DTrainConfig, train_seg2d

    if args.threads:
        torch.set_num_threads(args.threads)
    try:
        k = get_label_set(args.label_set).num_classes
        weights = None if args.encoder_weights in (None, "none") else args.encoder_weights
        cfg = Seg2DTrainConfig(model=Seg2DConfig(args.backbone, k, encoder_weights=weights), root=str(args.data),
                               scenes=args.scenes, label_set=args.label_set, width=args.width, height=args.height,
                               steps=args.steps, batch_size=args.batch_size, lr=args.lr,
                               depth_weight=args.depth_weight, seed=args.seed,
                               checkpoint_every=args.checkpoint_every, out_dir=str(args.out))
        last = train_seg2d(cfg, resume=args.resume, progress=not args.no_progress,
                           device=str(resolve_device(args.device)))
    except (ValueError, DatasetFolderError, CheckpointError) as e:
        print(f"viewseg-train-2d: {e}", file=sys.stderr)
        return 2
    print(f"viewseg-train-2d: wrote {last}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
