"""The training stage's configuration: one dataclass per part, named presets, YAML and ``--set`` overrides.

``TrainConfig`` = ``model`` (:class:`viewseg.model.ModelConfig`) + ``data`` (:class:`DataConfig`) + ``optim``
(:class:`OptimConfig`) + run settings. A run folder keeps the resolved config as ``config.yaml``
(``yaml.safe_dump(dataclasses.asdict(cfg))``); :func:`config_from_yaml` reads it back with the same type checks
as the command line's ``--set section.field=value`` (:func:`apply_overrides`).

Presets (:data:`PRESETS`, :func:`preset`): ``cpu-tiny`` (tests), ``cpu-small`` (a demo on 2 CPU cores),
``paper`` (the paper's setting, GPUs).
"""

from __future__ import annotations

import copy
import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any

import yaml

from viewseg.labelmaps import LABEL_SET_NAMES, get_label_set
from viewseg.model import ModelConfig

#: Source images must have sides divisible by the encoder's output stride.
IMAGE_MULTIPLE = 16


@dataclass
class DataConfig:
    """Which rendered scenes to train on, at which resolution, with how many rays per item."""

    root: str = ""
    """Dataset folder written by viewseg-render (scene sub-folders); set by ``--data``."""
    scenes: list[str] | None = None
    """Scene folder names under ``root`` to use; None = every scene found there."""
    label_set: str = "nyu40"
    """Label set of the semantic targets (replica, nyu40, nyu37, nyu13), derived from ``instance/`` at load time;
    its class count must equal ``model.num_classes``."""
    width: int = 128
    """Training image width in pixels (images are resized, intrinsics scaled); a multiple of 16."""
    height: int = 96
    """Training image height in pixels; a multiple of 16."""
    rays_per_image: int = 256
    """Target rays sampled per item (the paper: 1024)."""
    source_rays_per_image: int = 64
    """Rays sampled on EACH source view for the source-view loss (0 disables it)."""
    max_pairs: int | None = None
    """Use only the first ``max_pairs`` source-target pairs (scene by scene, file order); None = all."""
    num_workers: int = 0
    """DataLoader worker processes per training process (0 = load in the training process)."""
    camera_noise_deg: float = 0.0
    """Noise-aware training (the paper's noisy-camera experiment: 10): every step perturbs each source camera's
    rotation by angles drawn from U[-a, a] degrees about its own X, Y, Z axes (viewseg.trajectories.noise); the
    target camera stays exact. 0 = exact cameras."""
    camera_noise_translation: float = 0.0
    """Also shift each source camera centre by U[-t, t] metres along its own axes during training (0 = off)."""


@dataclass
class OptimConfig:
    """Optimiser, loss weight, run length, seeds and the logging / checkpoint cadence."""

    lr: float = 5e-4
    """Adam learning rate (the paper: 5e-4, constant)."""
    steps: int = 2000
    """Optimiser steps in total (a resumed run continues up to this)."""
    batch_size: int = 1
    """Source-target pairs per step and per process (the paper: 1 per GPU, 32 GPUs)."""
    semantic_weight: float = 0.04
    """lambda of L = L_rgb + lambda * L_semantic (the paper: 0.04)."""
    seed: int = 0
    """Seed of the model initialisation, the data order, the pixel sampling and the ray perturbation."""
    log_every: int = 10
    """Write losses, learning rate and rays/s every this many steps (TensorBoard and metrics.jsonl)."""
    checkpoint_every: int = 100
    """Overwrite checkpoints/last.ckpt every this many steps (and always at the end)."""
    keep_every: int = 0
    """Also keep checkpoints/step_XXXXXX.ckpt every this many steps; 0 = keep only last.ckpt."""
    preview_every: int = 200
    """Render a full target view (predicted vs true semantics, RGB, depth) every this many steps; 0 = never."""


