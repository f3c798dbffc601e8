"""``viewseg-train`` and ``viewseg-train-2d``: train a method on a dataset rendered by viewseg-render.

Both commands are one (:data:`COMMANDS`): ``viewseg-train-2d`` is ``viewseg-train --preset seg2d`` (the baselines'
2D network) with its own option names. See :mod:`viewseg.train.trainer`.

The only place of the training stage that reads configuration: preset -> (run folder's config.yaml when
resuming) -> ``--data`` / ``--out`` -> the options generated from config fields (``--scenes``, ``--steps``,
``--camera-noise-deg``: :data:`CONFIG_FLAGS`) -> ``--set KEY=VALUE`` overrides, in that order
(:mod:`viewseg.core.config`).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

import yaml

from viewseg.core.config import (ConfigError, add_config_arguments, add_set_arguments, apply_overrides,
                                 config_from_args, config_keys, config_to_yaml, describe_config)
from viewseg.core.retired import RetiredOptionError

from .config import PRESET_HELP, PRESETS, preset, run_config_from_yaml

CONFIG_FLAGS = {"--scenes": "data.scenes", "--steps": "optim.steps", "--camera-noise-deg": "data.camera_noise_deg",
                "--init-encoder-from": "init_encoder_from"}
"""The options of ``viewseg-train`` generated from config fields (every other key: ``--set``)."""

SEG2D_FLAGS = {"--scenes": "data.scenes", "--backbone": "model.backbone", "--encoder-weights": "model.encoder_weights",
               "--label-set": "data.label_set", "--width": "data.width", "--height": "data.height",
               "--steps": "optim.steps", "--batch-size": "optim.batch_size", "--lr": "optim.lr",
               "--depth-weight": "model.depth_weight", "--seed": "optim.seed",
               "--checkpoint-every": "optim.checkpoint_every", "--device": "device", "--threads": "cpu_threads"}
"""The options of ``viewseg-train-2d`` (its earlier option names), generated from the seg2d run config's fields."""

COMMANDS = {
    "viewseg-train": dict(
        preset="cpu-small", flags=CONFIG_FLAGS,
        description="Train a method on a dataset rendered by viewseg-render: ViewSeg (novel-view semantic "
                    "segmentation, the default presets) on source-target pairs, or the baselines' 2D network "
                    "(--preset seg2d) on single views. One run folder (--out) holds config.yaml, checkpoints/ "
                    "(last.ckpt, step_*.ckpt), logs/ (TensorBoard), metrics.jsonl and previews/. Multi-GPU / "
                    "multi-node: launch with torchrun (one process per GPU; DistributedDataParallel, only rank 0 "
                    "writes).",
        examples="  viewseg-train --data out/dataset --out runs/demo --preset cpu-small\n"
                 "  viewseg-train --data out/dataset --out runs/demo --resume --steps 4000\n"
                 "  viewseg-train --data out/replica --out runs/ft --preset paper --init-from runs/hypersim "
                 "--set data.label_set=nyu13 --set model.num_classes=14\n"
                 "  torchrun --nproc_per_node 8 -m viewseg.train.cli --data DIR --out RUN --preset paper"),
    "viewseg-train-2d": dict(
        preset="seg2d", flags=SEG2D_FLAGS,
        description="Train the 2D network of the baselines (the ViewSeg encoder, DeepLabv3+, with a classifier and "
                    "a metric depth head) on every rendered view of the training scenes: the same trainer as "
                    "viewseg-train --preset seg2d. viewseg-baselines uses it for the CloudSeg-style baseline "
                    "(source views lifted to 3D) and the target-view oracle. The class count follows --label-set.",
        examples="  viewseg-train-2d --data out/dataset --scenes synth_000 synth_001 --out runs/seg2d"),
}
"""The two training commands: default preset, generated options, help text."""


