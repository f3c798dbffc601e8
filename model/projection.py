"""Projection of points into the source views' feature maps and pixel-aligned feature sampling.

The camera maths (rays, world -> camera, projection) is :mod:`viewseg.core.camera_torch`, with the conventions of
:mod:`viewseg.core.camera`: ``c2w_opencv`` camera-to-world (x right, y down, z forward), pixel-corner image
coordinates (pixel (i, j) centred at (u, v) = (j + 0.5, i + 0.5)), planar depth.

Feature sampling: the stride-4 feature map covers exactly the encoder's (H, W) input, so a projection (u, v) at
encoder-input resolution maps to ``grid_sample`` coordinates ``(2 u / W - 1, 2 v / H - 1)`` with
``align_corners=False`` (:func:`sample_features` computes exactly that bilinear lookup, faster).

Out of view: points behind a source camera (z <= 1e-6) or projecting outside [0, W] x [0, H] get an all-zero
feature from that view (they are still encoded by the positional encoding, and the view still takes part in the
mean over views, as in the official code). Inside the image, values within half a feature pixel of the border are
clamped to the border (``padding_mode="border"``) instead of being blended with zeros, so "in view" and "out of
view" are decided by the mask alone. :func:`project_to_grid` returns that mask.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from viewseg.core.camera_torch import camera_to_pixels

#: Points at planar depth <= this in a source camera are "behind" it.
MIN_DEPTH = 1e-6


def project_to_grid(
    points_cam: torch.Tensor, K: torch.Tensor, image_size: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Project camera-frame points and turn them into ``grid_sample`` coordinates.

    Args:
        points_cam: (B, V, N, 3) points in each source camera's frame.
        K: (B, V, 3, 3) source intrinsics at the encoder-input resolution ``image_size``.
        image_size: (H, W) of the encoder input, pixels.
    Returns:
        uv: (B, V, N, 2) pixel coordinates (pixel-corner convention; meaningless where not valid).
        grid: (B, V, N, 2) normalised coordinates ``(2u/W - 1, 2v/H - 1)``; 0 where not valid.
        valid: (B, V, N) bool, z > MIN_DEPTH and (u, v) inside [0, W] x [0, H].
    """
    height, width = image_size
    uv, in_front = camera_to_pixels(points_cam, K, MIN_DEPTH)  # (B, V, N, 2), (B, V, N)
    u, v = uv[..., 0], uv[..., 1]
    valid = in_front & (u >= 0) & (u <= width) & (v >= 0) & (v <= height)
    scale = torch.tensor([2.0 / width, 2.0 / height], dtype=uv.dtype, device=uv.device)
    grid = torch.where(valid[..., None], uv * scale - 1.0, torch.zeros_like(uv))  # (B, V, N, 2)
    return uv, grid, valid


