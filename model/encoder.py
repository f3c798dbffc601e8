"""The 2D semantic segmentation module: DeepLabv3+ without its classifier.

Each source RGB view (H, W divisible by 16) becomes a (C = 256, H/4, W/4) feature map: the output of the DeepLabv3+
decoder, i.e. the penultimate layer of the segmentation network (paper Sec. 3.1). Input normalisation with the
ImageNet mean/std happens here. Backbones ``resnet18/34/50`` are segmentation_models_pytorch's DeepLabV3Plus;
``deeplab-r50`` is the official ViewSeg encoder (detectron2's DeepLabV3+ with the deeplab stem,
:mod:`viewseg.model.deeplab`), the one released checkpoints hold (:mod:`viewseg.model.official`).
"""

from __future__ import annotations

import os
import pickle
import re
import warnings
from pathlib import Path

import torch
from torch import nn

from viewseg.model.config import weights_problem

#: ImageNet statistics (RGB, images in [0, 1]) used by every torchvision / smp backbone.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)

#: H and W of every encoder input (source view) must be multiples of this: the DeepLabv3+ encoder's output stride.
IMAGE_MULTIPLE = 16

#: The feature map's stride relative to the input image.
FEATURE_STRIDE = 4

#: The backbone name of the official ViewSeg encoder (:mod:`viewseg.model.deeplab`).
DEEPLAB_R50 = "deeplab-r50"


class SegmentationEncoder(nn.Module):
    """DeepLabv3+ on a ResNet backbone, returning the decoder's stride-4 feature map (segmentation head dropped)."""

    def __init__(self, backbone: str, feature_dim: int, weights: str | None = None):
        """
        Args:
            backbone: smp encoder name (``resnet18``, ``resnet34``, ``resnet50``) or ``deeplab-r50``.
            feature_dim: C, the decoder's output channels.
            weights: None, ``"imagenet"`` (smp backbones only) or a local state-dict file (see
                :class:`~viewseg.model.ModelConfig`).
        """
        super().__init__()
        self.backbone = backbone
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        if backbone == DEEPLAB_R50:
            problem = weights_problem(backbone, weights)
            if problem:
                raise WeightsFileError(problem)
            from viewseg.model.deeplab import DeepLabResNet50, DeepLabV3PlusDecoder

            self.encoder = DeepLabResNet50()
            self.decoder = DeepLabV3PlusDecoder(feature_dim)
            if weights is not None:
                load_backbone_weights(self.encoder, weights, backbone)
            return
        import segmentation_models_pytorch as smp  # 5 s import: only when a model is built

        download = weights == "imagenet"
        try:
            net = smp.DeepLabV3Plus(
                encoder_name=backbone,
                encoder_weights="imagenet" if download else None,
                decoder_channels=feature_dim,
                classes=1,
            )
        except Exception as err:  # noqa: BLE001 - any download failure (offline, hub error) gets one clear message
            if not download:
                raise
            raise WeightsFileError(
                f"could not download the ImageNet weights of backbone {backbone!r} through segmentation_models_pytorch "
                f"(Hugging Face Hub repo smp-hub/{backbone}.imagenet): {type(err).__name__}: {err}. If this machine is "
                f"offline, save a torchvision {backbone} state dict to a file and set encoder_weights to its path."
            ) from err
        self.encoder = net.encoder
        self.decoder = net.decoder  # segmentation_head is dropped: we use the penultimate features
        if weights is not None and not download:
            load_backbone_weights(self.encoder, weights, backbone)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) RGB in [0, 1], H and W divisible by 16 -> (N, C, H/4, W/4) features."""
        h, w = images.shape[-2:]
        if h % IMAGE_MULTIPLE or w % IMAGE_MULTIPLE:
            raise ValueError(
                f"source image height and width must be divisible by {IMAGE_MULTIPLE} (the DeepLabv3+ encoder's output "
                f"stride), got {h}x{w} (H x W); resize or crop the source views, scaling the intrinsics to match"
            )
        if self.training and images.shape[0] < 2 and self.backbone != DEEPLAB_R50:
            raise ValueError(
                "encoding needs at least 2 images (B * V >= 2) in training mode: DeepLabv3+'s ASPP image-pooling "
                "branch has a BatchNorm over a 1x1 map; use model.eval() for a single view"
            )
        x = (images - self.mean) / self.std
        return self.decoder(self.encoder(x))  # smp >= 0.5: a list of features; deeplab-r50: a dict


class WeightsFileError(ValueError):
    """A local encoder weights file (``encoder_weights=FILE``) that is missing, unreadable, refused (a pickle that
    would run code), not a state dict of finite tensors, or not of the backbone; the message names the file. Also
    ``encoder_weights=imagenet`` when the download fails (offline machine, hub error)."""


#: What :func:`read_weights_file` tells the user to do with a file it refuses.
RESAVE_ADVICE = "save a state dict of tensors (torch.save(model.state_dict(), FILE) or safetensors)"


def read_weights_file(path: Path, advice: str = RESAVE_ADVICE):
    """The content of a ``.safetensors`` file or a ``torch.save`` file, read without running code from the file
    (``torch.load(weights_only=True)``: tensors and plain containers only). :class:`WeightsFileError` names the
    file and why it cannot be read; a refused pickle's message ends with ``advice``."""
    if path.suffix == ".safetensors":
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            return load_file(str(path), device="cpu")
        except (SafetensorError, OSError) as err:
            raise WeightsFileError(f"{path}: not a readable safetensors file ({err})") from None
    try:
        with warnings.catch_warnings():  # torch warns about pickle protocols of files it then refuses
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        called = re.search(r"GLOBAL (\S+)", str(err))
        rule = "weights are read as tensors only, nothing in the file is run"
        if called:
            raise WeightsFileError(
                f"{path}: refused: the file is a pickle that calls {called.group(1)} when loaded ({rule}); "
                f"{advice}") from None
        raise WeightsFileError(f"{path}: not a torch.save state dict of tensors: its pickle data is unreadable or "
                               f"holds other objects ({rule})") from None
    except Exception as err:  # noqa: BLE001 - torch.load's errors on a damaged file are of many types
        first = str(err).strip().splitlines()[0][:160] if str(err).strip() else ""
        raise WeightsFileError(f"{path}: not a readable torch.save or safetensors weights file "
                               f"({type(err).__name__}{': ' + first if first else ''})") from None


