"""The official ViewSeg encoder in plain torch: detectron2's DeepLabV3+ on a ResNet-50 with the "deeplab" stem.

Backbone ``encoder="deeplab-r50"`` (:class:`~viewseg.model.encoder.SegmentationEncoder`), as the official code's
``build_resnet_deeplab_backbone`` + ``DeepLabV3PlusHead`` (detectron2 ``projects/DeepLab``) with the settings of
its ``add_hypersim_config``:

* stem: three 3x3 convolutions (3 -> 64 stride 2, 64 -> 64, 64 -> 128), each with batch norm and ReLU, then a 3x3
  max pool of stride 2 (stride 4 in all);
* res2 .. res5: 3, 4, 6, 3 bottleneck blocks (width 64, 128, 256, 512; x4 out), the stride in the 3x3 convolution
  (``STRIDE_IN_1X1 = False``); res3 and res4 start with stride 2; res5 keeps stride 16 and is dilated with the
  multi-grid (1, 2, 4) x 2 = dilations 2, 4, 8 of its three blocks;
* head (decoder only, no classifier): ASPP on res5 (1x1 + three 3x3 convolutions of dilation 6, 12, 18 + global
  image pooling, 256 channels each, concatenated and projected to 256, dropout 0.1 in training); res2 projected to
  48 channels; the ASPP output upsampled to res2's size (bilinear, ``align_corners=False``), concatenated after the
  projection, fused by two 3x3 convolutions -> (N, 256, H/4, W/4).

The bottleneck blocks are torchvision's (the building block of the other backbones' ResNets), so inside each
block the names are torchvision's (``conv1``, ``bn1``, ..., ``downsample.0/1``) where detectron2 writes
``conv1``, ``conv1.norm``, ..., ``shortcut``, ``shortcut.norm``; stages are named ``res2`` .. ``res5`` and the head
keeps detectron2's names (``res5.project_conv.convs.0``, ``res2.fuse_conv.1.norm``, ...), so that
:mod:`viewseg.model.official` maps a released state dict with a short table of renames.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torchvision.models.resnet import Bottleneck

#: Bottleneck blocks per stage (res2 .. res5) of a ResNet-50.
R50_BLOCKS = (3, 4, 6, 3)

#: Dilations of the three res5 blocks: RES5_DILATION 2 times the multi-grid (1, 2, 4).
RES5_DILATIONS = (2, 4, 8)

#: Output channels of the deeplab stem (``STEM_OUT_CHANNELS``).
STEM_CHANNELS = 128

#: ASPP dilations and dropout, res2's projection width (``ASPP_DILATIONS``, ``ASPP_DROPOUT``, ``PROJECT_CHANNELS``).
ASPP_DILATIONS = (6, 12, 18)
ASPP_DROPOUT = 0.1
RES2_PROJECT_CHANNELS = 48


class ConvNorm(nn.Conv2d):
    """A bias-free convolution with its batch norm as ``.norm`` and a ReLU (detectron2's ``Conv2d(norm=...,
    activation=F.relu)``, whose parameters are ``weight`` and ``norm.*``)."""

    def __init__(self, cin: int, cout: int, kernel_size: int, dilation: int = 1):
        super().__init__(cin, cout, kernel_size, padding=dilation * (kernel_size // 2), dilation=dilation, bias=False)
        self.norm = nn.BatchNorm2d(cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, cin, h, w) -> (N, cout, h, w)."""
        return F.relu(self.norm(super().forward(x)))


class DeepLabStem(nn.Module):
    """Three 3x3 convolutions + batch norm + ReLU, then a 3x3 max pool: (N, 3, H, W) -> (N, 128, H/4, W/4)."""

    def __init__(self, out_channels: int = STEM_CHANNELS):
        super().__init__()
        half = out_channels // 2
        self.conv1 = nn.Conv2d(3, half, 3, stride=2, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(half)
        self.conv2 = nn.Conv2d(half, half, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(half)
        self.conv3 = nn.Conv2d(half, out_channels, 3, padding=1, bias=False)
        self.bn3 = nn.BatchNorm2d(out_channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.bn1(self.conv1(x)))  # (N, 64, H/2, W/2)
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))  # (N, 128, H/2, W/2)
        return F.max_pool2d(x, kernel_size=3, stride=2, padding=1)  # (N, 128, H/4, W/4)


