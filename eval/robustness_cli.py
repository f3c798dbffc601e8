"""``viewseg-robustness``: every checkpoint at every source-camera noise level (see :mod:`.robustness`)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

from viewseg.eval.options import EvalOptions, add_eval_arguments, add_eval_set_arguments

#: The fields of :class:`StudyOptions` that viewseg-robustness has as options, in --help order.
FIELDS = ("dataset", "noise", "camera_noise_translation", "noise_seed", "scenes", "max_pairs", "width", "height",
          "label_set", "inference", "device", "no_progress")
RENAME = {"dataset": "--dataset", "camera_noise_translation": "--noise-translation"}


@dataclass
class StudyOptions(EvalOptions):
    """The evaluation options, and the noise levels of the study."""

    noise: str = field(default="0,2.5,5,7.5,10", metadata={"metavar": "A,B,..."})
    """Comma-separated rotation noise levels a in degrees (per camera axis)."""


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
    p.add_argument("--out", type=Path, default=Path("robustness"), help="study folder")
    add_eval_arguments(p, *FIELDS, rename=RENAME, required=["--dataset"], options=StudyOptions)
    add_eval_set_arguments(p, "noise=0,5,10", StudyOptions)
    return p


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 on success, 2 for a usage error (bad option values, an unusable --out), 1 for bad data (a
    checkpoint, the dataset's files); one-line errors ``viewseg-robustness: <message>`` on stderr."""
    args = build_parser().parse_args(argv)
    from viewseg.eval.robustness import parse_levels, parse_models, pivot_table, run_study
    from viewseg.core.config import ConfigError
    from viewseg.core.io import FileFormatError, output_folder_problem
    from viewseg.core.lock import FolderLockedError, hold_folder
    from viewseg.eval.options import eval_options
    from viewseg.model import prepare_device
    from viewseg.model.checkpoint import CheckpointError
    from viewseg.data.layout import DatasetFolderError

    try:
        opts = eval_options(args, StudyOptions)
        try:
            levels = parse_levels(opts.noise)
        except ValueError as e:
            raise ConfigError(f"--noise {opts.noise}: {e}") from None
        models = parse_models(args.checkpoints)
        if (opts.width is None) != (opts.height is None):
            raise ConfigError("give both --width and --height, or neither")
        if problem := output_folder_problem(args.out):
            raise ConfigError(f"--out {args.out}: {problem}")
    except ValueError as e:  # ConfigError too
        print(f"viewseg-robustness: {e}", file=sys.stderr)
        return 2
    size = (opts.width, opts.height) if opts.width else None
    device = prepare_device(opts.device)
    try:
        with hold_folder(args.out, "study folder"):  # one writer per study folder
            result = run_study(models, opts.dataset, levels, args.out, opts.scenes, opts.max_pairs, size,
                               opts.label_set, opts.noise_seed, opts.camera_noise_translation, device, opts.inference,
                               progress=not opts.no_progress)
    except FolderLockedError as e:
        print(f"viewseg-robustness: {e}", file=sys.stderr)
        return 2
    except (CheckpointError, DatasetFolderError, FileFormatError) as e:
        print(f"viewseg-robustness: {e}", file=sys.stderr)
        return 1
    print(pivot_table(result, "miou"))
    print(f"wrote {args.out / 'robustness.md'}, robustness.csv, robustness.json and robustness.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
