"""Noise-aware training (``data.camera_noise_deg`` > 0): the source cameras of a step perturbed as in the
paper's noisy-camera experiment.

Before a noisy step every source camera of the batch is perturbed as in :mod:`viewseg.trajectories.noise`, with
a key made of the step, the process rank and the item (:func:`noisy_sources`), so the noise is fresh at every
step, the same in a resumed run, and independent of the data order. The model then only knows the noisy poses:
features are projected with them and the source-view rays start from them (as with real noisy poses, whose true
values are unknown); the target camera stays exact. ``data.camera_noise_fraction`` perturbs only that fraction
of the steps (:func:`noisy_step`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from viewseg.data.pairs import PairSample
from viewseg.trajectories.noise import CameraNoise, perturb_batch

from .config import TrainConfig


def camera_noise(cfg: TrainConfig, step: int | None = None) -> CameraNoise | None:
    """The training run's source-camera noise at optimiser step ``step`` (0-based; None = the run's setting),
    seeded with ``optim.seed``, or None without noise. With ``data.camera_noise_fraction`` < 1, the steps that
    :func:`noisy_step` leaves out are exact (None)."""
    d = cfg.data
    if d.camera_noise_deg <= 0 and d.camera_noise_translation <= 0:
        return None
    if step is not None and not noisy_step(cfg, step):
        return None
    return CameraNoise(d.camera_noise_deg, d.camera_noise_translation, cfg.optim.seed)


def noisy_step(cfg: TrainConfig, step: int) -> bool:
    """Whether optimiser step ``step`` (0-based) is one of the ``data.camera_noise_fraction`` of steps with
    perturbed source cameras: a uniform draw seeded with ``(optim.seed, step)``, the same on every process and in a
    resumed run. Always True at fraction 1, never at 0."""
    f = cfg.data.camera_noise_fraction
    if f >= 1.0 or f <= 0.0:
        return f >= 1.0
    return bool(np.random.default_rng([int(cfg.optim.seed), int(step), 0x6E6F6973]).random() < f)


def noisy_sources(batch: PairSample, noise: CameraNoise, step: int, rank: int = 0) -> PairSample:
    """The batch with perturbed source cameras for optimiser step ``step`` (0-based) of process ``rank``: item b
    uses the key ``("train", step, rank, b)``; ``batch.src_c2w`` (B, V, 4, 4) is replaced, nothing else."""
    keys = [("train", int(step), int(rank), b) for b in range(batch.src_c2w.shape[0])]
    return dataclasses.replace(batch, src_c2w=perturb_batch(batch.src_c2w, noise, keys))  # (B, V, 4, 4)


def noise_description(d) -> str:
    """The training log's words for the noise settings of DataConfig ``d`` ("" without noise)."""
    if not (d.camera_noise_deg or d.camera_noise_translation):
        return ""
    return (f", source-camera noise {d.camera_noise_deg:g} deg / {d.camera_noise_translation:g} m"
            + (f" on {100 * d.camera_noise_fraction:g}% of the steps" if d.camera_noise_fraction < 1 else ""))
