"""Positional encoding of points (and the raw viewing direction) as the official ViewSeg code.

gamma(x) = [sin(2^k x_i) for i, k], [cos(2^k x_i) for i, k], x      (k = 0 .. F-1, no pi factor)

Layout as PyTorch3D's ``HarmonicEmbedding(include_input=True)``: within the sin and cos blocks the index runs over
the frequencies fastest (x_0 at all frequencies, then x_1, ...). With F = 10 that is 3 * 2 * 10 + 3 = 63 channels;
the raw unit viewing direction appended by :func:`point_encoding` makes the implicit function's d_in = 66.

``model.gravity_cues`` (:func:`gravity_encoding`) appends, per source view j, three quantities that a rotation of the
source camera does not change, encoded the same way with :data:`GRAVITY_FREQS` frequencies: the point's height above
camera j's centre (world Z, the world being Z-up, :mod:`viewseg.core.camera`), its horizontal distance from that
centre, and the world Z of the target ray's unit direction. Camera j's frame tilts with a perturbed rotation
(:mod:`viewseg.trajectories.noise`); its centre and the target ray do not.
"""

from __future__ import annotations

import torch


def positional_encoding(x: torch.Tensor, num_freqs: int) -> torch.Tensor:
    """(..., D) -> (..., D * (2 * num_freqs + 1)): [sin(2^k x), cos(2^k x), x]."""
    freqs = 2.0 ** torch.arange(num_freqs, dtype=x.dtype, device=x.device)  # (F,)
    phase = (x[..., None] * freqs).flatten(-2)  # (..., D * F)
    return torch.cat([torch.sin(phase), torch.cos(phase), x], dim=-1)


def encoding_dim(num_freqs: int, use_viewdirs: bool) -> int:
    """d_in of the implicit function: 3 (2 F + 1) for the point, + 3 for the raw viewing direction."""
    return 3 * (2 * num_freqs + 1) + (3 if use_viewdirs else 0)


def point_encoding(points_cam: torch.Tensor, viewdirs_cam: torch.Tensor | None, num_freqs: int) -> torch.Tensor:
    """Input of the implicit function for points in one source camera's frame.

    Args:
        points_cam: (..., 3) points in the source camera frame (OpenCV axes, metres).
        viewdirs_cam: (..., 3) unit viewing directions in the same frame, or None (``use_viewdirs=False``).
    Returns:
        (..., encoding_dim(num_freqs, viewdirs_cam is not None))
    """
    enc = positional_encoding(points_cam, num_freqs)
    if viewdirs_cam is None:
        return enc
    return torch.cat([enc, viewdirs_cam.expand_as(points_cam)], dim=-1)


#: Frequencies of :func:`gravity_encoding` (2^0 .. 2^3 rad per metre: periods from 6.3 m down to 0.8 m).
GRAVITY_FREQS = 4
#: Channels of :func:`gravity_encoding`: 3 quantities x (2 * GRAVITY_FREQS + 1).
GRAVITY_DIM = 3 * (2 * GRAVITY_FREQS + 1)


def gravity_encoding(points: torch.Tensor, viewdirs: torch.Tensor, centres: torch.Tensor) -> torch.Tensor:
    """The gravity cues of ``model.gravity_cues`` (module docstring), per source view.

    Args:
        points: (B, R, S, 3) world points (Z-up, metres).
        viewdirs: (B, R, 3) unit world direction of each point's ray.
        centres: (B, V, 3) world centres of the source cameras.
    Returns:
        (B, V, R*S, GRAVITY_DIM): gamma([height above centre j, horizontal distance from it, ray direction's Z]).
    """
    b, r, s, _ = points.shape
    offset = points.reshape(b, 1, r * s, 3) - centres[:, :, None]  # (B, V, R*S, 3)
    up = viewdirs[:, None, :, None, 2:].expand(-1, offset.shape[1], -1, s, -1)  # (B, V, R, S, 1)
    up = up.reshape(b, -1, r * s, 1)  # (B, V, R*S, 1)
    cues = torch.cat([offset[..., 2:], offset[..., :2].norm(dim=-1, keepdim=True), up], dim=-1)  # (B, V, R*S, 3)
    return positional_encoding(cues, GRAVITY_FREQS)