def build_parser(prog: str = "viewseg-train") -> argparse.ArgumentParser:
    cmd = COMMANDS[prog]
    width = max(map(len, PRESETS))
    presets = "\n".join(f"  {name:{width}s} {PRESET_HELP[name]}" for name in PRESETS)
    defaults = preset(cmd["preset"])
    p = argparse.ArgumentParser(
        prog=prog,
        description=textwrap.fill(cmd["description"], 100),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"presets:\n{presets}\n\nconfig keys for --set (--help-config explains each):\n"
               + textwrap.fill(", ".join(config_keys(type(defaults))), 100, initial_indent="  ",
                               subsequent_indent="  ")
               + "\n\nexamples:\n" + cmd["examples"],
    )
    p.add_argument("--data", type=Path, default=None,
                   help="dataset folder written by viewseg-render (one sub-folder per scene), or one scene folder, "
                        "or a dataset folder of the official ViewSeg release holding cameras_{split}.pt (split: "
                        "--set data.split=) or one such file (required unless --resume finds it in the run's "
                        "config.yaml)")
    p.add_argument("--out", type=Path, default=None,
                   help="run folder (required); created if missing; must not hold a run unless --resume is given")
    p.add_argument("--preset", default=cmd["preset"], choices=list(PRESETS),
                   help=f"starting configuration, which names the method (see the list below; default "
                        f"{cmd['preset']}); ignored with --resume when the run folder has a config.yaml")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from checkpoints/last.ckpt with its config.yaml: model, Adam, "
                        "step, data position and RNG states restored, so the result equals an uninterrupted run "
                        "(starts anew when there is no checkpoint yet)")
    p.add_argument("--init-from", type=Path, default=None, metavar="CKPT",
                   help="initialise the model weights from a checkpoint file or run folder (fine-tuning: step, "
                        "optimizer and RNG start fresh); a semantic head with another class count is "
                        "re-initialised, any other shape mismatch is an error")
    add_config_arguments(p, type(defaults), cmd["flags"], defaults=defaults)
    add_set_arguments(p, "optim.lr=1e-4 --set model.n_fine=0")  # --help-config: the chosen --preset's defaults
    p.add_argument("--print-config", action="store_true", help="print the resolved config as YAML and exit")
    p.add_argument("--default-allocator", action="store_true",
                   help="on CPU, keep glibc's default malloc settings instead of viewseg.model.tune_cpu_allocator() "
                        "(which makes CPU steps about 40%% faster and keeps the step's peak memory resident)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def resolve_config(args: argparse.Namespace, classes_follow_label_set: bool = False):
    """The run's config from the command line (see the module docstring); with ``classes_follow_label_set``,
    ``model.num_classes`` is the label set's unless ``--set model.num_classes`` is given."""
    saved = args.out / "config.yaml"
    if args.resume and saved.is_file():
        try:
            cfg = run_config_from_yaml(saved.read_text(), str(saved))
        except RetiredOptionError:
            raise
        except (ConfigError, yaml.YAMLError, UnicodeDecodeError) as e:
            raise ConfigError(f"{saved}: not a run config ({str(e).splitlines()[0] if str(e) else e!r})") from None
    else:
        cfg = preset(args.preset)
    if args.data is not None:
        cfg.data.root = str(args.data)
    cfg.out_dir = str(args.out)
    cfg = config_from_args(cfg, args)
    if classes_follow_label_set and not any(o.startswith("model.num_classes=") for o in getattr(args, "overrides", [])):
        from viewseg.labelmaps import get_label_set

        cfg = apply_overrides(cfg, [f"model.num_classes={get_label_set(cfg.data.label_set).num_classes}"])
    if not cfg.data.root:
        raise ConfigError("no dataset: pass --data DIR")
    return cfg


def main(argv: list[str] | None = None, prog: str = "viewseg-train") -> int:
    """Exit status 0 on success, 2 for a usage error (bad option values, an unusable --out), 1 for bad data (a
    dataset image, cameras.json or another file of the dataset, a checkpoint, an encoder weights file) or a
    diverged run; errors are one line ``<prog>: <message>`` on stderr naming the file and the problem."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    if args.help_config:  # alone, as --help: it explains the --preset's config and needs no run folder
        print(describe_config(preset(args.preset)))
        return 0
    if args.out is None:
        parser.error("the following arguments are required: --out")
    try:
        cfg = resolve_config(args, classes_follow_label_set=prog == "viewseg-train-2d")
    except ConfigError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 2
    if args.print_config:
        print(config_to_yaml(cfg), end="")
        return 0
    from .config import validate

    try:
        validate(cfg)  # before the device is resolved below (train() validates again)
    except ConfigError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 2
    from viewseg.core.io import FileFormatError
    from viewseg.core.lock import FolderLockedError
    from viewseg.data.layout import DatasetFolderError
    from viewseg.model.checkpoint import CheckpointError
    from viewseg.model.encoder import WeightsFileError
    from .trainer import RunFolderError, train

    from viewseg.model import resolve_device, tune_cpu_allocator

    if resolve_device(cfg.device).type == "cpu" and not args.default_allocator:
        tune_cpu_allocator()

    try:
        result = train(cfg, resume=args.resume, init_from=args.init_from, progress=not args.no_progress)
    except (ConfigError, RunFolderError, FolderLockedError) as e:  # the command line asks for something unusable
        print(f"{prog}: {e}", file=sys.stderr)
        return 2
    except (DatasetFolderError, FileFormatError, CheckpointError, WeightsFileError, FloatingPointError) as e:
        print(f"{prog}: {e}", file=sys.stderr)  # bad data: dataset files, checkpoints, weights; a diverged run
        return 1
    print(f"{prog}: done at step {result.step}; run folder {result.run_dir}")
    return 0


def main_2d(argv: list[str] | None = None) -> int:
    """``viewseg-train-2d``."""
    return main(argv, "viewseg-train-2d")


if __name__ == "__main__":
    sys.exit(main())
