"""The training stage: rendered data -> a method's weights (``viewseg-train``, ``viewseg-train-2d``).

One trainer for every method of :mod:`viewseg.model.registry`. Reads the data stage (:mod:`viewseg.data`).
Modules: :mod:`.config` (TrainConfig and its parts, presets, per-method run configs), :mod:`.batches` (pairs or
single views, resumable), :mod:`.trainer` (the loop: single process, CUDA + AMP, DDP under torchrun),
:mod:`.cli` (the commands). Losses and checkpoints belong to the methods (:mod:`viewseg.model.losses`,
:mod:`viewseg.model.checkpoint`).
"""

from .config import CPU_SMALL, CPU_TINY, PAPER, PRESETS, DataConfig, OptimConfig, TrainConfig, preset
from .trainer import TrainResult, train

__all__ = ["CPU_SMALL", "CPU_TINY", "PAPER", "PRESETS", "DataConfig", "OptimConfig", "TrainConfig", "TrainResult",
           "preset", "train"]