def _stage(inplanes: int, width: int, blocks: int, stride: int, dilations: tuple[int, ...]) -> nn.Sequential:
    """``blocks`` torchvision bottlenecks (out = 4 * width); the first has the stride and a projection shortcut."""
    out = width * Bottleneck.expansion
    shortcut = nn.Sequential(nn.Conv2d(inplanes, out, 1, stride=stride, bias=False), nn.BatchNorm2d(out))
    layers = [Bottleneck(inplanes, width, stride, shortcut, dilation=dilations[0])]
    layers += [Bottleneck(out, width, dilation=d) for d in dilations[1:]]
    return nn.Sequential(*layers)


class DeepLabResNet50(nn.Module):
    """The deeplab-stem ResNet-50 with a dilated, multi-grid res5 (output stride 16)."""

    def __init__(self):
        super().__init__()
        self.stem = DeepLabStem()
        self.res2 = _stage(STEM_CHANNELS, 64, R50_BLOCKS[0], 1, (1,) * R50_BLOCKS[0])
        self.res3 = _stage(256, 128, R50_BLOCKS[1], 2, (1,) * R50_BLOCKS[1])
        self.res4 = _stage(512, 256, R50_BLOCKS[2], 2, (1,) * R50_BLOCKS[2])
        self.res5 = _stage(1024, 512, R50_BLOCKS[3], 1, RES5_DILATIONS)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """(N, 3, H, W) normalised RGB -> ``{"res2": (N, 256, H/4, W/4), "res5": (N, 2048, H/16, W/16)}``."""
        res2 = self.res2(self.stem(x))
        return {"res2": res2, "res5": self.res5(self.res4(self.res3(res2)))}


class ASPP(nn.Module):
    """Atrous spatial pyramid pooling: ``convs`` = [1x1, 3x3 at each dilation, (global pool, 1x1 with bias)], each
    with ReLU (norm except the pooled one), concatenated and projected by ``project`` (1x1 + norm + ReLU)."""

    def __init__(self, cin: int, channels: int, dilations: tuple[int, ...] = ASPP_DILATIONS,
                 dropout: float = ASPP_DROPOUT):
        super().__init__()
        pool = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Conv2d(cin, channels, 1, bias=True))
        self.convs = nn.ModuleList([ConvNorm(cin, channels, 1), *(ConvNorm(cin, channels, 3, d) for d in dilations),
                                    pool])
        self.project = ConvNorm(channels * (len(dilations) + 2), channels, 1)
        self.dropout = dropout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, cin, h, w) -> (N, channels, h, w)."""
        branches = [conv(x) for conv in self.convs[:-1]]
        pooled = F.relu(self.convs[-1](x))  # (N, channels, 1, 1)
        branches.append(F.interpolate(pooled, size=x.shape[-2:], mode="bilinear", align_corners=False))
        y = self.project(torch.cat(branches, dim=1))  # (N, channels, h, w)
        return F.dropout(y, self.dropout, training=self.training) if self.dropout > 0 else y


class DeepLabV3PlusDecoder(nn.Module):
    """DeepLabV3+'s decoder without the classifier: ASPP on res5, fused with res2 projected to 48 channels.

    Parameters as detectron2's ``sem_seg_head.decoder``: ``res5.project_conv`` (the ASPP), ``res2.project_conv``,
    ``res2.fuse_conv.0`` / ``.1``.
    """

    def __init__(self, channels: int = 256, res2_channels: int = 256, res5_channels: int = 2048):
        super().__init__()
        self.res5 = nn.ModuleDict({"project_conv": ASPP(res5_channels, channels)})
        fuse = nn.Sequential(ConvNorm(RES2_PROJECT_CHANNELS + channels, channels, 3), ConvNorm(channels, channels, 3))
        self.res2 = nn.ModuleDict({"project_conv": ConvNorm(res2_channels, RES2_PROJECT_CHANNELS, 1),
                                   "fuse_conv": fuse})

    def forward(self, features: dict[str, torch.Tensor]) -> torch.Tensor:
        """``{"res2": (N, 256, H/4, W/4), "res5": (N, 2048, H/16, W/16)}`` -> (N, channels, H/4, W/4)."""
        y = self.res5["project_conv"](features["res5"])  # (N, C, H/16, W/16)
        low = self.res2["project_conv"](features["res2"])  # (N, 48, H/4, W/4)
        y = F.interpolate(y, size=low.shape[-2:], mode="bilinear", align_corners=False)
        return self.res2["fuse_conv"](torch.cat([low, y], dim=1))  # (N, C, H/4, W/4)
