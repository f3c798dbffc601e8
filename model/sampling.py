"""Sample parameters along rays: stratified (coarse pass) and inverse-CDF importance sampling (fine pass).

Every ``t`` is planar depth in metres (rays are scaled so that their camera-frame z is 1, see
:class:`viewseg.model.Rays`), the same global [near, far] for every scene as the paper.
"""

from __future__ import annotations

import torch


def stratified_samples(
    near: float,
    far: float,
    n: int,
    shape: tuple[int, int],
    perturb: bool,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """(B, R, n) sorted samples in [near, far].

    Without ``perturb``: ``linspace(near, far, n)``. With it, each sample is drawn uniformly in its stratum, the
    interval between the midpoints around its linspace position (NeRF; the end strata are half-open at near/far).
    """
    t = torch.linspace(near, far, n, device=device, dtype=dtype).expand(*shape, n)  # (B, R, n)
    if not perturb or n < 2:
        return t.contiguous()
    mids = 0.5 * (t[..., 1:] + t[..., :-1])  # (B, R, n-1)
    upper = torch.cat([mids, t[..., -1:]], dim=-1)
    lower = torch.cat([t[..., :1], mids], dim=-1)
    return lower + (upper - lower) * torch.rand_like(t)


def sample_pdf(bins: torch.Tensor, weights: torch.Tensor, n: int, perturb: bool) -> torch.Tensor:
    """Inverse-CDF sampling of a piecewise-constant density.

    Args:
        bins: (B, R, M + 1) sorted bin edges.
        weights: (B, R, M) non-negative bin weights (a small constant is added, so all-zero weights give uniform).
        n: samples per ray.
        perturb: uniform random CDF values; otherwise evenly spaced ones (deterministic).
    Returns:
        (B, R, n) samples in [bins[..., 0], bins[..., -1]], unsorted when ``perturb``.
    """
    weights = weights + 1e-5
    pdf = weights / weights.sum(dim=-1, keepdim=True)  # (B, R, M)
    cdf = torch.cat([torch.zeros_like(pdf[..., :1]), torch.cumsum(pdf, dim=-1)], dim=-1)  # (B, R, M+1)
    cdf = cdf.clamp(max=1.0)
    if perturb:
        u = torch.rand(*cdf.shape[:-1], n, dtype=cdf.dtype, device=cdf.device)  # (B, R, n)
    else:
        u = torch.linspace(0.0, 1.0, n, dtype=cdf.dtype, device=cdf.device).expand(*cdf.shape[:-1], n)
    u = u.contiguous()
    idx = torch.searchsorted(cdf.contiguous(), u, right=True)  # (B, R, n) in 0 .. M+1
    below = (idx - 1).clamp(min=0, max=cdf.shape[-1] - 1)
    above = idx.clamp(max=cdf.shape[-1] - 1)
    cdf_lo, cdf_hi = torch.gather(cdf, -1, below), torch.gather(cdf, -1, above)
    bin_lo, bin_hi = torch.gather(bins, -1, below), torch.gather(bins, -1, above)
    denom = cdf_hi - cdf_lo
    denom = torch.where(denom < 1e-5, torch.ones_like(denom), denom)
    frac = (u - cdf_lo) / denom
    return bin_lo + frac * (bin_hi - bin_lo)


def importance_samples(t_coarse: torch.Tensor, weights: torch.Tensor, n_fine: int, perturb: bool) -> torch.Tensor:
    """Fine-pass samples: ``n_fine`` drawn from the coarse weights, merged with the coarse samples and sorted.

    Args:
        t_coarse: (B, R, S) sorted coarse samples, S >= 3.
        weights: (B, R, S) coarse rendering weights (detached here: no gradient flows through the sampling).
    Returns:
        (B, R, S + n_fine) sorted.
    """
    if t_coarse.shape[-1] < 3:
        raise ValueError(f"importance sampling needs at least 3 coarse samples per ray, got {t_coarse.shape[-1]}")
    t_coarse = t_coarse.detach()
    mids = 0.5 * (t_coarse[..., 1:] + t_coarse[..., :-1])  # (B, R, S-1) bin edges
    t_fine = sample_pdf(mids, weights.detach()[..., 1:-1], n_fine, perturb)  # (B, R, n_fine)
    return torch.sort(torch.cat([t_coarse, t_fine], dim=-1), dim=-1).values
