"""``viewseg-train``: train ViewSeg on a dataset rendered by viewseg-render (see :mod:`viewseg.train.trainer`).

The only place of the training stage that reads configuration: preset -> (run folder's config.yaml when
resuming) -> ``--data`` / ``--scenes`` / ``--out`` / ``--steps`` -> ``--set KEY=VALUE`` overrides, in that order.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from .config import (PRESET_HELP, PRESETS, ConfigError, apply_overrides, config_from_yaml, config_keys,
                     config_to_yaml, field_docs, preset)


def build_parser() -> argparse.ArgumentParser:
    presets = "\n".join(f"  {name:10s} {PRESET_HELP[name]}" for name in PRESETS)
    p = argparse.ArgumentParser(
        prog="viewseg-train",
        description=textwrap.fill(
            "Train ViewSeg (novel-view semantic segmentation) on source-target pairs rendered by viewseg-render. "
            "One run folder (--out) holds config.yaml, checkpoints/ (last.ckpt, step_*.ckpt), logs/ (TensorBoard), "
            "metrics.jsonl and previews/. Multi-GPU / multi-node: launch with torchrun (one process per GPU; "
            "DistributedDataParallel, only rank 0 writes).", 100),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"presets:\n{presets}\n\nconfig keys for --set (--help-config explains each):\n"
               + textwrap.fill(", ".join(config_keys()), 100, initial_indent="  ", subsequent_indent="  ")
               + "\n\nexamples:\n  viewseg-train --data out/dataset --out runs/demo --preset cpu-small\n"
                 "  viewseg-train --data out/dataset --out runs/demo --resume --steps 4000\n"
                 "  viewseg-train --data out/replica --out runs/ft --preset paper --init-from runs/hypersim "
                 "--set data.label_set=nyu13 --set model.num_classes=14\n"
                 "  torchrun --nproc_per_node 8 -m viewseg.train.cli --data DIR --out RUN --preset paper",
    )
    p.add_argument("--data", type=Path, default=None,
                   help="dataset folder written by viewseg-render (one sub-folder per scene), or one scene folder "
                        "(required unless --resume finds it in the run's config.yaml)")
    p.add_argument("--scenes", nargs="+", default=None, metavar="NAME",
                   help="train on these scene folders under --data only (default: every scene found)")
    p.add_argument("--out", type=Path, required=True,
                   help="run folder; created if missing; must not hold a run unless --resume is given")
    p.add_argument("--preset", default="cpu-small", choices=list(PRESETS),
                   help="starting configuration (see the list below; default cpu-small); ignored with --resume "
                        "when the run folder has a config.yaml")
    p.add_argument("--steps", type=int, default=None,
                   help="total optimiser steps (same as --set optim.steps=N; with --resume, raise it to go on)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from checkpoints/last.ckpt with its config.yaml: model, Adam, "
                        "step, data position and RNG states restored, so the result equals an uninterrupted run "
                        "(starts anew when there is no checkpoint yet)")
    p.add_argument("--init-from", type=Path, default=None, metavar="CKPT",
                   help="initialise the model weights from a checkpoint file or run folder (fine-tuning: step, "
                        "optimizer and RNG start fresh); a semantic head with another class count is "
                        "re-initialised, any other shape mismatch is an error")
    p.add_argument("--camera-noise-deg", type=float, default=None, metavar="A",
                   help="noise-aware training: perturb every source camera's rotation by U[-A, A] deg about its "
                        "X, Y, Z axes at every step (the paper: 10; same as --set data.camera_noise_deg=A)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config value, e.g. --set optim.lr=1e-4 --set model.n_fine=0; VALUE is "
                        "YAML (null, true, [a, b]) and checked against the field's type; repeatable")
    p.add_argument("--print-config", action="store_true", help="print the resolved config as YAML and exit")
    p.add_argument("--help-config", action="store_true",
                   help="explain every config key (type, default of the chosen --preset, meaning) and exit")
    p.add_argument("--default-allocator", action="store_true",
                   help="on CPU, keep glibc's default malloc settings instead of viewseg.model.tune_cpu_allocator() "
                        "(which makes CPU steps about 40%% faster and keeps the step's peak memory resident)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def describe_config(cfg) -> str:
    """One paragraph per config key: ``key = value  (type)`` and its docstring."""
    import dataclasses
    import typing

    flat: dict = {}

    def walk(obj, prefix=""):
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                walk(v, f"{prefix}{f.name}.")
            else:
                hints = typing.get_type_hints(type(obj))
                flat[prefix + f.name] = (v, str(hints[f.name]).replace("typing.", "").replace("<class '", "")
                                         .replace("'>", ""))

    walk(cfg)
    docs = field_docs()
    return "\n".join(f"{k} = {v!r}  ({tp})\n" + textwrap.fill(docs.get(k, ""), 100, initial_indent="    ",
                                                               subsequent_indent="    ")
                     for k, (v, tp) in flat.items())


def resolve_config(args: argparse.Namespace):
    """The run's config from the command line (see the module docstring)."""
    saved = args.out / "config.yaml"
    if args.resume and saved.is_file():
        cfg = config_from_yaml(saved.read_text())
    else:
        cfg = preset(args.preset)
    if args.data is not None:
        cfg.data.root = str(args.data)
    if args.scenes is not None:
        cfg.data.scenes = list(args.scenes)
    cfg.out_dir = str(args.out)
    if args.steps is not None:
        cfg.optim.steps = args.steps
    if args.camera_noise_deg is not None:
        cfg.data.camera_noise_deg = float(args.camera_noise_deg)
    cfg = apply_overrides(cfg, args.overrides)
    if not cfg.data.root:
        raise ConfigError("no dataset: pass --data DIR")
    return cfg


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.help_config:
        print(describe_config(preset(args.preset)))
        return 0
    try:
        cfg = resolve_config(args)
    except ConfigError as e:
        print(f"viewseg-train: {e}", file=sys.stderr)
        return 2
    if args.print_config:
        print(config_to_yaml(cfg), end="")
        return 0
    from .checkpoint import CheckpointError
    from .data import DatasetFolderError
    from .trainer import RunFolderError, train

    from viewseg.model import resolve_device, tune_cpu_allocator

    if resolve_device(cfg.device).type == "cpu" and not args.default_allocator:
        tune_cpu_allocator()

    try:
        result = train(cfg, resume=args.resume, init_from=args.init_from, progress=not args.no_progress)
    except (ConfigError, DatasetFolderError, CheckpointError, RunFolderError) as e:
        print(f"viewseg-train: {e}", file=sys.stderr)
        return 2
    print(f"viewseg-train: done at step {result.step}; run folder {result.run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
