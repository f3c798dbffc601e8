"""The options the evaluation commands share, declared once: :class:`EvalOptions`.

``viewseg-eval``, ``viewseg-baselines``, ``viewseg-robustness``, ``viewseg-figures``, ``viewseg-video`` and
``viewseg-pointcloud`` each add the fields they use with :func:`add_eval_arguments` (a command with settings of
its own declares them in a subclass of :class:`EvalOptions`), and ``--set`` / ``--help-config`` over those fields
with :func:`add_eval_set_arguments`. The options are generated from the fields through :mod:`viewseg.core.config`
(help = the field's docstring, default and type from the field); :func:`eval_options` gives the checked options:
the ones given, then every ``--set``.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from viewseg.core.config import ConfigError, add_config_arguments, add_set_arguments, config_from_args, config_keys
from viewseg.labelmaps import LABEL_SET_NAMES
from viewseg.model.method import INFERENCE_MODES
from viewseg.trajectories.noise import CameraNoise

_FLAGS = "_eval_flags"
"""Parser default (and so namespace attribute) holding ``{field: option name}`` of the fields a command added."""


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

    # not a field (no annotation): the values each numeric field accepts, field -> (test, the rule in words); None
    # always passes. A subclass extends it with its own fields. The camera noise fields: CameraNoise.problem.
    LIMITS = {
        "max_pairs": (lambda v: v >= 1, "an integer >= 1"),
        "width": (lambda v: v >= 1, "an integer >= 1"),
        "height": (lambda v: v >= 1, "an integer >= 1"),
    }


#: How :func:`eval_options` names the camera noise fields to :meth:`CameraNoise.problem`.
_NOISE_FIELDS = {"rotation_deg": "camera_noise_deg", "translation_m": "camera_noise_translation",
                 "seed": "noise_seed"}


def add_eval_arguments(parser: argparse.ArgumentParser, *names: str, rename: Mapping[str, str] | None = None,
                       required: Sequence[str] = (), options: type = EvalOptions) -> None:
    """Add the options of the fields ``names`` of ``options`` (:class:`EvalOptions` or a subclass), in that order:
    ``dataset`` is a positional argument, every other field ``--kebab-case`` of its name; ``rename`` maps a field to
    another option name (``{"dataset": "--dataset"}``), ``required`` lists options that must be given. May be
    called more than once on one parser (with the same ``options``)."""
    rename = rename or {}
    flags = {rename.get(n, n if n == "dataset" else "--" + n.replace("_", "-")): n for n in names}
    add_config_arguments(parser, options, flags, required=required)
    parser.set_defaults(**{_FLAGS: {**(parser.get_default(_FLAGS) or {}), **{n: f for f, n in flags.items()}}})


def add_eval_set_arguments(parser: argparse.ArgumentParser, example: str, options: type = EvalOptions) -> None:
    """``--set KEY=VALUE`` and ``--help-config`` over the fields added so far by :func:`add_eval_arguments`, but
    for the dataset (an argument, not a setting); ``example`` is shown in the help (``inference=exact``)."""
    keys = [n for n in parser.get_default(_FLAGS) or {} if n != "dataset"]
    add_set_arguments(parser, example, defaults=options(), keys=keys)


def eval_options(args: argparse.Namespace, options: type = EvalOptions):
    """The ``options`` instance of the command line: the defaults, the options given, then every ``--set``;
    ConfigError naming the option (as the command named it, or ``--set KEY``) for a value out of its range
    (:attr:`EvalOptions.LIMITS`, :meth:`CameraNoise.problem`; NaN included)."""
    try:
        opts = config_from_args(options(), args)
    except ConfigError as e:  # the generated options are parsed and checked by argparse: this is a --set
        text = str(e)
        raise ConfigError(f"--set {text}" if text.partition(":")[0] in config_keys(options) else
                          f"--set: {text}") from None
    flags = dict(getattr(args, _FLAGS, {}))
    for text in getattr(args, "overrides", []):  # applied last: the --set key is what set the value
        key = text.partition("=")[0].strip()
        flags[key] = f"--set {key}"
    for name, (ok, rule) in options.LIMITS.items():
        value = getattr(opts, name)
        if value is not None and not ok(value):
            raise ConfigError(f"{flags.get(name, name)} must be {rule}, got {value}")
    noise = {k: getattr(opts, f) for k, f in _NOISE_FIELDS.items()}
    if problem := CameraNoise.problem(**noise, names={k: flags.get(f, f) for k, f in _NOISE_FIELDS.items()}):
        raise ConfigError(problem)
    return opts
