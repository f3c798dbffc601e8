"""Reference of :meth:`viewseg.model.ViewSeg.query_points`: per-view loops with explicit inverses and bilinear
weights, lin_z applied to the sampled 256-d features directly (no projected maps); with ``model.feature_blur`` the
features are box-blurred by explicit window loops first and the per-channel mix is applied to the terms; with
``model.gravity_cues`` the cues are computed per view from the camera centre -R^T t of the inverted pose and
encoded by loops over quantities and frequencies."""

from __future__ import annotations

import torch

from viewseg.model.encoding import GRAVITY_FREQS, point_encoding
from viewseg.model.types import PointOutputs, SourceFeatures
from viewseg.model.viewseg import ViewSeg

from tests.reference.projection import sample_features_reference


def box_blur_reference(maps: torch.Tensor, kernel: int) -> torch.Tensor:
    """(B, V, C, h, w) -> the mean over each cell's kernel x kernel window of the cells inside the map, by loops
    over the window's offsets."""
    h, w = maps.shape[-2:]
    r = kernel // 2
    total, count = torch.zeros_like(maps), torch.zeros(h, w, dtype=maps.dtype)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            for i in range(h):
                for j in range(w):
                    if 0 <= i + dy < h and 0 <= j + dx < w:
                        total[..., i, j] += maps[..., i + dy, j + dx]
                        count[i, j] += 1
    return total / count


def gravity_cues_reference(w2c: torch.Tensor, pts: torch.Tensor, viewdirs: torch.Tensor, s: int) -> torch.Tensor:
    """One view's gravity cues: w2c (B, 4, 4), world points (B, R*S, 3), unit ray directions (B, R, 3) ->
    (B, R*S, GRAVITY_DIM) = [sin(2^k q_i)], [cos(2^k q_i)], q for q = (height above the centre, horizontal distance
    from it, the ray direction's Z), i slowest."""
    centre = -torch.einsum("bji,bj->bi", w2c[:, :3, :3], w2c[:, :3, 3])  # (B, 3): -R^T t
    up = viewdirs[:, :, None, 2].expand(-1, -1, s).reshape(pts.shape[0], -1)  # (B, R*S)
    q = [pts[..., 2] - centre[:, None, 2],
         ((pts[..., 0] - centre[:, None, 0]) ** 2 + (pts[..., 1] - centre[:, None, 1]) ** 2).sqrt(), up]
    sin = [torch.sin(2.0 ** k * qi) for qi in q for k in range(GRAVITY_FREQS)]
    cos = [torch.cos(2.0 ** k * qi) for qi in q for k in range(GRAVITY_FREQS)]
    return torch.stack(sin + cos + q, dim=-1)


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
        e = point_encoding(p_cam, d_cam, model.cfg.num_freqs)  # (B, R*S, d_in)
        if model.cfg.gravity_cues:
            e = torch.cat([e, gravity_cues_reference(w2c, pts, viewdirs, s)], dim=-1)
        enc.append(e)
    x = torch.stack(enc, dim=1)  # (B, V, R*S, d_in)
    mlp = model.mlp(fine)
    terms = mlp.latent_terms(z)  # (B, V, R*S, L)
    if mlp.latent_blur is not None:
        blurred = box_blur_reference(feats.features, mlp.latent_blur.kernel)  # (B, V, C, h, w)
        zb = sample_features_reference(blurred, pts, src_K, src_c2w, feats.image_size)  # (B, V, R*S, C)
        # the mix of the terms; each term's bias is in both and cancels in the difference
        terms = terms + mlp.latent_blur.weights() * (mlp.latent_terms(zb) - terms)
    rgb, sigma, logits = mlp(x, terms)
    return PointOutputs(rgb.reshape(b, r, s, 3), sigma.reshape(b, r, s), logits.reshape(b, r, s, -1))
