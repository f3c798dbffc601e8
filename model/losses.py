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

On a batch with perturbed source cameras (noise-aware training), :func:`pair_loss` can add
``gate_target_weight * L_gate``: the learned view gates' KL divergence from weights made of each view's
displacement (:func:`gate_target_weights`, :func:`gate_target_loss`; not in the paper, off by default).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from viewseg.core.camera_torch import rays_for_pixels, world_to_camera
from viewseg.labelmaps import IGNORE_INDEX
from viewseg.model.projection import project_to_grid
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
    gate_target: float | None = None
    """The view gates' KL divergence from their target (:func:`gate_target_loss`; None when that term is off or
    the step's cameras are exact)."""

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
    lie in source view v); the source-view rays start from ``src_ray_c2w`` where it is set, else ``src_c2w``.
    """
    B, V = batch.src_rgb.shape[:2]
    parts = [Rays(*rays_for_pixels(batch.tgt_K, batch.tgt_c2w, batch.tgt_uv))]  # (B, R)
    n_src = batch.src_uv.shape[1]
    if n_src:
        Rs = n_src // V
        ray_c2w = batch.src_c2w if batch.src_ray_c2w is None else batch.src_ray_c2w  # (B, V, 4, 4)
        origins, dirs = rays_for_pixels(batch.src_K.reshape(B * V, 3, 3), ray_c2w.reshape(B * V, 4, 4),
                                        batch.src_uv.reshape(B * V, Rs, 2))  # (B*V, Rs, 3)
        parts.append(Rays(origins.reshape(B, V * Rs, 3), dirs.reshape(B, V * Rs, 3)))
    return Rays.cat(parts)


@dataclass
class GateTarget:
    """The view gates' target at the true surface points of a batch's target rays (:func:`gate_target_weights`)."""

    points: torch.Tensor
    """(B, R, 3) world points ``origin + depth * dir`` (planar depth; meaningless where not ``used``)."""
    viewdirs: torch.Tensor
    """(B, R, 3) unit world directions of the target rays."""
    weights: torch.Tensor
    """(B, V, R) target weights, summing to 1 over V where ``used``; exactly 0 for the views that miss a point."""
    used: torch.Tensor
    """(B, R) bool: the ray hit something and at least two views see its point (one view has nothing to be
    weighed against)."""


def gate_target_weights(batch, temperature_px: float) -> GateTarget:
    """The view gates' target at the true surface points of the target rays of a batch with perturbed cameras
    (``src_c2w``) and true ones (``src_true_c2w``): ``softmax_v(-d_v / temperature_px)`` over the views whose image
    the point projects into with both cameras, ``d_v`` the distance (pixels at the training resolution) between
    the two projections; 0 for the other views (``model.gate_target_weight``)."""
    B, V, _, H, W = batch.src_rgb.shape
    origins, dirs = rays_for_pixels(batch.tgt_K, batch.tgt_c2w, batch.tgt_uv)  # (B, R, 3)
    points = origins + batch.tgt_depth[..., None] * dirs  # (B, R, 3): dirs have camera-frame z = 1
    uv = {}
    valid = torch.ones(B, V, points.shape[1], dtype=torch.bool, device=points.device)  # (B, V, R)
    for name, c2w in (("true", batch.src_true_c2w), ("perturbed", batch.src_c2w)):
        uv[name], _, ok = project_to_grid(world_to_camera(points[:, None], c2w), batch.src_K, (H, W))  # (B, V, R, .)
        valid &= ok
    d = (uv["perturbed"] - uv["true"]).norm(dim=-1)  # (B, V, R) pixels
    scores = torch.where(valid, -d / temperature_px, torch.full_like(d, -torch.inf))  # (B, V, R)
    used = (batch.tgt_depth > 0) & (valid.sum(dim=1) >= 2)  # (B, R)
    target = torch.softmax(torch.where(used[:, None], scores, torch.zeros_like(scores)), dim=1)  # (B, V, R)
    return GateTarget(points, dirs / dirs.norm(dim=-1, keepdim=True), target, used)  # 0 where exp(-inf)


def target_kl(target: GateTarget, log_weights: torch.Tensor) -> torch.Tensor:
    """KL(target || weights) of each used point, (N_used,) float32, from the weights' logarithms (B, V, R)."""
    t = target.weights
    kl = torch.where(t > 0, t * (t.clamp_min(1e-30).log() - log_weights.float()), torch.zeros_like(t))  # (B, V, R)
    return kl.sum(dim=1)[target.used]


def gate_target_loss(model, feats, batch, temperature_px: float) -> torch.Tensor | None:
    """KL(target || the pool's weights of the views) at the points of :func:`gate_target_weights`, the mean over
    those points and over the passes (float32); None when the batch's cameras are exact (no ``src_true_c2w``).
    ``model`` is a :class:`~viewseg.model.viewseg.ViewSeg` with learned gates, ``feats`` its encoding of the
    batch's sources."""
    if batch.src_true_c2w is None:
        return None
    target = gate_target_weights(batch, temperature_px)
    if not target.used.any():
        return target.points.sum() * 0.0
    passes = (False, True) if model.cfg.n_fine > 0 else (False,)
    total = None
    for fine in passes:
        w = model.gate_weights(feats, batch.src_K, batch.src_c2w, target.points, target.viewdirs, fine)  # (B, V, R)
        term = target_kl(target, w.float().clamp_min(1e-30).log()).mean()
        total = term if total is None else total + term
    return total / len(passes)


def pair_loss(model, batch, semantic_weight: float = SEMANTIC_WEIGHT, depth_weight: float = 0.0,
              gate_target_weight: float = 0.0, gate_target_px: float = 4.0) -> LossTerms:
    """The ViewSeg loss of one batch of pairs: all rays rendered in ONE model call (sources encoded once), plus
    ``gate_target_weight`` x :func:`gate_target_loss` on a batch with perturbed cameras."""
    feats = model.encode(batch.src_rgb)
    result = model.render_rays(feats, batch.src_K, batch.src_c2w, make_rays(batch), perturb=True)
    terms = viewseg_loss(result, batch.tgt_rgb, batch.tgt_sem, batch.src_ray_rgb, batch.src_ray_sem,
                         semantic_weight, depth_weight, batch.tgt_depth, batch.src_ray_depth)
    gate = gate_target_loss(model, feats, batch, gate_target_px) if gate_target_weight > 0 else None
    if gate is None:
        return terms
    return dataclasses.replace(terms, total=terms.total + gate_target_weight * gate, gate_target=float(gate.detach()))
