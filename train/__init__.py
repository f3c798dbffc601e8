"""The training stage: rendered pairs -> ViewSeg model weights (``viewseg-train``).

Modules: :mod:`.data` (ViewSegDataset, PairSample, collate_pairs), :mod:`.losses` (viewseg_loss, LossTerms),
:mod:`.config` (TrainConfig and its parts, presets, YAML, ``--set`` overrides), :mod:`.checkpoint` (safetensors
checkpoints, exact resume, fine-tuning init), :mod:`.trainer` (the loop: single process, CUDA + AMP, DDP under
torchrun), :mod:`.cli` (the command).
"""

from .checkpoint import Checkpoint, CheckpointError, load_checkpoint, load_for_finetune, save_checkpoint
from .config import (
    CPU_SMALL,
    CPU_TINY,
    PAPER,
    PRESETS,
    ConfigError,
    DataConfig,
    OptimConfig,
    TrainConfig,
    apply_overrides,
    config_from_yaml,
    config_to_yaml,
    preset,
)
from .data import DatasetFolderError, PairSample, ViewSegDataset, collate_pairs
from .losses import SEMANTIC_WEIGHT, LossTerms, masked_cross_entropy, viewseg_loss
from .trainer import TrainResult, forward_loss, make_rays, train

__all__ = [
    "CPU_SMALL",
    "CPU_TINY",
    "PAPER",
    "PRESETS",
    "SEMANTIC_WEIGHT",
    "Checkpoint",
    "CheckpointError",
    "ConfigError",
    "DataConfig",
    "DatasetFolderError",
    "LossTerms",
    "OptimConfig",
    "PairSample",
    "TrainConfig",
    "TrainResult",
    "ViewSegDataset",
    "apply_overrides",
    "collate_pairs",
    "config_from_yaml",
    "config_to_yaml",
    "forward_loss",
    "load_checkpoint",
    "load_for_finetune",
    "make_rays",
    "masked_cross_entropy",
    "preset",
    "save_checkpoint",
    "train",
    "viewseg_loss",
]
