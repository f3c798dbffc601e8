"""The training stage's configuration: one dataclass per part, named presets, YAML and ``--set`` overrides.

``TrainConfig`` = ``model`` (:class:`viewseg.model.ModelConfig`) + ``data`` (:class:`DataConfig`) + ``optim``
(:class:`OptimConfig`) + run settings. A run folder keeps the resolved config as ``config.yaml``
(:func:`viewseg.core.config.config_to_yaml`); ``config_from_yaml(TrainConfig, text)`` reads it back with the same
type checks as the command line's ``--set section.field=value`` (:func:`viewseg.core.config.apply_overrides`).

Presets (:data:`PRESETS`, :func:`preset`): ``cpu-tiny`` (tests), ``cpu-small`` (a demo on 2 CPU cores),
``paper`` (the paper's setting, GPUs).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from dataclasses import dataclass, field
import yaml

from viewseg.core.config import ConfigError, config_from_dict
from viewseg.data.release import DEPTH_UNITS as RELEASE_DEPTH_UNITS, SPLITS as RELEASE_SPLITS
from viewseg.labelmaps import LABEL_SET_NAMES, get_label_set
from viewseg.model import ModelConfig
from viewseg.model.seg2d import Seg2DConfig
from viewseg.model.encoder import IMAGE_MULTIPLE

#: Autocast dtypes of ``TrainConfig.amp_dtype``.
AMP_DTYPES = ("auto", "bf16", "fp16")

#: ``OptimConfig.lr_schedule`` values.
LR_SCHEDULES = ("constant", "cosine")

#: ``DataConfig.camera_noise_source_rays`` values: where the source-view rays of a noisy training step start.
NOISE_SOURCE_RAYS = ("noisy", "exact")

#: Settings that act only on the training steps with perturbed source cameras: a run without source-camera noise
#: (``data.camera_noise_deg`` and ``data.camera_noise_translation`` 0) trains the same whatever their values (tested),
#: so a variant of noise-aware training made of them shares its clean-trained model with the recipe it changes
#: (``benchmarks/finetune_variants.py --noisy-variant``).
NOISY_STEP_KEYS = ("data.camera_noise_ramp_steps", "data.camera_noise_fraction", "data.camera_noise_source_rays",
                   "model.gate_target_weight", "model.gate_target_px")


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
    camera_noise_ramp_steps: int = 0
    """Noise curriculum: the bounds a and t grow linearly from 0 at step 0 to their full values at this step and
    stay there (0 = full noise from the first step). The paper uses full noise throughout; a ramp lets a fine-tuning
    learn the new rooms' objects from aligned features before it has to cope with misaligned ones."""
    camera_noise_fraction: float = 1.0
    """The fraction of training steps whose source cameras are perturbed (1 = every step, the paper). Each step is
    in or out by its own draw, seeded with ``optim.seed`` and the step, so a resumed run is exact; the other steps
    see exact cameras, from which the new rooms' objects are learnt with aligned features."""
    camera_noise_source_rays: str = field(default="noisy", metadata={"choices": NOISE_SOURCE_RAYS})
    """Where the source-view rays start on a noisy step: ``noisy``, from the perturbed cameras (as with real noisy
    poses, whose true values are unknown; the ray of source view v then meets view v's features exactly where its
    pixel is, whatever the noise), or ``exact``, from the true cameras while the features are still projected
    with the perturbed ones, so that every supervised ray meets misaligned features as the target's rays do and as
    at evaluation (a simulation may know the true poses)."""
    hflip: bool = False
    """Single-view training only (methods that train on views, e.g. seg2d): flip each view of a batch left-right
    (RGB, labels, depth) with probability 1/2, drawn with the step's batch generator so a resumed run is exact. Pair
    training (ViewSeg) rejects it: a mirrored view would need a mirrored camera. Measured 2026-12-21 on the quality
    benchmark's seed-0 rooms (README, "The 2D network's recipe"): at 1500 steps the oracle moves by -0.39 mIoU
    [-1.51, +0.97] and its depth L1 by -0.080 m; with 2500 steps +2.13 [+1.12, +3.15] mIoU, but ViewSeg initialised
    from that network is no better, so the benchmark does not use it."""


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
    zero_start_lr_scale: float = 1.0
    """Learning-rate multiplier for the layers that weigh and compare the source views, those that start at zero
    (:data:`viewseg.model.checkpoint.ZERO_START`: ``skip_gate``, ``skip_contrast``, ``lin_spread``), in every run
    whose model has them: their own Adam parameter group at ``lr x`` this on the same schedule. Adam moves a weight
    by at most about lr per step, so at 5e-4 a zero-started gate leaves zero by < 0.15 in a 300-step fine-tuning
    (README, "Fine-tuning variants"). 1 = one learning rate for all (one parameter group, as before); a run
    resumes only with the parameter groups it was saved with."""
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


