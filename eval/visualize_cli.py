"""``viewseg-figures``, ``viewseg-video``, ``viewseg-pointcloud``: pictures of a checkpoint's predictions.

- ``viewseg-figures PREDICTIONS_DIR DATASET --out DIR``: the paper's figure layout per saved prediction
  (:mod:`.figures`).
- ``viewseg-video CKPT DATASET --scene NAME --out FILE.gif``: predictions along a scene's trajectory (:mod:`.video`).
- ``viewseg-pointcloud CKPT DATASET --scene NAME --out FILE.ply``: a semantic point cloud of the learned field of one
  pair's source views (:mod:`.pointcloud`).

Errors print one line ``<prog>: <message>`` on stderr: exit status 2 for bad option values, 1 for bad data (a
missing or unreadable checkpoint, dataset, scene, image or predictions folder; the message names the path).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from viewseg.eval.options import add_eval_arguments

_FMT = argparse.ArgumentDefaultsHelpFormatter


def _model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("checkpoint", help="checkpoint file or training run folder (uses checkpoints/last.ckpt)")
    add_eval_arguments(p, "dataset")
    p.add_argument("--scene", required=True, help="scene folder name in the dataset")
    add_eval_arguments(p, "width", "height", "label_set", "inference", "device", "no_progress")


def build_figures_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-figures", formatter_class=_FMT,
        description="Draw the paper's qualitative figure for each prediction saved by viewseg-eval "
                    "--save-predictions: the source views | target RGB, true semantics, true depth | predicted RGB, "
                    "semantics, depth, with a log-scale depth legend (0.1-20 m) and a class legend. Writes "
                    "OUT/<scene>_<target>.png.")
    p.add_argument("predictions", type=Path, help="folder written by viewseg-eval --save-predictions")
    add_eval_arguments(p, "dataset")  # the one the predictions were made on (true views and sources)
    p.add_argument("--out", type=Path, required=True, help="folder of the figures")
    p.add_argument("--max", type=int, default=None, metavar="N", help="draw only the first N predictions; None = all")
    p.add_argument("--scale", type=int, default=4, help="integer upscaling of every panel (nearest neighbour)")
    add_eval_arguments(p, "no_progress")
    return p


def build_video_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-video", formatter_class=_FMT,
        description="Render the targets of a scene's source-target pairs along its camera trajectory, each from its "
                    "own pair's source views, and write an animated GIF of true RGB | predicted RGB | predicted "
                    "semantics | predicted depth.")
    _model_args(p)
    p.add_argument("--out", type=Path, required=True, help="the GIF to write")
    p.add_argument("--frames", type=int, default=12, help="number of frames (evenly spaced pair targets)")
    p.add_argument("--fps", type=float, default=4.0, help="frames per second")
    p.add_argument("--scale", type=int, default=None, help="panel upscaling; None = panels at least 256 px wide")
    add_eval_arguments(p, "camera_noise_deg", "noise_seed")
    return p


def build_pointcloud_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-pointcloud", formatter_class=_FMT,
        description="Query the learned semantic field of one pair's source views on a regular grid over the space "
                    "the sources see (their frusta up to a depth limit), keep the densest points and write them as "
                    "a binary PLY coloured by predicted class (x y z, red green blue, class, density).")
    _model_args(p)
    p.add_argument("--pair", type=int, default=0, metavar="I", help="index of the pair among the scene's pairs")
    p.add_argument("--out", type=Path, required=True, help="the PLY to write")
    p.add_argument("--grid", type=int, default=48, help="grid points along the longest side of the box")
    p.add_argument("--keep-fraction", type=float, default=0.05,
                   help="keep the densest fraction of the in-view grid points")
    p.add_argument("--threshold", type=float, default=None,
                   help="keep points with density sigma above this (1/m) instead of --keep-fraction")
    p.add_argument("--max-depth", type=float, default=None,
                   help="depth limit of the source frusta in metres; None = the 95th percentile of the model's own "
                        "predicted source-view depth")
    p.add_argument("--chunk", type=int, default=16384, help="points per query of the implicit function")
    return p


def _usage(prog: str, message: object, status: int = 2) -> int:
    """Print ``prog: message`` on stderr; the exit status (2: a usage error, 1: bad data)."""
    print(f"{prog}: {message}", file=sys.stderr)
    return status


def _size_problem(args) -> str | None:
    """Why ``--width`` / ``--height`` cannot be encoded (sides must be multiples of 16), or None."""
    from viewseg.model.encoder import IMAGE_MULTIPLE

    for name in ("width", "height"):
        v = getattr(args, name)
        if v is not None and (v < IMAGE_MULTIPLE or v % IMAGE_MULTIPLE):
            return f"--{name} {v}: must be a positive multiple of {IMAGE_MULTIPLE} (the encoder's stride)"
    return None


def _load(args):
    """(model, dataset of ``args.scene``); raises CheckpointError or DatasetFolderError naming the path."""
    from viewseg.eval.evaluate import eval_dataset, load_model
    from viewseg.model import prepare_device
    from viewseg.model.checkpoint import resolve_checkpoint

    device = prepare_device(args.device)
    model, run_cfg = load_model(resolve_checkpoint(args.checkpoint), device, inference=args.inference)
    size = None
    if args.width or args.height:  # one of them given: the other stays the run's
        size = (args.width or run_cfg["data"]["width"], args.height or run_cfg["data"]["height"])
    return model, eval_dataset(args.dataset, run_cfg, [args.scene], args.label_set, size)


def figures_main(argv: list[str] | None = None) -> int:
    args = build_figures_parser().parse_args(argv)
    from viewseg.eval.figures import PredictionsFolderError, write_figures
    from viewseg.data.images import ImageFileError
    from viewseg.data.layout import DatasetFolderError

    if args.scale < 1 or (args.max is not None and args.max < 0):
        return _usage("viewseg-figures", "--scale must be >= 1 and --max >= 0")
    try:
        paths = write_figures(args.predictions, args.dataset, args.out, args.max, args.scale,
                              progress=not args.no_progress)
    except (PredictionsFolderError, DatasetFolderError, ImageFileError) as e:
        return _usage("viewseg-figures", e, 1)
    print(f"wrote {len(paths)} figures to {args.out}")
    return 0


def video_main(argv: list[str] | None = None) -> int:
    args = build_video_parser().parse_args(argv)
    from viewseg.eval.video import trajectory_video
    from viewseg.data.images import ImageFileError
    from viewseg.model.checkpoint import CheckpointError
    from viewseg.data.layout import DatasetFolderError
    from viewseg.trajectories.noise import CameraNoise

    prog = "viewseg-video"
    if problem := _size_problem(args):
        return _usage(prog, problem)
    if args.frames < 1 or args.fps <= 0 or (args.scale is not None and args.scale < 1):
        return _usage(prog, "--frames and --scale must be >= 1 and --fps > 0")
    if not 0.0 <= args.camera_noise_deg <= 180.0:
        return _usage(prog, f"--camera-noise-deg must be in [0, 180], got {args.camera_noise_deg}")
    if args.noise_seed < 0:
        return _usage(prog, f"--noise-seed must be >= 0, got {args.noise_seed}")
    noise = CameraNoise(args.camera_noise_deg, 0.0, args.noise_seed)
    try:
        model, ds = _load(args)
        result = trajectory_video(model, ds, args.scene, args.out, args.frames, args.fps, noise,
                                  progress=not args.no_progress, scale=args.scale)
    except (CheckpointError, DatasetFolderError, ImageFileError) as e:
        return _usage(prog, e, 1)
    print(f"wrote {result.path}: {result.frames} frames (views {result.targets})")
    return 0


def pointcloud_main(argv: list[str] | None = None) -> int:
    args = build_pointcloud_parser().parse_args(argv)
    from viewseg.eval.pointcloud import semantic_point_cloud, write_point_cloud_ply
    from viewseg.data.images import ImageFileError
    from viewseg.model.checkpoint import CheckpointError
    from viewseg.data.layout import DatasetFolderError

    prog = "viewseg-pointcloud"
    if problem := _size_problem(args):
        return _usage(prog, problem)
    if args.grid < 2 or args.chunk < 1:
        return _usage(prog, "--grid must be >= 2 and --chunk >= 1")
    if args.threshold is None and not 0.0 < args.keep_fraction <= 1.0:
        return _usage(prog, f"--keep-fraction must be in (0, 1], got {args.keep_fraction}")
    try:
        model, ds = _load(args)
        if args.max_depth is not None and not args.max_depth > model.cfg.near:
            return _usage(prog, f"--max-depth must exceed the model's near plane {model.cfg.near} m")
        items = [i for i, (si, _, _) in enumerate(ds.items) if ds.scenes[si].name == args.scene]
        if not 0 <= args.pair < len(items):
            return _usage(prog, f"--pair {args.pair}: scene {args.scene!r} has {len(items)} pairs "
                                f"(0..{len(items) - 1})")
        sample = ds.sample(items[args.pair], epoch=0, include_full_target=False)
        cloud = semantic_point_cloud(model, sample, ds.label_set, args.grid, args.keep_fraction, args.threshold,
                                     args.max_depth, args.chunk, progress=not args.no_progress)
        path = write_point_cloud_ply(args.out, cloud)
    except (CheckpointError, DatasetFolderError, ImageFileError) as e:
        return _usage(prog, e, 1)
    print(f"wrote {path}: {len(cloud.points)} of {cloud.num_in_view} in-view grid points (spacing "
          f"{cloud.spacing:.3f} m, depth limit {cloud.max_depth:.2f} m), target {sample.target}, sources "
          f"{list(sample.sources)}")
    return 0
