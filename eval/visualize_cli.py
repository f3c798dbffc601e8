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
from dataclasses import dataclass, field
from pathlib import Path

from viewseg.core.config import ConfigError
from viewseg.eval.options import EvalOptions, add_eval_arguments, add_eval_set_arguments, eval_options

_FMT = argparse.ArgumentDefaultsHelpFormatter


@dataclass
class FigureOptions(EvalOptions):
    """The options of viewseg-figures: the evaluation options it uses, and the drawing's."""

    max: int | None = field(default=None, metadata={"metavar": "N"})
    """Draw only the first N predictions; None = all."""
    scale: int = 4
    """Integer upscaling of every panel (nearest neighbour)."""

    LIMITS = {**EvalOptions.LIMITS, "max": (lambda v: v >= 0, "an integer >= 0"),
              "scale": (lambda v: v >= 1, "an integer >= 1")}


@dataclass
class VideoOptions(EvalOptions):
    """The options of viewseg-video: the evaluation options it uses, and the animation's."""

    frames: int = 12
    """Number of frames (evenly spaced pair targets)."""
    fps: float = 4.0
    """Frames per second."""
    scale: int | None = None
    """Panel upscaling; None = panels at least 256 px wide."""

    LIMITS = {**EvalOptions.LIMITS, "frames": (lambda v: v >= 1, "an integer >= 1"),
              "fps": (lambda v: v > 0, "a number > 0"), "scale": (lambda v: v >= 1, "an integer >= 1")}


@dataclass
class PointCloudOptions(EvalOptions):
    """The options of viewseg-pointcloud: the evaluation options it uses, and the point cloud's."""

    pair: int = field(default=0, metadata={"metavar": "I"})
    """Index of the pair among the scene's pairs."""
    grid: int = 48
    """Grid points along the longest side of the box."""
    keep_fraction: float = 0.05
    """Keep the densest fraction of the in-view grid points."""
    threshold: float | None = None
    """Keep points with density sigma above this (1/m) instead of --keep-fraction."""
    max_depth: float | None = None
    """Depth limit of the source frusta in metres; None = the 95th percentile of the model's own predicted
    source-view depth."""
    chunk: int = 16384
    """Points per query of the implicit function."""

    LIMITS = {**EvalOptions.LIMITS, "grid": (lambda v: v >= 2, "an integer >= 2"),
              "keep_fraction": (lambda v: 0.0 < v <= 1.0, "a number in (0, 1]"),
              "chunk": (lambda v: v >= 1, "an integer >= 1")}


#: The evaluation options of the two commands that run a model, after their own.
_MODEL_FIELDS = ("width", "height", "label_set", "inference", "device", "no_progress")


def _model_args(p: argparse.ArgumentParser, options: type) -> None:
    p.add_argument("checkpoint", help="checkpoint file or training run folder (uses checkpoints/last.ckpt)")
    add_eval_arguments(p, "dataset", options=options)
    p.add_argument("--scene", required=True, help="scene folder name in the dataset")


def build_figures_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-figures", formatter_class=_FMT,
        description="Draw the paper's qualitative figure for each prediction saved by viewseg-eval "
                    "--save-predictions: the source views | target RGB, true semantics, true depth | predicted RGB, "
                    "semantics, depth, with a log-scale depth legend (0.1-20 m) and a class legend. Writes "
                    "OUT/<scene>_<target>.png.")
    p.add_argument("predictions", type=Path, help="folder written by viewseg-eval --save-predictions")
    add_eval_arguments(p, "dataset", options=FigureOptions)  # the one the predictions were made on
    p.add_argument("--out", type=Path, required=True, help="folder of the figures")
    add_eval_arguments(p, "max", "scale", "no_progress", options=FigureOptions)
    add_eval_set_arguments(p, "scale=2", FigureOptions)
    return p


def build_video_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-video", formatter_class=_FMT,
        description="Render the targets of a scene's source-target pairs along its camera trajectory, each from its "
                    "own pair's source views, and write an animated GIF of true RGB | predicted RGB | predicted "
                    "semantics | predicted depth.")
    _model_args(p, VideoOptions)
    p.add_argument("--out", type=Path, required=True, help="the GIF to write")
    add_eval_arguments(p, *_MODEL_FIELDS, "frames", "fps", "scale", "camera_noise_deg", "noise_seed",
                       options=VideoOptions)
    add_eval_set_arguments(p, "fps=8", VideoOptions)
    return p


