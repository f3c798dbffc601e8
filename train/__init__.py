"""The training stage: rendered data -> a method's weights (``viewseg-train``, ``viewseg-train-2d``).

One trainer for every method of :mod:`viewseg.model.registry`. Reads the data stage (:mod:`viewseg.data`).
Modules: :mod:`.config` (TrainConfig and its parts, presets, per-method run configs, retired keys),
:mod:`.batches` (pairs or single views, resumable), :mod:`.trainer` (the run, step by step: single process,
CUDA + AMP), :mod:`.noise` (noise-aware training), :mod:`.distributed` (DDP under torchrun), :mod:`.cli` (the
commands). Losses and checkpoints belong to the methods (:mod:`viewseg.model.losses`,
:mod:`viewseg.model.checkpoint`).
"""

from .config import CPU_SMALL, CPU_TINY, PAPER, PRESETS, DataConfig, OptimConfig, TrainConfig, preset
from .trainer import TrainResult, train

__all__ = ["CPU_SMALL", "CPU_TINY", "PAPER", "PRESETS", "DataConfig", "OptimConfig", "TrainConfig", "TrainResult",
           "preset", "train"]
