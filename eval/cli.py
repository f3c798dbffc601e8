"""``viewseg-eval``: semantic and depth metrics of a checkpoint on a rendered dataset."""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path

from viewseg.eval.options import add_eval_arguments, add_eval_set_arguments


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-eval",
        description="Evaluate a ViewSeg checkpoint on the source-target pairs of a dataset written by "
                    "viewseg-render: each target view is predicted from its source views only. Writes "
                    "metrics.json and metrics.md (the paper's column order, per-class IoU).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("checkpoint", help="checkpoint file or training run folder (uses checkpoints/last.ckpt)")
    p.add_argument("--out", type=Path, default=None,
                   help="report folder (default: <run folder>/eval/<dataset name>[-noiseA])")
    p.add_argument("--save-predictions", type=Path, default=None, metavar="DIR",
                   help="also write each target's predicted class ids (uint8 PNG) and depth (uint16 mm PNG)")
    add_eval_arguments(p, "dataset", "scenes", "max_pairs", "width", "height", "label_set", "camera_noise_deg",
                       "camera_noise_translation", "noise_seed", "inference", "method", "device", "no_progress")
    add_eval_set_arguments(p, "inference=exact")
    return p


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 on success, 2 for a usage error (bad option values, an unusable --out / --save-predictions,
    an unknown --method), 1 for bad data (the checkpoint, the dataset's images or JSON documents); errors are one
    line ``viewseg-eval: <message>`` on stderr naming the file and the problem."""
    args = build_parser().parse_args(argv)
    from viewseg.core.config import ConfigError
    from viewseg.core.io import FileFormatError, output_folder_problem
    from viewseg.core.lock import FolderLockedError, hold_folder
    from viewseg.data.layout import DatasetFolderError
    from viewseg.eval.evaluate import eval_dataset, evaluate, load_model, write_report
    from viewseg.eval.metrics import markdown_table
    from viewseg.eval.options import eval_options
    from viewseg.model import prepare_device
    from viewseg.model.checkpoint import CheckpointError, resolve_checkpoint
    from viewseg.model.registry import UnknownMethodError
    from viewseg.trajectories.noise import CameraNoise

    def fail(e: Exception, status: int) -> int:
        print(f"viewseg-eval: {e}", file=sys.stderr)
        return status

    try:
        opts = eval_options(args)
        for flag, folder in (("--out", args.out), ("--save-predictions", args.save_predictions)):
            if folder is not None and (problem := output_folder_problem(folder)):
                raise ConfigError(f"{flag} {folder}: {problem}")
    except ConfigError as e:
        return fail(e, 2)
    device = prepare_device(opts.device)  # on CPU: about 40% faster model evaluation (viewseg.model.runtime)
    try:
        ckpt_path = resolve_checkpoint(args.checkpoint)
        model, run_cfg = load_model(ckpt_path, device, opts.method, inference=opts.inference)
        size = None
        if opts.width or opts.height:
            size = (opts.width or run_cfg["data"]["width"], opts.height or run_cfg["data"]["height"])
        ds = eval_dataset(opts.dataset, run_cfg, opts.scenes, opts.label_set, size, opts.max_pairs)
    except UnknownMethodError as e:
        return fail(e, 2)
    except (CheckpointError, DatasetFolderError, FileFormatError) as e:
        return fail(e, 1)
    run_dir = ckpt_path.parent.parent if ckpt_path.parent.name == "checkpoints" else ckpt_path.parent
    suffix = f"-noise{opts.camera_noise_deg:g}" if opts.camera_noise_deg else ""
    out = args.out or run_dir / "eval" / f"{Path(opts.dataset).resolve().name}{suffix}"
    if problem := output_folder_problem(out):
        return fail(f"{out}: cannot hold the report: {problem}", 2)
    noise = CameraNoise(opts.camera_noise_deg, opts.camera_noise_translation, opts.noise_seed)
    with ExitStack() as locks:  # one writer per report folder (and predictions folder)
        try:
            for folder in (out, args.save_predictions):
                if folder is not None:
                    locks.enter_context(hold_folder(folder, "evaluation output folder"))
        except FolderLockedError as e:
            return fail(e, 2)
        try:
            result = evaluate(model, ds, noise, args.save_predictions, progress=not opts.no_progress)
        except (DatasetFolderError, FileFormatError) as e:  # a bad image of a pair: no report is written
            return fail(e, 1)
        js, md = write_report(result, out, run_dir.name, {"method": opts.method or run_cfg.get("method"),
                                                          "inference": opts.inference})
    print(markdown_table({run_dir.name: (result.semantic, result.depth)}))
    print(f"wrote {js} and {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
