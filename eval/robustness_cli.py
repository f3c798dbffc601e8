"""``viewseg-robustness``: every checkpoint at every source-camera noise level (see :mod:`.robustness`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from viewseg.eval.options import add_eval_arguments


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-robustness",
        description="Noisy-camera robustness study: evaluate each checkpoint on the dataset's pairs with the source "
                    "cameras perturbed by U[-a, a] deg about each camera axis, for every level a (the same noise "
                    "draws for every model). Writes robustness.md, robustness.csv, robustness.json and "
                    "robustness.png (mIoU and depth L1 against a, one line per model). Finished evaluations are "
                    "kept under OUT/runs/ and reused when the study is run again with the same settings.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog="example:\n  viewseg-robustness clean=runs/finetune noisy=runs/finetune_noise --dataset out/dataset "
               "--scenes synth_005 --noise 0,2.5,5,7.5,10 --out results/robustness",
    )
    p.add_argument("checkpoints", nargs="+", metavar="CKPT",
                   help="checkpoint files or training run folders; NAME=PATH names a model (default: the run "
                        "folder's name)")
    p.add_argument("--noise", default="0,2.5,5,7.5,10",
                   help="comma-separated rotation noise levels a in degrees (per camera axis)")
    p.add_argument("--out", type=Path, default=Path("robustness"), help="study folder")
    add_eval_arguments(p, "dataset", "camera_noise_translation", "noise_seed", "scenes", "max_pairs", "width",
                       "height", "label_set", "inference", "device", "no_progress",
                       rename={"dataset": "--dataset", "camera_noise_translation": "--noise-translation"},
                       required=["--dataset"])
    return p


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 on success, 2 for a usage error (bad option values, an unusable --out), 1 for bad data (a
    checkpoint, the dataset's files); one-line errors ``viewseg-robustness: <message>`` on stderr."""
    args = build_parser().parse_args(argv)
    from viewseg.eval.robustness import parse_levels, parse_models, pivot_table, run_study
    from viewseg.core.config import ConfigError
    from viewseg.core.io import FileFormatError, output_folder_problem
    from viewseg.eval.options import check_eval_arguments
    from viewseg.model import prepare_device
    from viewseg.model.checkpoint import CheckpointError
    from viewseg.data.layout import DatasetFolderError

    try:
        levels = parse_levels(args.noise)
        models = parse_models(args.checkpoints)
        check_eval_arguments(args, rename={"camera_noise_translation": "--noise-translation"})
        if (args.width is None) != (args.height is None):
            raise ConfigError("give both --width and --height, or neither")
        if problem := output_folder_problem(args.out):
            raise ConfigError(f"--out {args.out}: {problem}")
    except ValueError as e:  # ConfigError too
        print(f"viewseg-robustness: {e}", file=sys.stderr)
        return 2
    size = (args.width, args.height) if args.width else None
    device = prepare_device(args.device)
    try:
        result = run_study(models, args.dataset, levels, args.out, args.scenes, args.max_pairs, size, args.label_set,
                           args.noise_seed, args.noise_translation, device, args.inference,
                           progress=not args.no_progress)
    except (CheckpointError, DatasetFolderError, FileFormatError) as e:
        print(f"viewseg-robustness: {e}", file=sys.stderr)
        return 1
    print(pivot_table(result, "miou"))
    print(f"wrote {args.out / 'robustness.md'}, robustness.csv, robustness.json and robustness.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
