"""Emission-absorption volume rendering (NeRF) of colour, semantic logits and planar depth.

    delta_s = (t_{s+1} - t_s) * |d|      metres along the ray (|d| >= 1: dirs have camera-frame z = 1); last = 1e10
    alpha_s = 1 - exp(-delta_s * relu(sigma_s))
    w_s     = alpha_s * prod_{s' < s} (1 - alpha_s' + 1e-10)
    C = sum w c,   S = sum w logits,   D = sum w t (planar depth),   acc = sum w

No background colour is added (as the official code). With the 1e10 last interval any positive density at the last
sample makes the ray opaque there.

Denormal guard (exact in float32, and it matters for speed: x86 CPUs run 10-100x slower on subnormal floats, and
they used to reach the MLP's backward pass through the weights and their gradients): the optical depth
``delta * sigma`` is capped at 80 (exp(-80) = 1.8e-35: alpha is 1.0 in float32 either way), and samples whose
transmittance has fallen below 1e-20 (behind two opaque samples, because of the 1e-10 term) get weight exactly 0
instead of a subnormal number; both change rendered values by less than 1e-20.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from viewseg.model.types import RayOutputs

#: Length of the last interval along every ray (NeRF and the official code).
LAST_DELTA = 1e10

#: Cap on the optical depth of one interval (alpha = 1 - exp(-80) == 1.0 in float32; keeps gradients normal floats).
MAX_OPTICAL_DEPTH = 80.0

#: Samples with transmittance below this get weight 0 (no subnormal weights or gradients).
MIN_TRANSMITTANCE = 1e-20


def render_weights(sigma: torch.Tensor, t_vals: torch.Tensor, ray_norm: torch.Tensor) -> torch.Tensor:
    """(B, R, S) densities (1/m), (B, R, S) sorted samples, (B, R) ray-direction norms -> (B, R, S) weights."""
    deltas = t_vals[..., 1:] - t_vals[..., :-1]  # (B, R, S-1)
    deltas = torch.cat([deltas * ray_norm[..., None], torch.full_like(t_vals[..., :1], LAST_DELTA)], dim=-1)
    alpha = 1.0 - torch.exp(-(deltas * F.relu(sigma)).clamp(max=MAX_OPTICAL_DEPTH))  # (B, R, S)
    trans = torch.cumprod(1.0 - alpha + 1e-10, dim=-1)  # (B, R, S) inclusive
    trans = torch.cat([torch.ones_like(trans[..., :1]), trans[..., :-1]], dim=-1)  # exclusive
    return torch.where(trans >= MIN_TRANSMITTANCE, alpha * trans, torch.zeros_like(trans))


def volume_render(
    sigma: torch.Tensor,
    rgb: torch.Tensor,
    logits: torch.Tensor,
    t_vals: torch.Tensor,
    ray_norm: torch.Tensor,
) -> RayOutputs:
    """Composite per-sample outputs along each ray.

    Args:
        sigma: (B, R, S) densities; rgb: (B, R, S, 3); logits: (B, R, S, K);
        t_vals: (B, R, S) sorted planar-depth samples; ray_norm: (B, R) |d| of each ray.
    """
    weights = render_weights(sigma, t_vals, ray_norm)  # (B, R, S)
    return RayOutputs(
        rgb=torch.einsum("brs,brsc->brc", weights, rgb),
        semantic_logits=torch.einsum("brs,brsk->brk", weights, logits),
        depth=(weights * t_vals).sum(dim=-1),
        weights=weights,
        t_vals=t_vals,
        acc=weights.sum(dim=-1),
    )
