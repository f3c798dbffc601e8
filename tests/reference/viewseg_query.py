"""Reference of :meth:`viewseg.model.ViewSeg.query_points`: per-view loops with explicit inverses and bilinear
weights, lin_z applied to the sampled 256-d features directly (no projected maps)."""

from __future__ import annotations

import torch

from viewseg.model.encoding import point_encoding
from viewseg.model.types import PointOutputs, SourceFeatures
from viewseg.model.viewseg import ViewSeg

from tests.reference.projection import sample_features_reference


def query_points_reference(
    model: ViewSeg,
    feats: SourceFeatures,
    src_K: torch.Tensor,
    src_c2w: torch.Tensor,
    points: torch.Tensor,
    viewdirs: torch.Tensor,
    fine: bool = False,
) -> PointOutputs:
    """Slow reference of ``model.query_points(feats, src_K, src_c2w, points, viewdirs, fine)`` (same arguments).

    Args:
        model: the ViewSeg whose implicit functions are queried.
        feats: from ``model.encode``; src_K (B, V, 3, 3) at the encoder-input resolution; src_c2w (B, V, 4, 4).
        points: (B, R, S, 3) world points; viewdirs: (B, R, 3) unit world viewing direction of each ray.
        fine: use the fine pass's implicit function.
    """
    b, r, s, _ = points.shape
    v = src_c2w.shape[1]
    pts = points.reshape(b, r * s, 3)  # (B, R*S, 3)
    z = sample_features_reference(feats.features, pts, src_K, src_c2w, feats.image_size)  # (B, V, R*S, C)
    enc = []
    for j in range(v):
        w2c = torch.linalg.inv(src_c2w[:, j])  # (B, 4, 4)
        p_cam = torch.einsum("bij,bnj->bni", w2c[:, :3, :3], pts) + w2c[:, None, :3, 3]  # (B, R*S, 3)
        d_cam = None
        if model.cfg.use_viewdirs:
            d_cam = torch.einsum("bij,brj->bri", w2c[:, :3, :3], viewdirs)  # (B, R, 3)
            d_cam = d_cam[:, :, None].expand(-1, -1, s, -1).reshape(b, r * s, 3)  # (B, R*S, 3)
        enc.append(point_encoding(p_cam, d_cam, model.cfg.num_freqs))  # (B, R*S, d_in)
    x = torch.stack(enc, dim=1)  # (B, V, R*S, d_in)
    mlp = model.mlp(fine)
    rgb, sigma, logits = mlp(x, mlp.latent_terms(z))  # latent terms (B, V, R*S, L)
    return PointOutputs(rgb.reshape(b, r, s, 3), sigma.reshape(b, r, s), logits.reshape(b, r, s, -1))