@dataclass
class TrainConfig:
    """Everything a training run needs; saved as ``config.yaml`` in the run folder."""

    model: ModelConfig = field(default_factory=ModelConfig)
    """The ViewSeg model (:class:`viewseg.model.ModelConfig`)."""
    data: DataConfig = field(default_factory=DataConfig)
    """The training data."""
    optim: OptimConfig = field(default_factory=OptimConfig)
    """Optimisation and bookkeeping."""
    out_dir: str = ""
    """Run folder: config.yaml, checkpoints/, logs/ (TensorBoard), metrics.jsonl, previews/; set by ``--out``."""
    device: str = "auto"
    """``auto`` (CUDA when present, else CPU), ``cpu``, ``cuda`` or ``cuda:N`` (ignored under torchrun: each
    process takes the GPU of its LOCAL_RANK)."""
    amp: bool = True
    """Mixed precision on CUDA (torch.autocast; GradScaler with fp16); always off on CPU."""
    amp_dtype: str = "auto"
    """Autocast dtype on CUDA: ``auto`` (bf16 when supported, else fp16), ``bf16`` or ``fp16``."""
    cpu_threads: int = 0
    """Threads of torch's CPU operations during the run (``torch.set_num_threads``); 0 = torch's default
    (OMP_NUM_THREADS, else all cores). 1 avoids OpenMP spin-wait slowdowns on cores shared with other jobs."""
    preset: str = ""
    """Name of the preset this config started from (informational)."""


class ConfigError(ValueError):
    """A config key, value or combination that cannot be used (the message names it)."""


# ---------------------------------------------------------------------------------------------- presets

CPU_TINY = TrainConfig(
    model=ModelConfig(backbone="resnet18", num_classes=41, n_coarse=8, n_fine=8),
    data=DataConfig(width=64, height=48, rays_per_image=64, source_rays_per_image=16),
    optim=OptimConfig(steps=4, log_every=1, checkpoint_every=2, keep_every=0, preview_every=4),
    preset="cpu-tiny",
)
"""For tests and smoke runs: ResNet-18, 64x48, 64 target rays + 4 x 16 source rays, 8 + 8 samples, 4 steps."""

CPU_SMALL = TrainConfig(
    model=ModelConfig(backbone="resnet34", num_classes=41, n_coarse=32, n_fine=32),
    data=DataConfig(width=128, height=96, rays_per_image=256, source_rays_per_image=64),
    optim=OptimConfig(steps=2000, log_every=10, checkpoint_every=100, keep_every=1000, preview_every=500),
    preset="cpu-small",
)
"""A demo on 2 CPU cores: ResNet-34, 128x96, 256 target rays + 4 x 64 source rays, 32 + 32 samples."""

PAPER = TrainConfig(
    model=ModelConfig(backbone="resnet50", num_classes=41, n_coarse=64, n_fine=64),
    data=DataConfig(width=1024, height=768, rays_per_image=1024, source_rays_per_image=256),
    optim=OptimConfig(lr=5e-4, steps=25_000, batch_size=1, log_every=50, checkpoint_every=1000,
                      keep_every=5000, preview_every=2500),
    preset="paper",
)
"""The paper's setting (GPUs): ResNet-50 DeepLabv3+, 1024x768, 1024 target rays per image, 64 coarse + 64 fine
samples, 4 sources, Adam 5e-4, batch 1 per GPU (the paper: 32 GPUs, 13 epochs; 25k steps is about 13 epochs of
~60k pairs at 32 GPUs, an estimate: set ``optim.steps`` for your data). Source-view rays: 256 per source view
(1024 per item), our choice. Encoder weights: random unless ``--set model.encoder_weights=imagenet`` (needs the
network) or a local file."""

PRESETS: dict[str, TrainConfig] = {"cpu-tiny": CPU_TINY, "cpu-small": CPU_SMALL, "paper": PAPER}
"""The named presets; :func:`preset` returns a copy."""

