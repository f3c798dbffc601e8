"""The ViewSeg training objective and its batch glue (:func:`make_rays`, :func:`pair_loss`) (paper Sec. 3 + supplementary; facts in shared/notes/model-reference.md).

For each rendering pass (coarse, and fine when the model has one)::

    L_pass = MSE(rgb, target rays) + MSE(rgb, source-view rays)
             + lambda * (CE(semantic logits, target rays) + CE(semantic logits, source-view rays))

and ``L = L_coarse + L_fine``, lambda = 0.04 (plus, optionally, ``depth_weight * L1(depth)`` per pass: the mean
absolute difference between rendered and true planar depth over the target and source-view rays that hit
something; the paper has no such term, so it is off by default). MSE is the mean over rays and channels of the
squared error; CE is the mean per-ray cross-entropy over the rays whose label is not
:data:`~viewseg.labelmaps.IGNORE_INDEX`. A batch whose rays are all ignored gives CE = 0 (the sum over no ray
divided by max(count, 1)), never 0 / 0. Both are computed in float32 whatever the autocast dtype.
Depth is not supervised unless ``depth_weight > 0`` (the paper: not supervised).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from viewseg.core.camera_torch import rays_for_pixels
from viewseg.labelmaps import IGNORE_INDEX
from viewseg.model.types import Rays

#: Weight of the semantic terms (paper: lambda = 0.04).
SEMANTIC_WEIGHT = 0.04


@dataclass
class LossTerms:
    """Result of :func:`viewseg_loss`: the total to back-propagate and every term as a float for logging.

    The ``fine_*`` terms are None when the model has no fine pass. Unweighted: ``total`` is
    ``sum over passes of rgb_target + rgb_source + semantic_weight * (sem_target + sem_source)``.
    """

    total: torch.Tensor
    """0-dim float32 tensor with the graph (call ``.backward()`` on it)."""
    coarse_rgb_target: float
    """Coarse pass, MSE of the target-ray colours."""
    coarse_rgb_source: float
    """Coarse pass, MSE of the source-view-ray colours (0 without source rays)."""
    coarse_sem_target: float
    """Coarse pass, cross-entropy of the target rays (0 when all are ignored)."""
    coarse_sem_source: float
    """Coarse pass, cross-entropy of the source-view rays."""
    fine_rgb_target: float | None = None
    """Fine pass terms (None without a fine pass)."""
    fine_rgb_source: float | None = None
    fine_sem_target: float | None = None
    fine_sem_source: float | None = None
    coarse_depth: float | None = None
    """Coarse pass depth L1 (m) over the rays with true depth (None when the depth term is off)."""
    fine_depth: float | None = None

    def as_dict(self) -> dict[str, float]:
        """``{"total": .., "coarse_rgb_target": .., ...}`` without the absent (None) terms."""
        out = {"total": float(self.total.detach())}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name != "total" and v is not None:
                out[f.name] = v
        return out


def masked_cross_entropy(logits: torch.Tensor, labels: torch.Tensor, ignore_index: int = IGNORE_INDEX) -> torch.Tensor:
    """Mean cross-entropy over the non-ignored rays; 0 (with a graph) when every ray is ignored.

    Args:
        logits: (..., K) raw (volume-rendered) class scores.
        labels: (...) int64 class ids in 0..K-1 or ``ignore_index``.
    """
    logits = logits.reshape(-1, logits.shape[-1]).float()
    labels = labels.reshape(-1)
    per_ray = F.cross_entropy(logits, labels, ignore_index=ignore_index, reduction="sum")
    count = (labels != ignore_index).sum().clamp(min=1)
    return per_ray / count


def _mse(pred: torch.Tensor, true: torch.Tensor) -> torch.Tensor:
    if pred.numel() == 0:
        return pred.float().sum() * 0.0
    return F.mse_loss(pred.float(), true.float())


def _pass_terms(out, n_target: int, tgt_rgb, tgt_sem, src_rgb, src_sem) -> tuple[torch.Tensor, ...]:
    """(rgb_target, rgb_source, sem_target, sem_source) of one pass whose rays are target then source rays."""
    rgb, logits = out.rgb, out.semantic_logits  # (B, R_t + R_s, 3), (B, R_t + R_s, K)
    return (
        _mse(rgb[:, :n_target], tgt_rgb),
        _mse(rgb[:, n_target:], src_rgb),
        masked_cross_entropy(logits[:, :n_target], tgt_sem),
        masked_cross_entropy(logits[:, n_target:], src_sem),
    )


def depth_l1(depth: torch.Tensor, true_depth: torch.Tensor) -> torch.Tensor:
    """Mean |depth - true| over the rays whose true depth is > 0 (float32); 0 with a graph when there is none."""
    hit = true_depth > 0
    if not hit.any():
        return depth.float().sum() * 0.0
    return (depth.float()[hit] - true_depth.float()[hit]).abs().mean()


def viewseg_loss(result, tgt_rgb: torch.Tensor, tgt_sem: torch.Tensor, src_rgb: torch.Tensor,
                 src_sem: torch.Tensor, semantic_weight: float = SEMANTIC_WEIGHT, depth_weight: float = 0.0,
                 tgt_depth: torch.Tensor | None = None, src_depth: torch.Tensor | None = None) -> LossTerms:
    """The ViewSeg loss of one model call whose rays are the target rays followed by the source-view rays.

    Args:
        result: the model's ``RenderResult`` (``.coarse``, ``.fine`` or None; each with ``rgb (B, R, 3)`` and
            ``semantic_logits (B, R, K)``), R = R_t + R_s rays in that order.
        tgt_rgb: (B, R_t, 3) true colours of the target rays, [0, 1].
        tgt_sem: (B, R_t) int64 true classes of the target rays (255 = ignore).
        src_rgb: (B, R_s, 3) true colours of the source-view rays (R_s may be 0).
        src_sem: (B, R_s) int64 true classes of the source-view rays.
        semantic_weight: lambda.
        depth_weight: weight of the optional depth L1 term; > 0 needs ``tgt_depth`` (B, R_t) and ``src_depth``
            (B, R_s), true planar depth in metres (0 = no hit).
    """
    if depth_weight > 0 and (tgt_depth is None or src_depth is None):
        raise ValueError("depth_weight > 0 needs the true depth of the target and source-view rays")
    n_target = tgt_rgb.shape[1]
    if result.coarse.rgb.shape[1] != n_target + src_rgb.shape[1]:
        raise ValueError(f"model returned {result.coarse.rgb.shape[1]} rays, expected {n_target} target + "
                         f"{src_rgb.shape[1]} source rays")
    passes = [("coarse", result.coarse)] + ([("fine", result.fine)] if result.fine is not None else [])
    total = None
    values: dict[str, float] = {}
    for name, out in passes:
        rgb_t, rgb_s, sem_t, sem_s = _pass_terms(out, n_target, tgt_rgb, tgt_sem, src_rgb, src_sem)
        part = rgb_t + rgb_s + semantic_weight * (sem_t + sem_s)
        terms = {"rgb_target": rgb_t, "rgb_source": rgb_s, "sem_target": sem_t, "sem_source": sem_s}
        if depth_weight > 0:
            terms["depth"] = depth_l1(out.depth, torch.cat([tgt_depth, src_depth], dim=1))  # (B, R_t + R_s) rays
            part = part + depth_weight * terms["depth"]
        total = part if total is None else total + part
        for k, v in terms.items():
            values[f"{name}_{k}"] = float(v.detach())
    return LossTerms(total=total, **values)


def make_rays(batch) -> Rays:
    """Target rays (B, R) followed by the source-view rays (B, V * Rs), world frame, for one model call.

    ``batch`` is a batched :class:`viewseg.data.pairs.PairSample` (``src_uv`` view-major: rows v*Rs .. (v+1)*Rs-1
    lie in source view v); the source-view rays start from ``src_c2w``.
    """
    B, V = batch.src_rgb.shape[:2]
    parts = [Rays(*rays_for_pixels(batch.tgt_K, batch.tgt_c2w, batch.tgt_uv))]  # (B, R)
    n_src = batch.src_uv.shape[1]
    if n_src:
        Rs = n_src // V
        origins, dirs = rays_for_pixels(batch.src_K.reshape(B * V, 3, 3), batch.src_c2w.reshape(B * V, 4, 4),
                                        batch.src_uv.reshape(B * V, Rs, 2))  # (B*V, Rs, 3)
        parts.append(Rays(origins.reshape(B, V * Rs, 3), dirs.reshape(B, V * Rs, 3)))
    return Rays.cat(parts)


def pair_loss(model, batch, semantic_weight: float = SEMANTIC_WEIGHT, depth_weight: float = 0.0) -> LossTerms:
    """The ViewSeg loss of one batch of pairs: all rays rendered in ONE model call (sources encoded once)."""
    feats = model.encode(batch.src_rgb)
    result = model.render_rays(feats, batch.src_K, batch.src_c2w, make_rays(batch), perturb=True)
    return viewseg_loss(result, batch.tgt_rgb, batch.tgt_sem, batch.src_ray_rgb, batch.src_ray_sem,
                        semantic_weight, depth_weight, batch.tgt_depth, batch.src_ray_depth)
