"""The options the evaluation commands share, declared once: :class:`EvalOptions`.

``viewseg-eval``, ``viewseg-baselines``, ``viewseg-robustness``, ``viewseg-figures``, ``viewseg-video`` and
``viewseg-pointcloud`` each add the fields they use with :func:`add_eval_arguments`; the options are generated from
the fields through :mod:`viewseg.core.config` (help = the field's docstring, default and type from the field), and
the parsed values sit at ``args.<field name>``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from viewseg.core.config import ConfigError, add_config_arguments
from viewseg.labelmaps import LABEL_SET_NAMES

#: ``--inference`` modes of ViewSeg's whole-image rendering (configs: :func:`viewseg.eval.evaluate.load_model`).
INFERENCE_MODES = ("fast", "compiled", "exact")


@dataclass
class EvalOptions:
    """What to evaluate on and how; every field is one option of the evaluation commands."""

    dataset: str | None = None
    """Dataset folder written by viewseg-render (one sub-folder per scene), or one scene folder; or a dataset folder
    of the official ViewSeg release (read at its test split) or one of its ``cameras_{split}.pt`` files."""
    scenes: list[str] | None = field(default=None, metadata={"metavar": "NAME"})
    """Only these scenes of the dataset; None = every scene."""
    max_pairs: int | None = None
    """Evaluate only the first N source-target pairs (scene by scene, file order); None = all."""
    width: int | None = None
    """Target (evaluation) width in pixels; None = the model's training width (source views always stay at the
    training resolution)."""
    height: int | None = None
    """Target (evaluation) height in pixels; None = the model's training height."""
    label_set: str | None = field(default=None, metadata={"choices": LABEL_SET_NAMES})
    """Label set of the evaluation; None = the model's training label set."""
    camera_noise_deg: float = 0.0
    """Perturb each source camera's rotation by U[-A, A] degrees about its own X, Y, Z axes (seeded: the same draws
    for every model)."""
    camera_noise_translation: float = 0.0
    """Also shift each source camera by U[-T, T] metres along its own axes (viewseg-robustness: at every level > 0)."""
    noise_seed: int = 0
    """Seed of the camera noise (the same noise for every model)."""
    inference: str = field(default="fast", metadata={"choices": INFERENCE_MODES})
    """How ViewSeg renders whole targets: ``fast`` (early ray termination, fine samples only where the coarse pass
    put weight, a bfloat16 point MLP where the hardware is fast at it; viewseg.model.inference), ``compiled`` (the
    same through torch.compile: faster per target after a one-time compilation of tens of seconds, for long
    evaluations) or ``exact`` (every sample in float32, as in training)."""
    method: str | None = None
    """Evaluate the checkpoint's weights as this registered method (viewseg.model.registry, e.g. ``oracle`` for a
    seg2d checkpoint); None = the method it was trained as."""
    device: str = "auto"
    """``auto`` (CUDA when present, else CPU), ``cpu``, ``cuda`` or ``cuda:N``."""
    no_progress: bool = False
    """No progress bars."""


def add_eval_arguments(parser: argparse.ArgumentParser, *names: str, rename: Mapping[str, str] | None = None,
                       required: Sequence[str] = ()) -> None:
    """Add the options of the :class:`EvalOptions` fields ``names``, in that order: ``dataset`` is a positional
    argument, every other field ``--kebab-case`` of its name; ``rename`` maps a field to another option name
    (``{"dataset": "--dataset"}``), ``required`` lists options that must be given."""
    rename = rename or {}
    flags = {rename.get(n, n if n == "dataset" else "--" + n.replace("_", "-")): n for n in names}
    add_config_arguments(parser, EvalOptions, flags, required=required)


#: The values each numeric option accepts: field -> (test, the rule in words). None always passes.
LIMITS = {
    "camera_noise_deg": (lambda v: 0.0 <= v <= 180.0, "a number of degrees in [0, 180]"),
    "camera_noise_translation": (lambda v: 0.0 <= v < math.inf, "a finite number of metres >= 0"),
    "max_pairs": (lambda v: v >= 1, "an integer >= 1"),
    "width": (lambda v: v >= 1, "an integer >= 1"),
    "height": (lambda v: v >= 1, "an integer >= 1"),
}


def check_eval_arguments(args: argparse.Namespace, rename: Mapping[str, str] | None = None) -> None:
    """ConfigError naming the option (as :func:`add_eval_arguments` named it, with the same ``rename``) whose
    parsed value is outside :data:`LIMITS` (NaN included); options the command does not have are skipped."""
    rename = rename or {}
    for name, (ok, rule) in LIMITS.items():
        flag = rename.get(name, "--" + name.replace("_", "-"))
        dest = flag.lstrip("-").replace("-", "_")
        value = getattr(args, dest, None)
        if value is not None and not ok(value):
            raise ConfigError(f"{flag} must be {rule}, got {value}")