PRESET_HELP: dict[str, str] = {
    "cpu-tiny": "tests / smoke runs: resnet18, 64x48, 64 rays + 4x16 source rays, 8+8 samples, 4 steps",
    "cpu-small": "demo on 2 CPU cores: resnet34, 128x96, 256 rays + 4x64 source rays, 32+32 samples, 2000 steps",
    "paper": "the paper on GPUs: resnet50, 1024x768, 1024 rays + 4x256 source rays, 64+64 samples, batch 1/GPU",
}
"""One line per preset for ``viewseg-train --help``."""


def preset(name: str) -> TrainConfig:
    """A fresh copy of the named preset (``PRESETS``); ConfigError listing the names for an unknown one."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    return copy.deepcopy(PRESETS[name])


# ---------------------------------------------------------------------------------------------- typed values


def _field_types(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def config_keys(cls=TrainConfig, prefix: str = "") -> list[str]:
    """Every settable dotted key of a config dataclass, e.g. ``optim.lr``, ``model.n_fine``."""
    out = []
    for name, tp in _field_types(cls).items():
        if dataclasses.is_dataclass(tp):
            out.extend(config_keys(tp, f"{prefix}{name}."))
        else:
            out.append(f"{prefix}{name}")
    return out


def field_docs(cls=TrainConfig, prefix: str = "") -> dict[str, str]:
    """``{dotted key: the docstring under the field}`` of a config dataclass and its nested ones."""
    import ast
    import inspect
    import textwrap

    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    own = {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
            own[node.target.id] = " ".join(nxt.value.value.split())
    out = {}
    for name, tp in _field_types(cls).items():
        if dataclasses.is_dataclass(tp):
            out.update(field_docs(tp, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = own.get(name, "")
    return out


def _type_name(tp) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def coerce(value: Any, tp, key: str) -> Any:
    """``value`` checked against the annotation ``tp`` (bool, int, float, str, None-unions, list[...], nested
    dataclasses from dicts); ints are accepted for floats, numeric strings for numbers. ConfigError otherwise."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return coerce(value, a, key)
            except ConfigError:
                pass
        raise ConfigError(f"{key}: {value!r} is not a {_type_name(tp)}")
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        (elem,) = typing.get_args(tp)[:1] or (Any,)
        return [coerce(v, elem, f"{key}[{i}]") for i, v in enumerate(value)]
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping of {tp.__name__} fields, got {value!r}")
        return build_dataclass(tp, value, key)
    if tp is Any:
        return value
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{key}: expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{key}: expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)  # YAML 1.1 reads "1e-4" as a string
            except ValueError:
                pass
        raise ConfigError(f"{key}: expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{key}: expected a string, got {value!r}")
    raise ConfigError(f"{key}: unsupported field type {_type_name(tp)}")


