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

from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from viewseg.labelmaps import IGNORE_INDEX
from viewseg.model.checkpoint import load_encoder_state
from viewseg.model.config import BACKBONES
from viewseg.model.encoder import SegmentationEncoder
from viewseg.model.method import Method, TargetPrediction


@dataclass
class Seg2DConfig:
    """The 2D segmentation + depth network."""

    backbone: str = field(default="resnet34", metadata={"choices": BACKBONES})
    """smp ResNet encoder (DeepLabv3+)."""
    num_classes: int = 41
    """Logits per pixel (nyu40: 41, ids 0..40)."""
    feature_dim: int = 256
    """DeepLabv3+ decoder channels."""
    encoder_weights: str | None = None
    """None (random; the text "none" too), "imagenet" (downloads through smp) or a local state-dict file."""
    depth_weight: float = 1.0
    """Weight of the depth L1 term of the training loss (:func:`seg2d_loss`)."""

    def __post_init__(self) -> None:
        if self.encoder_weights == "none":  # the command line's word for no pretrained weights
            self.encoder_weights = None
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


@dataclass
class Seg2DLoss:
    """The 2D network's training loss: ``total = ce + depth_weight * depth_l1``."""

    total: torch.Tensor
    """0-dim tensor with the graph."""
    ce: float
    """Cross-entropy over the non-ignored pixels (0 when every pixel is ignored)."""
    depth_l1: float
    """Mean |depth - true depth| over the pixels with true depth > 0, metres."""

    def as_dict(self) -> dict[str, float]:
        return {"total": float(self.total.detach()), "ce": self.ce, "depth_l1": self.depth_l1}


def seg2d_loss(out: Seg2DOutput, sem: torch.Tensor, depth: torch.Tensor, depth_weight: float) -> Seg2DLoss:
    """CE (ignore 255; 0 when every pixel is ignored) + depth_weight * L1 on pixels with true depth > 0."""
    valid = sem != IGNORE_INDEX
    ce = F.cross_entropy(out.logits, sem, ignore_index=IGNORE_INDEX) if valid.any() else out.logits.sum() * 0
    hit = depth > 0
    l1 = (out.depth[hit] - depth[hit]).abs().mean() if hit.any() else out.depth.sum() * 0
    return Seg2DLoss(ce + depth_weight * l1, float(ce.detach()), float(l1.detach()))


class Seg2DNet(nn.Module, Method):
    """DeepLabv3+ features -> class logits and metric depth, upsampled to the input size.

    As a method (:mod:`viewseg.model.method`) it trains on single views, and predicts a target view from the
    target's own image at the source resolution (``sample.tgt_rgb_src``), resized to the evaluation's (nearest):
    the paper's target-view oracle, which sees what ViewSeg never does.
    """

    config_cls = Seg2DConfig
    trains_on = "views"
    reseed_per_rank = False

    def __init__(self, cfg: Seg2DConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = SegmentationEncoder(cfg.backbone, cfg.feature_dim, cfg.encoder_weights)
        self.classifier = nn.Conv2d(cfg.feature_dim, cfg.num_classes, kernel_size=1)
        self.depth_head = nn.Conv2d(cfg.feature_dim, 1, kernel_size=1)
        nn.init.constant_(self.depth_head.bias, 1.0)  # softplus(1) = 1.3 m: a room-scale start

    @property
    def num_classes(self) -> int:
        """``model.num_classes``."""
        return self.cfg.num_classes

    def init_encoder_from(self, ckpt, log=print) -> int:
        """The checkpoint's ``encoder.*`` weights (:func:`~viewseg.model.checkpoint.load_encoder_state`)."""
        return load_encoder_state(self.encoder, ckpt, log)

    def forward(self, images: torch.Tensor) -> Seg2DOutput:
        """(N, 3, H, W) RGB in [0, 1], H and W divisible by 16 -> :class:`Seg2DOutput` at (H, W)."""
        h, w = images.shape[-2:]
        feats = self.encoder(images)  # (N, C, H/4, W/4)
        logits = F.interpolate(self.classifier(feats), size=(h, w), mode="bilinear", align_corners=False)
        depth = F.interpolate(F.softplus(self.depth_head(feats)), size=(h, w), mode="bilinear", align_corners=False)
        return Seg2DOutput(logits, depth[:, 0])  # (N, K, H, W), (N, H, W)

    def loss(self, batch) -> Seg2DLoss:
        """:func:`seg2d_loss` of a :class:`viewseg.data.views.ViewBatch`."""
        return seg2d_loss(self(batch.rgb), batch.semantic, batch.depth, self.cfg.depth_weight)

    def predict(self, sample, src_c2w: torch.Tensor, height: int, width: int) -> TargetPrediction:
        """The oracle: the network on the true target RGB at its own (source) resolution, resized (nearest)."""
        device = next(self.parameters()).device
        out = self.segment(sample.tgt_rgb_src[None].to(device))
        sem = F.interpolate(out.semantic[:, None].float(), size=(height, width), mode="nearest-exact")[0, 0]
        depth = F.interpolate(out.depth[:, None].float(), size=(height, width), mode="nearest-exact")[0, 0]
        return TargetPrediction(sem.long().cpu().numpy(), depth.cpu().numpy())

    @torch.no_grad()
    def segment(self, images: torch.Tensor) -> Seg2DOutput:
        """Eval-mode prediction (restores the previous mode)."""
        was = self.training
        self.eval()
        try:
            return self(images)
        finally:
            self.train(was)
