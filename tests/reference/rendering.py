"""Reference of :func:`viewseg.model.rendering.volume_render`: march every ray front to back, one sample at a time."""

from __future__ import annotations

import torch

from viewseg.model.rendering import LAST_DELTA, MAX_OPTICAL_DEPTH, MIN_TRANSMITTANCE
from viewseg.model.types import RayOutputs


def volume_render_reference(
    sigma: torch.Tensor,
    rgb: torch.Tensor,
    logits: torch.Tensor,
    t_vals: torch.Tensor,
    ray_norm: torch.Tensor,
) -> RayOutputs:
    """Slow, obvious reference of :func:`~viewseg.model.rendering.volume_render` (same arguments and result).

    Args:
        sigma: (B, R, S) densities; rgb: (B, R, S, 3); logits: (B, R, S, K);
        t_vals: (B, R, S) sorted planar-depth samples; ray_norm: (B, R) |d| of each ray.
    """
    n_samples = t_vals.shape[-1]
    transmittance = torch.ones_like(t_vals[..., 0])  # (B, R)
    weights = []
    out_rgb = torch.zeros_like(rgb[..., 0, :])
    out_logits = torch.zeros_like(logits[..., 0, :])
    depth = torch.zeros_like(t_vals[..., 0])
    for s in range(n_samples):
        if s + 1 < n_samples:
            delta = (t_vals[..., s + 1] - t_vals[..., s]) * ray_norm
        else:
            delta = torch.full_like(t_vals[..., s], LAST_DELTA)
        alpha = 1.0 - torch.exp(-(delta * sigma[..., s].clamp(min=0)).clamp(max=MAX_OPTICAL_DEPTH))
        w = torch.where(transmittance >= MIN_TRANSMITTANCE, transmittance * alpha, torch.zeros_like(alpha))
        out_rgb = out_rgb + w[..., None] * rgb[..., s, :]
        out_logits = out_logits + w[..., None] * logits[..., s, :]
        depth = depth + w * t_vals[..., s]
        weights.append(w)
        transmittance = transmittance * (1.0 - alpha + 1e-10)
    weights_t = torch.stack(weights, dim=-1)  # (B, R, S)
    return RayOutputs(out_rgb, out_logits, depth, weights_t, t_vals, weights_t.sum(dim=-1))
