"""The 2D network of the baselines: the ViewSeg encoder (DeepLabv3+) with a classifier and a depth head.

Used by the CloudSeg-style baseline (semantics and depth of each *source* view, lifted to 3D) and by the target-view
oracle (applied to the true *target* RGB, which ViewSeg never sees). It is the same DeepLabv3+ as the source encoder
(:class:`~viewseg.model.encoder.SegmentationEncoder`, 256-d stride-4 features) followed by two 1x1 convolutions:

    logits = conv_K(features)             (N, K, H/4, W/4) -> bilinear x4 -> (N, K, H, W)
    depth  = softplus(conv_1(features))   (N, 1, H/4, W/4) -> bilinear x4 -> (N, H, W) metres, > 0

The paper's oracle and CloudSeg use a separate monocular depth network (Yin et al. 2021) with a scale/shift
alignment; here the depth head is trained on the same rendered views with metric depth, so no alignment is applied.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from viewseg.model.encoder import SegmentationEncoder


@dataclass
class Seg2DConfig:
    """The 2D segmentation + depth network."""

    backbone: str = "resnet34"
    """smp ResNet encoder: resnet18, resnet34 or resnet50."""
    num_classes: int = 41
    """Logits per pixel (nyu40: 41, ids 0..40)."""
    feature_dim: int = 256
    """DeepLabv3+ decoder channels."""
    encoder_weights: str | None = None
    """None (random), "imagenet" (downloads through smp) or a local state-dict file."""

    def __post_init__(self) -> None:
        if self.num_classes < 1 or self.feature_dim < 1:
            raise ValueError(f"need num_classes >= 1 and feature_dim >= 1, got {self.num_classes}, {self.feature_dim}")


@dataclass
class Seg2DOutput:
    """Per-pixel predictions at the input resolution."""

    logits: torch.Tensor
    """(N, K, H, W) class scores."""
    depth: torch.Tensor
    """(N, H, W) planar depth in metres (> 0)."""

    @property
    def semantic(self) -> torch.Tensor:
        """(N, H, W) int64 argmax class ids."""
        return self.logits.argmax(dim=1)


class Seg2DNet(nn.Module):
    """DeepLabv3+ features -> class logits and metric depth, upsampled to the input size."""

    def __init__(self, cfg: Seg2DConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = SegmentationEncoder(cfg.backbone, cfg.feature_dim, cfg.encoder_weights)
        self.classifier = nn.Conv2d(cfg.feature_dim, cfg.num_classes, kernel_size=1)
        self.depth_head = nn.Conv2d(cfg.feature_dim, 1, kernel_size=1)
        nn.init.constant_(self.depth_head.bias, 1.0)  # softplus(1) = 1.3 m: a room-scale start

    def forward(self, images: torch.Tensor) -> Seg2DOutput:
        """(N, 3, H, W) RGB in [0, 1], H and W divisible by 16 -> :class:`Seg2DOutput` at (H, W)."""
        h, w = images.shape[-2:]
        feats = self.encoder(images)  # (N, C, H/4, W/4)
        logits = F.interpolate(self.classifier(feats), size=(h, w), mode="bilinear", align_corners=False)
        depth = F.interpolate(F.softplus(self.depth_head(feats)), size=(h, w), mode="bilinear", align_corners=False)
        return Seg2DOutput(logits, depth[:, 0])  # (N, K, H, W), (N, H, W)

    @torch.no_grad()
    def predict(self, images: torch.Tensor) -> Seg2DOutput:
        """Eval-mode prediction (restores the previous mode)."""
        was = self.training
        self.eval()
        try:
            return self(images)
        finally:
            self.train(was)