def load_backbone_weights(encoder: nn.Module, path: str | os.PathLike, backbone: str) -> None:
    """Load a local ResNet state dict into an smp ResNet encoder (strict: every backbone tensor must be present).

    Accepts torchvision ``resnetXX().state_dict()`` files (``fc.*`` is ignored), smp encoder state dicts, and full
    smp model state dicts (``encoder.`` prefix stripped; other prefixes ignored); ``.safetensors`` or ``torch.save``
    (read with ``weights_only=True``: a file whose pickle would run code is refused). :class:`WeightsFileError`
    names the file and the problem (missing, unreadable, refused, NaN/inf values, not of ``backbone``).
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsFileError(
            f"{path}: encoder_weights is neither null, 'imagenet' nor an existing file (expected a {backbone} "
            f"state dict)"
        )
    state = read_weights_file(path)
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise WeightsFileError(f"{path}: expected a state dict (a dict of tensors), got {type(state).__name__}")
    if any(k.startswith("encoder.") for k in state):  # a whole smp model: keep its encoder
        state = {k[len("encoder.") :]: v for k, v in state.items() if k.startswith("encoder.")}
    state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    for name, t in state.items():
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise WeightsFileError(f"{path}: tensor {name!r} has {int((~torch.isfinite(t)).sum())} NaN/inf values")
    try:
        result = nn.Module.load_state_dict(encoder, state, strict=False)
    except RuntimeError as err:  # shape mismatch, e.g. a resnet50 file for a resnet18 backbone
        lines = [ln.strip() for ln in str(err).splitlines() if "size mismatch" in ln] or [str(err).splitlines()[0]]
        raise WeightsFileError(f"{path}: tensors do not fit backbone {backbone!r}: {lines[0]}") from None
    if result.missing_keys or result.unexpected_keys:
        raise WeightsFileError(
            f"{path}: not a {backbone} state dict: {len(result.missing_keys)} missing keys "
            f"(e.g. {result.missing_keys[:3]}), {len(result.unexpected_keys)} unexpected keys "
            f"(e.g. {result.unexpected_keys[:3]})"
        )