@dataclass
class TrainConfig:
    """Everything a training run needs; saved as ``config.yaml`` in the run folder.

    ``model`` is the config of the method named by ``method`` (:mod:`viewseg.model.registry`): this class is
    ViewSeg's; :func:`run_config_class` gives every other method's (the same fields, ``model`` typed as that
    method's config)."""

    method: str = "viewseg"
    """The method to train (:data:`viewseg.model.registry.METHODS`): ``viewseg`` (pairs) or ``seg2d`` (the
    baselines' 2D network, single views)."""
    model: ModelConfig = field(default_factory=ModelConfig)
    """The method's config (ViewSeg: :class:`viewseg.model.ModelConfig`; seg2d: :class:`viewseg.model.seg2d.Seg2DConfig`)."""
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
    On by default: a fixed-seed 300-step run matched float32 within the run-to-run spread (README, "Training")."""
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

CPU_QUALITY = TrainConfig(
    model=ModelConfig(backbone="resnet34", num_classes=41, n_coarse=24, n_fine=24, density_activation="softplus",
                      freeze_encoder_bn=False, semantic_skip=True, semantic_skip_pool="learned"),
    data=DataConfig(width=128, height=96, rays_per_image=512, source_rays_per_image=64, camera_noise_fraction=0.25),
    optim=OptimConfig(lr=5e-4, steps=2000, warmup_steps=50, lr_schedule="cosine", final_lr_ratio=0.1,
                      log_every=10, checkpoint_every=100, keep_every=0, preview_every=500),
    preset="cpu-quality",
)
"""cpu-small changed to learn within a CPU budget (benchmarks/quality.py; the ablations in the README):

* start the encoder from a 2D segmentation run (``--init-encoder-from RUN`` of ``viewseg-train-2d``; the paper's
  DeepLabv3+ is pretrained on ADE20k, which cannot be downloaded here), and keep training its batch norms
  (``freeze_encoder_bn`` off, unlike the official code at batch size 1). Measured at 300 pre-training steps
  (README, "Ablations of cpu-quality"): freezing them cost 2.19 mIoU [1.62, 2.84] and IoU^T 17.7 -> 3.9, with depth
  unchanged (the 4 source views of a step are the batch norms' batch);
* softplus densities: with relu, rays whose raw densities all start negative render nothing and get no gradient
  (relu measured at 300 steps: -0.28 mIoU [-0.56, -0.03], +0.24 m depth L1);
* 512 target rays with 24 + 24 samples instead of 256 with 32 + 32: more supervised pixels per step (the rooms are
  small; 24 stratified samples over 0.1-20 m still bracket every surface for the fine pass). Measured at 300 steps:
  +0.17 mIoU [0.06, 0.27], depth unchanged, for 15-30% more time per step;
* the semantic skip (``model.semantic_skip``, not in the paper): the semantic logits of every point get the mean
  over source views of a linear 2D classifier of its sampled features, which ``--init-encoder-from`` copies from
  the 2D network's classifier, so the field starts from the lifted 2D labels (CloudSeg's idea) and learns where
  the surfaces are and what to correct. Measured 2026-12-20 (README, "Ablations of cpu-quality"): after 300
  pre-training steps +1.03 mIoU [0.38, 1.94], IoU^T 10.8 -> 15.7; fine-tuned 300 steps on top, 18.15 vs 13.93
  mIoU (+4.22 [3.34, 5.20]), depth unchanged (-0.012 m [-0.043, +0.020]): more than the 800 + 300 steps without it;