def build_dataclass(cls, values: dict, prefix: str = ""):
    """``cls(**values)`` with every value type-checked; unknown keys raise ConfigError listing the valid ones."""
    hints = _field_types(cls)
    unknown = sorted(set(values) - set(hints))
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ConfigError(f"unknown config key(s) {', '.join(where + k for k in unknown)}; valid keys: "
                          f"{', '.join(where + k for k in hints)}")
    kwargs = {k: coerce(v, hints[k], f"{prefix}.{k}" if prefix else k) for k, v in values.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{prefix or cls.__name__}: {e}") from e


# ---------------------------------------------------------------------------------------------- YAML, overrides


def config_to_yaml(cfg: TrainConfig) -> str:
    """The text of ``config.yaml``."""
    return yaml.safe_dump(dataclasses.asdict(cfg), sort_keys=False)


def config_from_dict(d: dict) -> TrainConfig:
    """Inverse of ``dataclasses.asdict`` with type checks (missing keys keep their defaults)."""
    if not isinstance(d, dict):
        raise ConfigError(f"a config must be a mapping, got {type(d).__name__}")
    return build_dataclass(TrainConfig, d)


def config_from_yaml(text: str) -> TrainConfig:
    """Inverse of :func:`config_to_yaml`."""
    return config_from_dict(yaml.safe_load(text))


def parse_override(text: str) -> tuple[str, str]:
    """``"optim.lr=1e-4"`` -> ``("optim.lr", "1e-4")``."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set takes KEY=VALUE (e.g. optim.lr=1e-4), got {text!r}")
    return key.strip(), value.strip()


def apply_overrides(cfg: TrainConfig, overrides: list[str]) -> TrainConfig:
    """A copy of ``cfg`` with ``KEY=VALUE`` overrides applied; VALUE is read as YAML (``null``, ``true``,
    ``[a, b]``) and type-checked against the field. Unknown keys raise ConfigError listing the valid keys."""
    d = dataclasses.asdict(cfg)
    valid = config_keys()
    for text in overrides:
        key, raw = parse_override(text)
        if key not in valid:
            raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(valid)}")
        parts = key.split(".")
        cls = TrainConfig
        for p in parts[:-1]:
            cls = _field_types(cls)[p]
        tp = _field_types(cls)[parts[-1]]
        try:
            value = yaml.safe_load(raw) if raw else ""
        except yaml.YAMLError:
            value = raw
        if tp is str or (typing.get_origin(tp) in (typing.Union, types.UnionType)
                         and str in typing.get_args(tp) and value is not None):
            value = raw  # a string field takes the text as written (e.g. a path that looks like a number)
        node = d
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = coerce(value, tp, key)
    return config_from_dict(d)


def validate(cfg: TrainConfig) -> None:
    """Combinations a run cannot use; ConfigError naming the keys."""
    d, o, m = cfg.data, cfg.optim, cfg.model
    if d.label_set not in LABEL_SET_NAMES:
        raise ConfigError(f"data.label_set: {d.label_set!r} is not one of {', '.join(LABEL_SET_NAMES)}")
    k = get_label_set(d.label_set).num_classes
    if m.num_classes != k:
        raise ConfigError(f"model.num_classes is {m.num_classes} but data.label_set {d.label_set!r} has {k} classes; "
                          f"set model.num_classes={k}")
    if d.width % IMAGE_MULTIPLE or d.height % IMAGE_MULTIPLE or d.width <= 0 or d.height <= 0:
        raise ConfigError(f"data.width x data.height = {d.width}x{d.height}: both must be positive multiples of "
                          f"{IMAGE_MULTIPLE} (the encoder's output stride)")
    if d.rays_per_image < 1 or d.source_rays_per_image < 0 or d.num_workers < 0:
        raise ConfigError("need data.rays_per_image >= 1, data.source_rays_per_image >= 0, data.num_workers >= 0")
    if not (0.0 <= d.camera_noise_deg <= 180.0) or not (0.0 <= d.camera_noise_translation < float("inf")):
        raise ConfigError(f"need 0 <= data.camera_noise_deg <= 180 and data.camera_noise_translation >= 0 "
                          f"(got {d.camera_noise_deg}, {d.camera_noise_translation})")
    if o.steps < 0 or o.batch_size < 1 or o.lr <= 0:
        raise ConfigError(f"need optim.steps >= 0, optim.batch_size >= 1, optim.lr > 0 "
                          f"(got {o.steps}, {o.batch_size}, {o.lr})")
    for name in ("log_every", "checkpoint_every"):
        if getattr(o, name) < 1:
            raise ConfigError(f"optim.{name} must be >= 1, got {getattr(o, name)}")
    for name in ("keep_every", "preview_every"):
        if getattr(o, name) < 0:
            raise ConfigError(f"optim.{name} must be >= 0, got {getattr(o, name)}")
    if cfg.cpu_threads < 0:
        raise ConfigError(f"cpu_threads must be >= 0, got {cfg.cpu_threads}")
    if cfg.amp_dtype not in ("auto", "bf16", "fp16"):
        raise ConfigError(f"amp_dtype must be auto, bf16 or fp16, got {cfg.amp_dtype!r}")
    if not (cfg.device in ("auto", "cpu", "cuda") or cfg.device.startswith("cuda:")):
        raise ConfigError(f"device must be auto, cpu, cuda or cuda:N, got {cfg.device!r}")