def sample_features(
    feature_maps: torch.Tensor, grid: torch.Tensor, valid: torch.Tensor, offset: torch.Tensor | None = None
) -> torch.Tensor:
    """Bilinear pixel-aligned features of all views at once, equal to ``grid_sample(feature_maps, grid,
    mode="bilinear", padding_mode="border", align_corners=False)`` times ``valid`` (plus ``offset``).

    Implemented as one ``embedding_bag`` over the 4 corner texels (several times faster than ``grid_sample`` on CPU,
    forward and backward, and its output is already (N, C)-contiguous).

    Args:
        feature_maps: (B, V, C, h, w) per-view maps covering the encoder input.
        grid: (B, V, N, 2) from :func:`project_to_grid`.
        valid: (B, V, N) bool; invalid points get zeros (then ``offset``).
        offset: optional (C,) added to every output, e.g. the bias of a linear layer already applied to the maps
            (so an invalid point gets ``layer(0) = bias``); folded into the gather at no extra cost.
    Returns:
        (B, V, N, C) contiguous, in the dtype of ``feature_maps``.
    """
    b, v, c, h, w = feature_maps.shape
    n = grid.shape[2]
    # continuous texel coordinates (texel j centred at normalised (2 j + 1) / w - 1), clamped as padding "border"
    x = (((grid[..., 0] + 1.0) * w - 1.0) * 0.5).clamp(0, w - 1)  # (B, V, N)
    y = (((grid[..., 1] + 1.0) * h - 1.0) * 0.5).clamp(0, h - 1)
    x0 = x.floor().clamp(max=max(w - 2, 0))
    y0 = y.floor().clamp(max=max(h - 2, 0))
    ax, ay = x - x0, y - y0  # (B, V, N) in [0, 1]
    dx, dy = min(1, w - 1), min(1, h - 1) * w  # neighbour offsets (0 for a 1-texel-wide map)
    base = torch.arange(b * v, device=grid.device).view(b, v, 1) * (h * w)
    i00 = base + y0.long() * w + x0.long()  # (B, V, N)
    idx = torch.stack([i00, i00 + dx, i00 + dy, i00 + dy + dx], dim=-1)  # (B, V, N, 4)
    wts = torch.stack([(1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay], dim=-1)  # (B, V, N, 4)
    table = feature_maps.permute(0, 1, 3, 4, 2).reshape(b * v * h * w, c)  # (B*V*h*w, C) texel rows
    if offset is not None:
        # inside: convex weights, so adding offset to every texel adds it once; outside: one extra row = offset.
        # In the maps' dtype: a float32 bias must not promote bfloat16 maps (autocast) to a float32 gather.
        offset = offset.to(table.dtype)
        table = torch.cat([table + offset, offset[None]], dim=0)
        outside = torch.tensor([b * v * h * w, 0, 0, 0], device=grid.device)
        idx = torch.where(valid[..., None], idx, outside)
        wts = torch.where(valid[..., None], wts, torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=wts.dtype, device=wts.device))
    else:
        wts = wts * valid[..., None].to(wts.dtype)
    out = gather_bags(table, idx.reshape(-1, 4), wts.reshape(-1, 4).to(table.dtype))  # (B*V*N, C)
    return out.reshape(b, v, n, c)


class _GatherBags(torch.autograd.Function):
    """``out[m] = sum_k weights[m, k] * table[index[m, k]]`` with a faster, more accurate backward for small tables.

    The gradient of the table is the transposed gather: each texel row sums the output gradients of the (point,
    corner) pairs that read it. Sorting the pairs by texel turns that into one forward ``embedding_bag`` over the
    output gradient (one bag per texel, accumulated in float32 inside the kernel). PyTorch's own embedding_bag
    backward scatters instead: on 2 CPU cores 3-4x slower in bfloat16 at (262144 x 4) -> 3073 rows of 384, and it
    accumulates in bfloat16 (max error 2.4 against float64 where this one's is 0.15, the final rounding).
    """

    @staticmethod
    def forward(ctx, table: torch.Tensor, index: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(table, index, weights)
        return F.embedding_bag(index, table, per_sample_weights=weights, mode="sum")  # (M, C)

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        table, index, weights = ctx.saved_tensors
        grad_table = grad_weights = None
        if ctx.needs_input_grad[0]:
            flat = index.reshape(-1)  # (M*4,) texel of each (point, corner) pair
            order = torch.argsort(flat)
            counts = torch.bincount(flat, minlength=table.shape[0])  # (T,) pairs per texel
            offsets = counts.cumsum(0) - counts  # (T,) start of each texel's bag; empty bags sum to 0
            grad_table = F.embedding_bag(
                torch.div(order, index.shape[1], rounding_mode="floor"), grad_out.contiguous(), offsets,
                per_sample_weights=weights.reshape(-1)[order].to(grad_out.dtype), mode="sum",
            )  # (T, C)
        if ctx.needs_input_grad[2]:
            grad_weights = (table[index] * grad_out[:, None, :]).sum(-1)  # (M, 4)
        return grad_table, None, grad_weights


def gather_bags(table: torch.Tensor, index: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """(T, C) table, (M, K) int64 rows, (M, K) weights in the table's dtype -> (M, C) weighted sums of rows:
    ``embedding_bag(index, table, per_sample_weights=weights, mode="sum")`` (:class:`_GatherBags` for the
    backward)."""
    return _GatherBags.apply(table, index, weights)
