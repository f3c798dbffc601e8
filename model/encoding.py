"""Positional encoding of points (and the raw viewing direction) as the official ViewSeg code.

gamma(x) = [sin(2^k x_i) for i, k], [cos(2^k x_i) for i, k], x      (k = 0 .. F-1, no pi factor)

Layout as PyTorch3D's ``HarmonicEmbedding(include_input=True)``: within the sin and cos blocks the index runs over
the frequencies fastest (x_0 at all frequencies, then x_1, ...). With F = 10 that is 3 * 2 * 10 + 3 = 63 channels;
the raw unit viewing direction appended by :func:`point_encoding` makes the implicit function's d_in = 66.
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

