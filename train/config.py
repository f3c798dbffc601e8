"""The training stage's configuration: one dataclass per part, named presets, YAML and ``--set`` overrides.

``TrainConfig`` = ``method`` + ``model`` (the method's own config, :class:`viewseg.model.ModelConfig` for ViewSeg)
+ ``data`` (:class:`DataConfig`) + ``optim`` (:class:`OptimConfig`) + run settings; :func:`run_config_class`
gives the class of one method's runs. A run folder keeps the resolved config as ``config.yaml``
(:func:`viewseg.core.config.config_to_yaml`); :func:`run_config_from_yaml` reads it back with the same type checks
as the command line's ``--set section.field=value`` (:func:`viewseg.core.config.apply_overrides`), and without the
keys of retired experiments (:data:`RETIRED`).

Presets (:data:`PRESETS`, :func:`preset`): ``cpu-tiny`` (tests), ``cpu-small`` (a demo on 2 CPU cores),
``cpu-quality`` and ``cpu-quality-finetune`` (the quality benchmark), ``paper`` (the paper's setting, GPUs),
``seg2d`` (the baselines' 2D network).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import yaml

from viewseg.core.config import ConfigError, config_from_dict
from viewseg.core.retired import Retired, drop_retired, under
from viewseg.data.release import DEPTH_UNITS as RELEASE_DEPTH_UNITS, SPLITS as RELEASE_SPLITS
from viewseg.labelmaps import LABEL_SET_NAMES, get_label_set
from viewseg.model import ModelConfig
from viewseg.model.config import RETIRED as MODEL_RETIRED
from viewseg.model.seg2d import Seg2DConfig
from viewseg.model.encoder import IMAGE_MULTIPLE
from viewseg.trajectories.noise import CameraNoise

#: Autocast dtypes of ``TrainConfig.amp_dtype``.
AMP_DTYPES = ("auto", "bf16", "fp16")

#: ``OptimConfig.lr_schedule`` values.
LR_SCHEDULES = ("constant", "cosine")

#: The training stage's retired experiments (:mod:`viewseg.core.retired`): the model's
#: (:data:`viewseg.model.config.RETIRED`, under ``model.``) and the trainer's own, each at the value that trains
#: what the trainer does now. A config.yaml or checkpoint with one of them switched on is refused
#: (:func:`saved_config`).
RETIRED: tuple[Retired, ...] = (
    *under("model", MODEL_RETIRED),
    Retired("data.camera_noise_ramp_steps", off=0),
    Retired("data.camera_noise_source_rays", off="noisy"),
    Retired("data.hflip", off=False),
    Retired("optim.zero_start_lr_scale", off=1.0),
)


@dataclass
class DataConfig:
    """Which rendered scenes to train on, at which resolution, with how many rays per item."""

    root: str = ""
    """Dataset folder written by viewseg-render (scene sub-folders), or a dataset folder of the official ViewSeg
    release (it holds ``cameras_{split}.pt``; viewseg.data.release) or one such file; set by ``--data``."""
    scenes: list[str] | None = field(default=None, metadata={"metavar": "NAME"})
    """Scene folder names under ``root`` to use; None = every scene found there."""
    label_set: str = field(default="nyu40", metadata={"choices": LABEL_SET_NAMES})
    """Label set of the semantic targets, derived from ``instance/`` at load time; its class count must equal
    ``model.num_classes``."""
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
    split: str = field(default="train", metadata={"choices": RELEASE_SPLITS})
    """Release data only: which ``cameras_{split}.pt`` of the ``root`` folder to read (a ``cameras_*.pt`` file
    given as ``root`` is read whatever this says)."""
    release_image_root: str = ""
    """Release data only: the folder its image / semantic / depth paths are relative to; "" = the first of the
    dataset folder, its sibling ``hypersim_renderings`` and its parent that holds the first image."""
    release_depth_units: str = field(default="metres", metadata={"choices": RELEASE_DEPTH_UNITS})
    """Release data only: ``metres`` (Hypersim's ``depth_meters`` files, as the release's reader reads them) or
    ``asset`` (depth times each view's ``meters_per_asset``)."""
    num_workers: int = 0
    """DataLoader worker processes per training process (0 = load in the training process)."""
    camera_noise_deg: float = field(default=0.0, metadata={"metavar": "A"})
    """Noise-aware training (the paper's noisy-camera experiment: 10): every step perturbs each source camera's
    rotation by angles drawn from U[-a, a] degrees about its own X, Y, Z axes (viewseg.trajectories.noise); the
    target camera stays exact. 0 = exact cameras."""
    camera_noise_translation: float = 0.0
    """Also shift each source camera centre by U[-t, t] metres along its own axes during training (0 = off)."""
    camera_noise_fraction: float = 1.0
    """The fraction of training steps whose source cameras are perturbed (1 = every step, the paper). Each step is
    in or out by its own draw, seeded with ``optim.seed`` and the step, so a resumed run is exact; the other steps
    see exact cameras, from which the new rooms' objects are learnt with aligned features."""


@dataclass
class OptimConfig:
    """Optimiser, loss weight, run length, seeds and the logging / checkpoint cadence."""

    lr: float = 5e-4
    """Adam learning rate (the paper: 5e-4, constant); the peak of the schedule below."""
    warmup_steps: int = 0
    """Linear learning-rate warm-up from lr / warmup_steps to lr over the first this many steps (0 = none)."""
    lr_schedule: str = field(default="constant", metadata={"choices": LR_SCHEDULES})
    """After the warm-up: ``constant`` (the paper) or ``cosine`` (half a cosine from lr down to
    ``lr * final_lr_ratio`` at ``steps``). See :func:`learning_rate`."""
    final_lr_ratio: float = 0.1
    """Where ``cosine`` ends, as a fraction of lr."""
    steps: int = 2000
    """Optimiser steps in total (a resumed run continues up to this)."""
    batch_size: int = 1
    """Source-target pairs per step and per process (the paper: 1 per GPU, 32 GPUs)."""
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


MethodConfig = TypeVar("MethodConfig")
"""A method's own config dataclass (``Method.config_cls``: ViewSeg's :class:`viewseg.model.ModelConfig`, the 2D
network's :class:`viewseg.model.seg2d.Seg2DConfig`, ...)."""


@dataclass
class TrainConfig(Generic[MethodConfig]):
    """Everything a training run of one method needs; saved as ``config.yaml`` in the run folder.

    Generic over the method's own config, ``model``: the run config of method ``m`` is
    :func:`run_config_class` (``m``), this class with ``method`` defaulting to ``m`` and ``model`` typed as (and
    defaulting to) ``m``'s config, against which config.yaml and ``--set model.KEY=VALUE`` are checked. Every
    preset is one (:data:`PRESETS`)."""

    method: str
    """The method to train (:data:`viewseg.model.registry.METHODS`): ``viewseg`` (pairs) or ``seg2d`` (the
    baselines' 2D network, single views)."""
    model: MethodConfig
    """The method's own config (``Method.config_cls`` of ``method``)."""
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
    """Mixed precision on CUDA (torch.autocast; GradScaler with fp16); on a CPU see ``cpu_amp``."""
    cpu_amp: bool = True
    """bfloat16 autocast on a CPU whose matrix units run bfloat16 fast (AMX or AVX-512-BF16,
    :func:`viewseg.model.inference.fast_bf16`; elsewhere float32, where bf16 would be slower); losses stay float32.
    On by default: a fixed-seed 300-step run matched float32 within the run-to-run spread (docs/experiments.md)."""
    compile: bool = False
    """``torch.compile`` the implicit function (forward and backward; inductor needs a C++ compiler on a CPU and
    falls back to eager with a warning). The first steps pay the compilation."""
    amp_dtype: str = field(default="auto", metadata={"choices": AMP_DTYPES})
    """Autocast dtype on CUDA: ``auto`` (bf16 when supported, else fp16), ``bf16`` or ``fp16``."""
    init_encoder_from: str = field(default="", metadata={"metavar": "RUN"})
    """Initialise the encoder (DeepLabv3+ backbone and decoder) from the ``encoder.*`` weights of another training
    checkpoint or run folder, e.g. a ``viewseg-train-2d`` run on rendered views (the paper's encoder is pretrained
    for 2D segmentation); "" = no. Applied after ``--init-from``, not when resuming. Backbone and
    feature_dim must match."""
    cpu_threads: int = 0
    """Threads of torch's CPU operations during the run (``torch.set_num_threads``); 0 = torch's default
    (OMP_NUM_THREADS, else all cores). 1 avoids OpenMP spin-wait slowdowns on cores shared with other jobs."""
    preset: str = ""
    """Name of the preset this config started from (informational)."""


@functools.cache
def run_config_class(method: str) -> type[TrainConfig]:
    """The run config of ``method``: :class:`TrainConfig` over the method's config class (``Method.config_cls``),
    with ``method`` defaulting to the name and ``model`` to the config's defaults (registered methods only:
    :class:`viewseg.model.registry.UnknownMethodError` otherwise)."""
    from viewseg.model.registry import method_class

    mcls = method_class(method).config_cls
    return dataclasses.make_dataclass(f"TrainConfig[{mcls.__name__}]",
                                      [("method", str, field(default=method)),
                                       ("model", mcls, field(default_factory=mcls))],
                                      bases=(TrainConfig[mcls],))


# ---------------------------------------------------------------------------------------------- presets

#: The run config of ViewSeg, the method of every preset but seg2d.
ViewSegRun = run_config_class("viewseg")

CPU_TINY = ViewSegRun(
    model=ModelConfig(backbone="resnet18", num_classes=41, n_coarse=8, n_fine=8),
    data=DataConfig(width=64, height=48, rays_per_image=64, source_rays_per_image=16),
    optim=OptimConfig(steps=4, log_every=1, checkpoint_every=2, keep_every=0, preview_every=4),
    preset="cpu-tiny",
)
"""For tests and smoke runs: ResNet-18, 64x48, 64 target rays + 4 x 16 source rays, 8 + 8 samples, 4 steps."""

CPU_SMALL = ViewSegRun(
    model=ModelConfig(backbone="resnet34", num_classes=41, n_coarse=32, n_fine=32),
    data=DataConfig(width=128, height=96, rays_per_image=256, source_rays_per_image=64),
    optim=OptimConfig(steps=2000, log_every=10, checkpoint_every=100, keep_every=1000, preview_every=500),
    preset="cpu-small",
)
"""A demo on 2 CPU cores: ResNet-34, 128x96, 256 target rays + 4 x 64 source rays, 32 + 32 samples."""

CPU_QUALITY = ViewSegRun(
    model=ModelConfig(backbone="resnet34", num_classes=41, n_coarse=24, n_fine=24, density_activation="softplus",
                      freeze_encoder_bn=False, semantic_skip=True, semantic_skip_pool="learned"),
    data=DataConfig(width=128, height=96, rays_per_image=512, source_rays_per_image=64, camera_noise_fraction=0.25),
    optim=OptimConfig(lr=5e-4, steps=2000, warmup_steps=50, lr_schedule="cosine", final_lr_ratio=0.1,
                      log_every=10, checkpoint_every=100, keep_every=0, preview_every=500),
    preset="cpu-quality",
)
"""cpu-small changed to learn within a CPU budget (``benchmarks/quality.py`` pre-trains with it):

* the encoder starts from a 2D segmentation run (``--init-encoder-from RUN`` of ``viewseg-train-2d``; without it
  the encoder is random) and its batch norms keep training (``model.freeze_encoder_bn`` off);
* softplus densities (with relu, rays whose raw densities all start negative get no gradient);
* 512 target rays with 24 + 24 samples (more supervised pixels per step than 256 with 32 + 32);
* the semantic skip with learned view gates (``model.semantic_skip``, ``model.semantic_skip_pool=learned``;
  not in the paper): the field starts from the 2D network's lifted labels;
* 50 warm-up steps, then a cosine decay to 0.1 x lr;
* noise-aware training (``--camera-noise-deg``) perturbs a quarter of the steps (``data.camera_noise_fraction``).

The measurements behind each choice, and the levers tried and dropped: docs/experiments.md."""

CPU_QUALITY_FINETUNE = dataclasses.replace(
    CPU_QUALITY, model=dataclasses.replace(CPU_QUALITY.model, depth_weight=0.3, semantic_weight=0.3),
    optim=dataclasses.replace(CPU_QUALITY.optim, steps=600), preset="cpu-quality-finetune")
"""cpu-quality for fine-tuning a cpu-quality run (``--init-from RUN``) on new rooms: the same model and schedule,
600 steps, and a depth loss (``model.depth_weight`` 0.3, which the paper does not have) with the semantic weight
raised to match (``model.semantic_weight`` 0.3 instead of the paper's 0.04), so that the depth term does not
crowd out the labels. Pre-training keeps cpu-quality (no depth loss). ``benchmarks/quality.py`` fine-tunes with
it (``--finetune-preset``); its measurements: docs/experiments.md and docs/quality.md."""

PAPER = ViewSegRun(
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

def saved_config(d: dict, source: str = "") -> dict:
    """A run config mapping saved by an earlier version (config.yaml, a checkpoint's config) without the
    :data:`RETIRED` keys it holds at their off values; :class:`viewseg.core.retired.RetiredOptionError` (one line
    naming ``source``, the key and the git tag of its code) for one switched on. ``d`` is unchanged."""
    return drop_retired(d, RETIRED, source)


def run_config_from_dict(d: dict, source: str = ""):
    """A run config from a mapping (config.yaml, a checkpoint's config; ``source`` names it in errors), typed by
    its ``method``; retired keys as :func:`saved_config`."""
    from viewseg.model.registry import UnknownMethodError

    if not isinstance(d, dict):
        raise ConfigError(f"a config must be a mapping, got {type(d).__name__}")
    d = saved_config(d, source)
    try:
        cls = run_config_class(d.get("method", "viewseg"))
    except UnknownMethodError as e:
        raise ConfigError(f"method: {e}") from e
    return config_from_dict(cls, d)


def run_config_from_yaml(text: str, source: str = ""):
    """Inverse of :func:`viewseg.core.config.config_to_yaml` for a run config of any method."""
    return run_config_from_dict(yaml.safe_load(text), source)


SEG2D = run_config_class("seg2d")(
    model=Seg2DConfig(backbone="resnet34", num_classes=41),
    data=DataConfig(width=128, height=96),
    optim=OptimConfig(lr=5e-4, steps=300, batch_size=8, log_every=10, checkpoint_every=50, keep_every=0,
                      preview_every=0),
    preset="seg2d")
"""The baselines' 2D network (method seg2d) on single views: ResNet-34, 128x96, batch 8, Adam 5e-4, 300 steps (the
earlier viewseg-train-2d defaults, so its runs reproduce bit for bit)."""

PRESETS: dict[str, TrainConfig] = {"cpu-tiny": CPU_TINY, "cpu-small": CPU_SMALL, "cpu-quality": CPU_QUALITY,
                                   "cpu-quality-finetune": CPU_QUALITY_FINETUNE, "paper": PAPER, "seg2d": SEG2D}
"""The named presets; :func:`preset` returns a copy."""

PRESET_HELP: dict[str, str] = {
    "cpu-tiny": "tests / smoke runs: resnet18, 64x48, 64 rays + 4x16 source rays, 8+8 samples, 4 steps",
    "cpu-small": "demo on 2 CPU cores: resnet34, 128x96, 256 rays + 4x64 source rays, 32+32 samples, 2000 steps",
    "cpu-quality": "cpu-small made to learn: 512 rays, 24+24 samples, softplus density, semantic skip with "
                   "learned view gates, --init-encoder-from a viewseg-train-2d run, warm-up + cosine lr, "
                   "camera noise on 1/4 of the steps",
    "cpu-quality-finetune": "cpu-quality for fine-tuning a cpu-quality run (--init-from): 600 steps, depth loss 0.3 "
                            "with semantic weight 0.3",
    "paper": "the paper on GPUs: resnet50, 1024x768, 1024 rays + 4x256 source rays, 64+64 samples, batch 1/GPU",
    "seg2d": "the baselines' 2D network (method seg2d): resnet34, 128x96 views, batch 8, 300 steps",
}
"""One line per preset for ``viewseg-train --help``."""


def preset(name: str) -> TrainConfig:
    """A fresh copy of the named preset (``PRESETS``); ConfigError listing the names for an unknown one."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    return copy.deepcopy(PRESETS[name])


#: The config keys of :class:`~viewseg.trajectories.noise.CameraNoise`'s fields, for its errors.
_NOISE_KEYS = {"rotation_deg": "data.camera_noise_deg", "translation_m": "data.camera_noise_translation"}


def validate(cfg: TrainConfig) -> None:
    """Combinations a run cannot use; ConfigError naming the keys."""
    d, o, m = cfg.data, cfg.optim, cfg.model
    try:
        cls = run_config_class(cfg.method)
    except ValueError as e:
        raise ConfigError(f"method: {e}") from e
    expected = type(cls().model)
    if not isinstance(m, expected):
        raise ConfigError(f"model: method {cfg.method!r} takes a {expected.__name__}, got {type(m).__name__} "
                          f"(a run config of another method: the method comes with its preset, --preset)")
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
    if problem := CameraNoise.problem(d.camera_noise_deg, d.camera_noise_translation, names=_NOISE_KEYS):
        raise ConfigError(problem)
    if not 0.0 <= d.camera_noise_fraction <= 1.0:
        raise ConfigError(f"need 0 <= data.camera_noise_fraction <= 1 (got {d.camera_noise_fraction})")
    if o.steps < 0 or o.batch_size < 1 or o.lr <= 0:
        raise ConfigError(f"need optim.steps >= 0, optim.batch_size >= 1, optim.lr > 0 "
                          f"(got {o.steps}, {o.batch_size}, {o.lr})")
    if o.warmup_steps < 0 or not 0.0 <= o.final_lr_ratio <= 1.0 or o.lr_schedule not in LR_SCHEDULES:
        raise ConfigError(f"need optim.warmup_steps >= 0, 0 <= optim.final_lr_ratio <= 1 and optim.lr_schedule in "
                          f"{LR_SCHEDULES} (got {o.warmup_steps}, {o.final_lr_ratio}, {o.lr_schedule!r})")
    for name in ("log_every", "checkpoint_every"):
        if getattr(o, name) < 1:
            raise ConfigError(f"optim.{name} must be >= 1, got {getattr(o, name)}")
    for name in ("keep_every", "preview_every"):
        if getattr(o, name) < 0:
            raise ConfigError(f"optim.{name} must be >= 0, got {getattr(o, name)}")
    if cfg.cpu_threads < 0:
        raise ConfigError(f"cpu_threads must be >= 0, got {cfg.cpu_threads}")
    if cfg.amp_dtype not in AMP_DTYPES:
        raise ConfigError(f"amp_dtype must be one of {', '.join(AMP_DTYPES)}, got {cfg.amp_dtype!r}")
    from viewseg.model.runtime import DEVICE_NAMES, is_device_name

    if not is_device_name(cfg.device):
        raise ConfigError(f"device must be {DEVICE_NAMES}, got {cfg.device!r}")


def learning_rate(o: OptimConfig, step: int) -> float:
    """The learning rate of optimiser step ``step`` (0-based): a pure function of the step, so a resumed run
    continues the same schedule. Warm-up: ``lr * (step + 1) / warmup_steps`` for ``step < warmup_steps``; then
    constant ``lr``, or for ``cosine`` ``lr * (r + (1 - r) * (1 + cos(pi * p)) / 2)`` with r = final_lr_ratio and p
    the fraction of the post-warm-up steps done (0 at the first, 1 at ``steps``)."""
    if step < o.warmup_steps:
        return o.lr * (step + 1) / o.warmup_steps
    if o.lr_schedule == "constant":
        return o.lr
    span = max(o.steps - o.warmup_steps, 1)
    p = min((step - o.warmup_steps) / span, 1.0)
    r = o.final_lr_ratio
    return o.lr * (r + (1.0 - r) * 0.5 * (1.0 + math.cos(math.pi * p)))