* the skip's views weighted by learned gates (``model.semantic_skip_pool=learned``; the mean starts them): a
  point's logits come mostly from the views that see it. Measured 2026-12-21 on the quality benchmark's seed-0
  rooms rebuilt on a 2-core Zen 4 VM (bf16 autocast; README, "Learned view weights for the semantic skip"), 300
  clean fine-tuning steps from a mean-pool pre-trained run, learned vs mean, three training seeds: +0.77 [+0.10,
  +1.51], +1.97 [+1.18, +2.80], +2.33 [+1.34, +3.34] mIoU (20.07 vs 18.38 on average), depth 0.006-0.026 m
  better; with the gates in pre-training too, +2.09 [+1.36, +3.00] and +2.08 [+1.28, +2.89] over the mean pool for
  seeds 0 and 1 (21.25, 19.19 mIoU; +1.32 [+0.56, +2.27] and +0.11 [-0.67, +0.81] over gates in fine-tuning only),
  so the preset has them in both. The one result against: the same 300 + 300 on the fp32 VM of the previous
  benchmark table gave 16.89 (one seed), below its mean-pool 18.15, while its gates in fine-tuning only gave 20.00;
* 50 warm-up steps, then a cosine decay to 0.1 x lr: the fresh implicit function on top of a pretrained encoder
  diverges less early and settles at the end of short runs. Measured at 300 pre-training steps (README,
  "Ablations of cpu-quality"): a trade, not a clear win: constant lr gave +0.89 mIoU and +0.078 m depth L1.
* noise-aware training (``--camera-noise-deg``) perturbs the source cameras on a quarter of the steps only
  (``data.camera_noise_fraction``; the paper: every step): the exact steps keep learning the new rooms' objects
  from aligned features. Measured 2026-12-21
  on the quality benchmark's seed-0 test pairs (README, "Noise on a fraction of the steps"), 300 fine-tuning steps
  with 10-deg noise after 300 pre-training steps, against the clean-trained model (12.37 mIoU with 10-deg noise,
  18.15 without): with noise on every step 11.37 / 14.49 (-1.00 [-1.96, -0.06] at 10 deg); on half of the steps
  12.80 / 17.67 (+0.43 [-0.03, +0.95]); on a quarter 12.70 / 18.96 (+0.33 [-0.09, +0.73] at 10 deg, and +0.81
  [+0.32, +1.30] without noise). A quarter equals a half under 10-deg
  noise (-0.10 [-0.47, +0.25]) and beats it without (+1.29 [+0.65, +1.92]). Casting the source-view rays from
  the true cameras (``data.camera_noise_source_rays=exact``, noise on every step) did not help: -0.14 [-0.80,
  +0.50] vs every-step noise at 10 deg, -1.06 [-1.92, -0.28] without noise. The same quarter recipe with
  ``optim.seed=1`` gave 12.08 at 10 deg (-0.29 [-1.18, +0.52] vs clean) and 17.03 without noise (-1.11 [-1.86,
  -0.25]); against every-step noise it is +2.54 [+1.57, +3.50] without noise but +0.71 [-0.09, +1.49] at 10 deg.
  Beating clean training, and a quarter over a half, are within one seed's spread (a quarter kept: seed 0
  favoured it). With the fine-tuning preset (600 steps of :data:`CPU_QUALITY_FINETUNE`, the benchmark's seed-0
  rooms, 2 threads, measured 2026-12-22) half of the steps lost to a quarter at both levels: 12.24 mIoU at 10 deg
  and 16.63 without noise, -1.35 [-1.90, -0.76] and -2.95 [-3.73, -2.39] against the quarter's 13.59 and 19.58
  (and -1.59 [-2.51, -0.70] against clean training at 10 deg).

