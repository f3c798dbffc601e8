"""``viewseg-baselines``: CloudSeg-style baselines and the target-view oracle on a dataset (see :mod:`.baselines`)."""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from viewseg.eval.baselines import VARIANTS
from viewseg.eval.options import EvalOptions, add_eval_arguments, add_eval_set_arguments

#: The fields of :class:`BaselineOptions` that viewseg-baselines has as options, in --help order.
FIELDS = ("variants", "splat_radius", "dataset", "scenes", "max_pairs", "width", "height", "camera_noise_deg",
          "noise_seed", "device", "no_progress")


@dataclass
class BaselineOptions(EvalOptions):
    """The evaluation options, and which baselines."""

    variants: list[str] = field(default_factory=lambda: list(VARIANTS), metadata={"choices": tuple(VARIANTS)})
    """Which baselines."""
    splat_radius: int = 1
    """CloudSeg: each lifted point covers a (2r+1) x (2r+1) square of target pixels."""

    LIMITS = {**EvalOptions.LIMITS, "splat_radius": (lambda v: v >= 0, "an integer >= 0")}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-baselines",
        description="Evaluate the baselines on the source-target pairs of a dataset, with the metrics of "
                    "viewseg-eval: " + "; ".join(f"{k}: {v[2]}" for k, v in VARIANTS.items()) + ". Writes "
                    "OUT/<variant>/metrics.json and metrics.md per variant and OUT/baselines.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog="example:\n  viewseg-baselines runs/seg2d out/dataset --scenes synth_005 --out results/baselines",
    )
    p.add_argument("seg2d", help="2D-network checkpoint or run folder written by viewseg-train-2d")
    p.add_argument("--out", type=Path, default=Path("baselines"), help="report folder")
    add_eval_arguments(p, *FIELDS, options=BaselineOptions)
    add_eval_set_arguments(p, "splat_radius=2", BaselineOptions)
    return p


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 on success, 2 for a usage error (bad option values, an unusable --out), 1 for bad data (the
    2D-network checkpoint, the dataset's files, a checkpoint that does not fit the dataset); one-line errors."""
    args = build_parser().parse_args(argv)
    from viewseg.eval.baselines import evaluate_baselines, write_baselines
    from viewseg.eval.evaluate import eval_dataset
    from viewseg.eval.metrics import markdown_table
    from viewseg.eval.options import eval_options
    from viewseg.model import resolve_device
    from viewseg.core.config import ConfigError
    from viewseg.core.io import atomic_write, output_folder_problem
    from viewseg.core.lock import FolderLockedError, hold_folder
    from viewseg.model.checkpoint import load_checkpoint
    from viewseg.trajectories.noise import CameraNoise

    try:
        opts = eval_options(args, BaselineOptions)
        if problem := output_folder_problem(args.out):
            raise ConfigError(f"--out {args.out}: {problem}")
    except ConfigError as e:
        print(f"viewseg-baselines: {e}", file=sys.stderr)
        return 2
    with ExitStack() as lock:
        try:
            lock.enter_context(hold_folder(args.out, "report folder"))  # one writer per report folder
        except FolderLockedError as e:
            print(f"viewseg-baselines: {e}", file=sys.stderr)
            return 2
        try:
            run_cfg = load_checkpoint(args.seg2d).config
            d = run_cfg["data"]
            size = (opts.width or d["width"], opts.height or d["height"])
            ds = eval_dataset(opts.dataset, run_cfg, opts.scenes, None, size, opts.max_pairs)
            noise = CameraNoise(opts.camera_noise_deg, 0.0, opts.noise_seed)
            results = evaluate_baselines(args.seg2d, ds, opts.variants, noise, opts.splat_radius,
                                         resolve_device(opts.device), progress=not opts.no_progress)
        except ValueError as e:  # CheckpointError, DatasetFolderError, ImageFileError, a checkpoint unfit for the data
            print(f"viewseg-baselines: {e}", file=sys.stderr)
            return 1
        write_baselines(results, args.out, extra={"seg2d": str(Path(args.seg2d).resolve()),
                                                  "splat_radius": opts.splat_radius})
        table = markdown_table({k: (r.semantic, r.depth) for k, r in results.items()}, compact=True)
        n = next(iter(results.values())).num_pairs
        with atomic_write(args.out / "baselines.md") as f:
            f.write((f"# Baselines: {n} pairs of {opts.dataset}, camera noise {opts.camera_noise_deg:g} deg\n\n"
                     + table).encode())
    print(table)
    print(f"wrote {args.out}/<variant>/metrics.json and {args.out / 'baselines.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
