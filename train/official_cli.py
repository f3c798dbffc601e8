"""``viewseg-convert-official``: a released ViewSeg checkpoint -> this project's checkpoint (safetensors).

The weights are mapped by :mod:`viewseg.model.official`; the file is a training checkpoint at step 0 without
optimizer state (:func:`viewseg.model.checkpoint.save_checkpoint`, written atomically), whose config is the
``paper`` preset with the released model (``model.backbone=deeplab-r50``, ``model.released_quirk=true``, the
official sampling) and the label set of its logits. ``viewseg-eval OUT DATASET`` evaluates it;
``viewseg-train --init-from OUT`` fine-tunes from it, with the model settings the command prints.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

from viewseg.core.config import add_config_arguments
from viewseg.labelmaps import LABEL_SET_NAMES

PROG = "viewseg-convert-official"

#: The official configs' image size (``data.image_size: [768, 1024]``): the resolution sources are encoded at.
OFFICIAL_SIZE = (1024, 768)


@dataclass
class ConvertOptions:
    """How a released checkpoint is recorded; every field is one option of viewseg-convert-official."""

    label_set: str = field(default="nyu37", metadata={"choices": LABEL_SET_NAMES})
    """Label set of the checkpoint's semantic logits, recorded as data.label_set (the released Hypersim and Replica
    models predict the 37 classes of nyu37); its class count must equal the checkpoint's."""
    width: int = OFFICIAL_SIZE[0]
    """Source-view width the model encodes at, recorded as data.width (the official configs: 1024); a multiple of
    16."""
    height: int = OFFICIAL_SIZE[1]
    """Source-view height, recorded as data.height (the official configs: 768); a multiple of 16."""
    force: bool = False
    """Replace OUT if it exists."""


#: The options of viewseg-convert-official generated from :class:`ConvertOptions`.
FLAGS = {"--label-set": "label_set", "--width": "width", "--height": "height", "--force": "force"}


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in the option help; description and examples as written."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description=textwrap.fill("Convert a checkpoint of the official ViewSeg code (facebookresearch/viewseg: torch.save of "
                    "{'model': state_dict, ...}, e.g. checkpoints/viewseg_replica_finetune/checkpoint.pth) into "
                    "this project's checkpoint format (safetensors + JSON metadata). The file is read with "
                    "torch.load(weights_only=True) only: nothing in it is run. Every tensor is mapped by a fixed "
                    "table (viewseg.model.official); an unknown, missing, wrongly shaped or non-finite tensor is an "
                    "error that lists the keys. The result evaluates with viewseg-eval and fine-tunes with "
                    "viewseg-train --init-from.", 100),
        formatter_class=_HelpFormatter,
        epilog="examples:\n  viewseg-convert-official checkpoints/viewseg_replica_finetune/checkpoint.pth "
               "runs/official/replica.ckpt\n  viewseg-eval runs/official/replica.ckpt DATA/replica",
    )
    p.add_argument("checkpoint", type=Path, metavar="CKPT",
                   help="the released checkpoint (.pth written by the official train_viewseg.py)")
    p.add_argument("out", type=Path, metavar="OUT",
                   help="the project checkpoint file to write (written to a temporary file and renamed: never "
                        "half-written); its folder is created when missing")
    add_config_arguments(p, ConvertOptions, FLAGS)
    return p


def fine_tune_flags(model) -> str:
    """The ``--set`` options that make a run's model the converted one (what ``--init-from`` needs)."""
    from .config import preset

    base = preset("paper").model
    diff = {f.name: getattr(model, f.name) for f in dataclasses.fields(model)
            if getattr(model, f.name) != getattr(base, f.name) and f.name != "encoder_weights"}
    return " ".join(f"--set model.{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in diff.items())


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 on success, 2 for a usage error (bad options, OUT exists or cannot be written), 1 for bad data
    (a missing, unreadable or refused checkpoint, keys or shapes that do not fit); errors are one line
    ``viewseg-convert-official: <message>`` on stderr."""
    args = build_parser().parse_args(argv)
    from viewseg.core.config import ConfigError
    from viewseg.core.io import FileFormatError, output_folder_problem
    from viewseg.labelmaps import get_label_set
    from viewseg.model.checkpoint import CheckpointError, save_checkpoint
    from viewseg.model.encoder import IMAGE_MULTIPLE, WeightsFileError
    from viewseg.model.official import convert_official_state, read_official_checkpoint
    from viewseg.model.registry import load_method

    from .config import preset, validate

    def fail(message: str, status: int) -> int:
        print(f"{PROG}: {message}", file=sys.stderr)
        return status

    out: Path = args.out
    if any(v <= 0 or v % IMAGE_MULTIPLE for v in (args.width, args.height)):
        return fail(f"--width {args.width} --height {args.height}: both must be positive multiples of "
                    f"{IMAGE_MULTIPLE}", 2)
    if out.is_dir():
        return fail(f"{out}: is a folder; OUT names the checkpoint file to write", 2)
    if out.exists() and not args.force:
        return fail(f"{out}: exists; pass --force to replace it", 2)
    if problem := output_folder_problem(out.parent):
        return fail(f"{out.parent}: cannot hold OUT: {problem}", 2)
    try:
        conversion = convert_official_state(read_official_checkpoint(args.checkpoint), args.checkpoint)
        classes = get_label_set(args.label_set).num_classes
        if conversion.config.num_classes != classes:
            return fail(f"{args.checkpoint}: the checkpoint predicts {conversion.config.num_classes} classes, "
                        f"--label-set {args.label_set} has {classes}", 1)
        cfg = preset("paper")
        cfg.model = conversion.config
        cfg.data.label_set, cfg.data.width, cfg.data.height = args.label_set, args.width, args.height
        validate(cfg)
        save_checkpoint(out, model_state=conversion.state, optimizer_state=None, step=0,
                        config=dataclasses.asdict(cfg), sampler_state={"epoch": 0, "batch_in_epoch": 0},
                        rng_states=[])
        load_method(out)  # read back with the project's loader: the file evaluates as written
    except (FileFormatError, WeightsFileError, CheckpointError, ConfigError) as e:
        return fail(str(e), 1)
    print(f"wrote {out}: {len(conversion.mapped)} tensors from {args.checkpoint} "
          f"({sum(1 for m in conversion.mapped if m.transform)} with changed axes), {len(conversion.ignored)} "
          f"unused official tensors left out, {len(conversion.filled)} batch-norm counters set to 0")
    print(f"evaluate:  viewseg-eval {out} DATASET")
    print(f"fine-tune: viewseg-train --data DATASET --out RUN --preset paper --init-from {out} "
          f"--set data.label_set={args.label_set} {fine_tune_flags(conversion.config)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
