"""Typed inputs and outputs of the model stage (dimension letters: see :mod:`viewseg.model`).

All tensors are float32 unless stated; frames follow :mod:`viewseg.core.camera` (Replica Z-up world in
metres, OpenCV camera axes, pixel-corner convention, planar depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class Rays:
    """A batch of rays, world frame.

    ``origins`` (B, R, 3): ray origins (camera centres), metres.
    ``dirs`` (B, R, 3): directions scaled so that their component along the optical axis of the camera they come
    from is 1 (NOT unit length): the point ``origins + t * dirs`` has planar depth ``t`` metres in that camera, so the
    sample parameter ``t``, ``near``/``far`` and the rendered depth are all planar z-depth.

    Rays of different cameras (target and source views) may be mixed in one batch: each ray carries its own origin.
    """

    origins: torch.Tensor
    dirs: torch.Tensor

    def __post_init__(self) -> None:
        if self.origins.shape != self.dirs.shape or self.origins.ndim != 3 or self.origins.shape[-1] != 3:
            raise ValueError(
                f"Rays need origins and dirs of the same shape (B, R, 3), got {tuple(self.origins.shape)} "
                f"and {tuple(self.dirs.shape)}"
            )

    @property
    def batch_size(self) -> int:
        return self.origins.shape[0]

    @property
    def num_rays(self) -> int:
        return self.origins.shape[1]

    def slice(self, start: int, stop: int) -> "Rays":
        """Rays ``start:stop`` of every batch element (for chunked rendering)."""
        return Rays(self.origins[:, start:stop], self.dirs[:, start:stop])

    def to(self, device: torch.device | str) -> "Rays":
        return Rays(self.origins.to(device), self.dirs.to(device))

    @staticmethod
    def cat(rays: list["Rays"]) -> "Rays":
        """Concatenate along the ray dimension R (e.g. target rays then source-view rays)."""
        return Rays(torch.cat([r.origins for r in rays], dim=1), torch.cat([r.dirs for r in rays], dim=1))


@dataclass
class SourceFeatures:
    """Encoded source views.

    ``features`` (B, V, C, H/4, W/4): the DeepLabv3+ stride-4 feature map of each source view; it covers the same
    image extent as the (H, W) input (H, W divisible by 16), so feature pixel (i, j) is centred at image
    (u, v) = (4 j + 2, 4 i + 2).
    ``image_size`` (H, W): the encoder's input size in pixels; source intrinsics must be given at this resolution.
    """

    features: torch.Tensor
    image_size: tuple[int, int]


@dataclass
class PointOutputs:
    """The implicit function at S samples of B x R rays (before volume rendering).

    ``rgb`` (B, R, S, 3) in [0, 1]; ``sigma`` (B, R, S) density >= 0 in 1/metre; ``semantic_logits`` (B, R, S, K).
    """

    rgb: torch.Tensor
    sigma: torch.Tensor
    semantic_logits: torch.Tensor


@dataclass
class RayOutputs:
    """One rendering pass (coarse or fine) over B x R rays with S samples each.

    ``rgb`` (B, R, 3): rendered colour in [0, 1] (no background colour: rays with ``acc < 1`` are darker).
    ``semantic_logits`` (B, R, K): volume-rendered raw logits (``sum_s w_s * logits_s``); feed to cross-entropy.
    ``depth`` (B, R): ``sum_s w_s * t_s``, planar z-depth in metres because ``t`` is planar (see :class:`Rays`);
    this fixes the official code, which rendered distance along unit rays and compared it with planar depth.
    ``weights`` (B, R, S): rendering weights ``w_s = alpha_s * prod_{s' < s} (1 - alpha_s')``.
    ``t_vals`` (B, R, S): sample parameters (planar depth, metres), sorted along S.
    ``acc`` (B, R): accumulated opacity ``sum_s w_s`` in [0, 1].
    """

    rgb: torch.Tensor
    semantic_logits: torch.Tensor
    depth: torch.Tensor
    weights: torch.Tensor
    t_vals: torch.Tensor
    acc: torch.Tensor


@dataclass
class RenderResult:
    """Coarse pass and, when ``n_fine > 0``, the fine pass (S = n_coarse + n_fine samples) over the same rays."""

    coarse: RayOutputs
    fine: RayOutputs | None

    @property
    def final(self) -> RayOutputs:
        """The fine pass when there is one, else the coarse pass: what evaluation should use."""
        return self.fine if self.fine is not None else self.coarse


@dataclass
class ImageResult:
    """A full target image rendered by :func:`viewseg.model.render_image` (final pass, on the model's device).

    ``semantic`` (H, W) int64: argmax class id per pixel.
    ``semantic_logits`` (H, W, K): volume-rendered logits (softmax them for probabilities).
    ``depth`` (H, W): planar z-depth, metres.
    ``rgb`` (H, W, 3): colour in [0, 1].
    ``acc`` (H, W): accumulated opacity in [0, 1].
    ``points_evaluated``: implicit-function evaluations of the fast path (None on the exact path, which evaluates
    every sample: H * W * (2 n_coarse + n_fine) with a fine pass).
    """

    semantic: torch.Tensor
    semantic_logits: torch.Tensor
    depth: torch.Tensor
    rgb: torch.Tensor
    acc: torch.Tensor
    points_evaluated: int | None = None