def build_pointcloud_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-pointcloud", formatter_class=_FMT,
        description="Query the learned semantic field of one pair's source views on a regular grid over the space "
                    "the sources see (their frusta up to a depth limit), keep the densest points and write them as "
                    "a binary PLY coloured by predicted class (x y z, red green blue, class, density).")
    _model_args(p, PointCloudOptions)
    p.add_argument("--out", type=Path, required=True, help="the PLY to write")
    add_eval_arguments(p, *_MODEL_FIELDS, "pair", "grid", "keep_fraction", "threshold", "max_depth", "chunk",
                       options=PointCloudOptions)
    add_eval_set_arguments(p, "grid=64", PointCloudOptions)
    return p


def _usage(prog: str, message: object, status: int = 2) -> int:
    """Print ``prog: message`` on stderr; the exit status (2: a usage error, 1: bad data)."""
    print(f"{prog}: {message}", file=sys.stderr)
    return status


def _size_problem(opts) -> str | None:
    """Why ``--width`` / ``--height`` cannot be encoded (sides must be multiples of 16), or None."""
    from viewseg.model.encoder import IMAGE_MULTIPLE

    for name in ("width", "height"):
        v = getattr(opts, name)
        if v is not None and (v < IMAGE_MULTIPLE or v % IMAGE_MULTIPLE):
            return f"--{name} {v}: must be a positive multiple of {IMAGE_MULTIPLE} (the encoder's stride)"
    return None


def _options(args, options: type):
    """The checked options of the command line; ConfigError naming the option otherwise."""
    opts = eval_options(args, options)
    if problem := _size_problem(opts):
        raise ConfigError(problem)
    return opts


def _load(checkpoint: str, scene: str, opts):
    """(model, dataset of ``scene``); raises CheckpointError or DatasetFolderError naming the path."""
    from viewseg.eval.evaluate import eval_dataset, load_model
    from viewseg.model import prepare_device
    from viewseg.model.checkpoint import resolve_checkpoint

    device = prepare_device(opts.device)
    model, run_cfg = load_model(resolve_checkpoint(checkpoint), device, inference=opts.inference)
    size = None
    if opts.width or opts.height:  # one of them given: the other stays the run's
        size = (opts.width or run_cfg["data"]["width"], opts.height or run_cfg["data"]["height"])
    return model, eval_dataset(opts.dataset, run_cfg, [scene], opts.label_set, size)


def figures_main(argv: list[str] | None = None) -> int:
    args = build_figures_parser().parse_args(argv)
    from viewseg.eval.figures import PredictionsFolderError, write_figures
    from viewseg.data.images import ImageFileError
    from viewseg.data.layout import DatasetFolderError

    prog = "viewseg-figures"
    try:
        opts = _options(args, FigureOptions)
    except ConfigError as e:
        return _usage(prog, e)
    try:
        paths = write_figures(args.predictions, opts.dataset, args.out, opts.max, opts.scale,
                              progress=not opts.no_progress)
    except (PredictionsFolderError, DatasetFolderError, ImageFileError) as e:
        return _usage(prog, e, 1)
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
    try:
        opts = _options(args, VideoOptions)
    except ConfigError as e:
        return _usage(prog, e)
    noise = CameraNoise(opts.camera_noise_deg, 0.0, opts.noise_seed)
    try:
        model, ds = _load(args.checkpoint, args.scene, opts)
        result = trajectory_video(model, ds, args.scene, args.out, opts.frames, opts.fps, noise,
                                  progress=not opts.no_progress, scale=opts.scale)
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
    try:
        opts = _options(args, PointCloudOptions)
    except ConfigError as e:
        return _usage(prog, e)
    try:
        model, ds = _load(args.checkpoint, args.scene, opts)
        if opts.max_depth is not None and not opts.max_depth > model.cfg.near:
            return _usage(prog, f"--max-depth must exceed the model's near plane {model.cfg.near} m")
        items = [i for i, (si, _, _) in enumerate(ds.items) if ds.scenes[si].name == args.scene]
        if not 0 <= opts.pair < len(items):
            return _usage(prog, f"--pair {opts.pair}: scene {args.scene!r} has {len(items)} pairs "
                                f"(0..{len(items) - 1})")
        sample = ds.sample(items[opts.pair], epoch=0, include_full_target=False)
        cloud = semantic_point_cloud(model, sample, ds.label_set, opts.grid, opts.keep_fraction, opts.threshold,
                                     opts.max_depth, opts.chunk, progress=not opts.no_progress)
        path = write_point_cloud_ply(args.out, cloud)
    except (CheckpointError, DatasetFolderError, ImageFileError) as e:
        return _usage(prog, e, 1)
    print(f"wrote {path}: {len(cloud.points)} of {cloud.num_in_view} in-view grid points (spacing "
          f"{cloud.spacing:.3f} m, depth limit {cloud.max_depth:.2f} m), target {sample.target}, sources "
          f"{list(sample.sources)}")
    return 0
