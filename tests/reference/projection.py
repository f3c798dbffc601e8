"""Reference of projection + :func:`viewseg.model.projection.sample_features`: loops over batch and views, explicit
bilinear weights on the feature map (no ``grid_sample`` coordinates, no gather)."""

from __future__ import annotations

import torch

from viewseg.core.camera_torch import project_points
from viewseg.model.projection import MIN_DEPTH


def sample_features_reference(
    feature_maps: torch.Tensor,
    points_world: torch.Tensor,
    K: torch.Tensor,
    c2w_opencv: torch.Tensor,
    image_size: tuple[int, int],
) -> torch.Tensor:
    """Slow, obvious reference for projection + sampling.

    Args:
        feature_maps: (B, V, C, h, w); points_world: (B, N, 3); K: (B, V, 3, 3); c2w_opencv: (B, V, 4, 4).
    Returns:
        (B, V, N, C), zeros for points behind a camera or outside its image.
    """
    height, width = image_size
    b_size, v_size, c, h, w = feature_maps.shape
    out = feature_maps.new_zeros(b_size, v_size, points_world.shape[1], c)
    for b in range(b_size):
        for v in range(v_size):
            uv, z = project_points(points_world[b], K[b, v], c2w_opencv[b, v])  # (N, 2), (N,)
            u, vv = uv[:, 0], uv[:, 1]
            ok = (z > MIN_DEPTH) & (u >= 0) & (u <= width) & (vv >= 0) & (vv <= height)
            # continuous feature-pixel coordinates: feature pixel j is centred at image u = (j + 0.5) * W / w
            fx = (u * w / width - 0.5).clamp(0, w - 1)
            fy = (vv * h / height - 0.5).clamp(0, h - 1)
            x0 = fx.floor().long().clamp(max=w - 1)
            y0 = fy.floor().long().clamp(max=h - 1)
            x1 = (x0 + 1).clamp(max=w - 1)
            y1 = (y0 + 1).clamp(max=h - 1)
            ax = (fx - x0)[:, None]
            ay = (fy - y0)[:, None]
            fmap = feature_maps[b, v]  # (C, h, w)
            val = (
                fmap[:, y0, x0].T * (1 - ax) * (1 - ay)
                + fmap[:, y0, x1].T * ax * (1 - ay)
                + fmap[:, y1, x0].T * (1 - ax) * ay
                + fmap[:, y1, x1].T * ax * ay
            )  # (N, C)
            out[b, v] = torch.where(ok[:, None], val, torch.zeros_like(val))
    return out