Kept from the paper (measured 2026-12-20 at 300 pre-training steps, README "Ablations of cpu-quality"): the
sampling range 0.1-20 m (0.1-10 m, which still holds the deepest of the benchmark's rooms at 9.1 m and halves the
spacing of the coarse samples: +0.06 mIoU [-0.14, +0.26], depth +0.012 m [0.002, 0.023]: the depth error is not
the samples' spacing), the
semantic weight 0.04 (1.0 changed mIoU by -0.07 [-0.46, +0.38]) and the source-view rays (without them a step takes
44% less time, but mIoU is 2.35 [1.46, 3.27] lower and IoU^T 10.8 -> 3.7; the paper: -2.8; with 532 steps, more
time than the preset's 300, still 2.20 [1.37, 3.06] lower and depth 0.138 m worse), and no depth loss (the
paper's: in 300 fine-tuning steps from the benchmark's pre-trained model, measured 2026-12-21, a depth weight of
0.3 or 1.0 brought depth L1 from 0.657 to 0.481 or 0.447 m but cost 5.20 and 5.23 mIoU; README, "The 2D
network's recipe, and a depth loss in fine-tuning"; with ``semantic_weight`` raised to match, 0.3 / 0.3 and
1.0 / 1.0, depth L1 0.501 and 0.497 m for -0.20 [-0.85, +0.45] and -0.28 [-1.17, +0.48] mIoU, and 0.3 / 0.3 for
600 steps gained both: the fine-tuning preset :data:`CPU_QUALITY_FINETUNE`; README, "Noise robustness probed at
test time; the depth loss with a matching semantic weight").

Without ``--init-encoder-from`` the encoder starts from random weights: 2.74 mIoU and 0.27 m depth L1 worse at 300
steps (the same ablations, both runs with batch norms trained)."""

CPU_QUALITY_FINETUNE = dataclasses.replace(
    CPU_QUALITY, model=dataclasses.replace(CPU_QUALITY.model, depth_weight=0.3, semantic_weight=0.3),
    optim=dataclasses.replace(CPU_QUALITY.optim, steps=600), preset="cpu-quality-finetune")
"""cpu-quality for fine-tuning a cpu-quality run (``--init-from RUN``) on new rooms: the same model and schedule,
600 steps, and a depth loss (``model.depth_weight`` 0.3, which the paper does not have) with the semantic weight
raised to match (``model.semantic_weight`` 0.3 instead of the paper's 0.04), so that the depth term does not
crowd out the labels. Pre-training keeps cpu-quality (no depth loss: a depth weight of 0.1 there cost 3.0 mIoU
before and 4.26 after fine-tuning, measured with the semantic weight at 0.04).

Measured 2026-12-21 on the quality benchmark's rooms (2-core Zen 4 VM, bf16 autocast; README, "Noise robustness
probed at test time; the depth loss with a matching semantic weight"), fine-tuning the benchmark's cpu-quality
pre-trained run, against 300 steps of cpu-quality (seed 0: 21.25 mIoU, depth L1 0.657 m): a depth weight alone
trades labels for depth (0.1: -1.49 mIoU [-2.52, -0.60], 0.473 m; 0.3: -5.20, 0.481 m); with the semantic weight
matched, 0.3 / 0.3 gave 21.05 mIoU / 0.501 m at 300 steps and 22.55 / 0.402 m at 600 (+1.30 [+0.37, +2.46]; +1.10
[+0.58, +1.75] and -0.137 m over 600 steps of cpu-quality); on the rooms of seed 1, 16.40 / 0.389 m at 300 and
16.09 / 0.363 m at 600 steps, against 15.58 / 0.517 m for 300 steps of cpu-quality. The benchmark fine-tunes with
this preset (``benchmarks/quality.py --finetune-preset``); its seed-0 run (README, "Quality"), the same settings on
2 threads instead of 1, gave 20.86 mIoU / 0.417 m: -0.39 [-1.49, +0.79] mIoU and -0.240 m against 300 steps of
cpu-quality, and -1.69 [-2.31, -1.15] against the 1-thread run, a training spread as large as the gain; with
``optim.seed`` 1 and 2 (1 thread) 23.34 / 0.421 m and 22.88 / 0.381 m: four runs span 20.86-23.34 mIoU (mean
22.41) and 0.381-0.421 m (mean 0.405). In the benchmark with ``--train-seeds 3`` (2 threads, measured 2026-12-22)
seeds 1 and 2 gave 23.33 / 0.405 m and 22.69 / 0.380 m: the three runs average 22.29 mIoU and 0.401 m, +2.87
[+1.21, +4.53] over CloudSeg with the runs in the interval. What the preset surely buys is depth."""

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

# ---------------------------------------------------------------------------------------------- other methods


@functools.cache
def run_config_class(method: str) -> type:
    """The run config of ``method``: :class:`TrainConfig` with ``model`` typed as the method's config class."""
    from viewseg.model.registry import method_class

    mcls = method_class(method).config_cls
    if mcls is ModelConfig:
        return TrainConfig
    return dataclasses.make_dataclass(f"{mcls.__name__}Run", [("model", mcls, field(default_factory=mcls))],
                                      bases=(TrainConfig,))


def run_config_from_dict(d: dict):
    """A run config from a mapping (config.yaml, a checkpoint's config), typed by its ``method``."""
    from viewseg.model.registry import UnknownMethodError

    if not isinstance(d, dict):
        raise ConfigError(f"a config must be a mapping, got {type(d).__name__}")
    try:
        cls = run_config_class(d.get("method", "viewseg"))
    except UnknownMethodError as e:
        raise ConfigError(f"method: {e}") from e
    return config_from_dict(cls, d)


def run_config_from_yaml(text: str):
    """Inverse of :func:`viewseg.core.config.config_to_yaml` for a run config of any method."""
    return run_config_from_dict(yaml.safe_load(text))


SEG2D = run_config_class("seg2d")(
    method="seg2d", model=Seg2DConfig(backbone="resnet34", num_classes=41),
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


def validate(cfg: TrainConfig) -> None:
    """Combinations a run cannot use; ConfigError naming the keys."""
    d, o, m = cfg.data, cfg.optim, cfg.model
    try:
        cls = run_config_class(cfg.method)
    except ValueError as e:
        raise ConfigError(f"method: {e}") from e
    expected = type(cls().model)
    if not isinstance(m, expected):
        raise ConfigError(f"model: method {cfg.method!r} takes a {expected.__name__}, got "
                          f"{type(m).__name__} (choose the method with --method or a preset, before --set)")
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
    if d.camera_noise_ramp_steps < 0:
        raise ConfigError(f"need data.camera_noise_ramp_steps >= 0 (got {d.camera_noise_ramp_steps})")
    if not 0.0 <= d.camera_noise_fraction <= 1.0:
        raise ConfigError(f"need 0 <= data.camera_noise_fraction <= 1 (got {d.camera_noise_fraction})")
    if d.camera_noise_source_rays not in NOISE_SOURCE_RAYS:
        raise ConfigError(f"data.camera_noise_source_rays: {d.camera_noise_source_rays!r} is not one of "
                          f"{', '.join(NOISE_SOURCE_RAYS)}")
    if d.hflip:
        from viewseg.model.registry import method_class

        if method_class(cfg.method).trains_on != "views":
            raise ConfigError(f"data.hflip: method {cfg.method!r} trains on source-target pairs, whose cameras a "
                              f"flip would not match; hflip is for single-view training (method seg2d)")
    if o.steps < 0 or o.batch_size < 1 or o.lr <= 0:
        raise ConfigError(f"need optim.steps >= 0, optim.batch_size >= 1, optim.lr > 0 "
                          f"(got {o.steps}, {o.batch_size}, {o.lr})")
    if o.zero_start_lr_scale <= 0:
        raise ConfigError(f"need optim.zero_start_lr_scale > 0 (got {o.zero_start_lr_scale})")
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
