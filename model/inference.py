"""Whole-image inference that evaluates the implicit function only where it can change the image.

:func:`viewseg.model.render_image` renders a target view ray chunk by ray chunk. With :data:`EXACT` it evaluates every
coarse and fine sample in float32 (``ViewSeg._render``, the path training uses). The default
:class:`InferenceConfig` renders the same samples at the same depths with the same volume rendering, but:

1. **Early ray termination (coarse pass).** The coarse samples are evaluated front to back in ``coarse_stages``
   groups; a ray whose transmittance after a group is below ``termination`` evaluates no further coarse samples
   (they get density 0: their weights would have summed to less than ``termination``).
2. **Fine samples where the coarse pass put weight.** A fine-pass sample is evaluated only if one of the two coarse
   samples around it has a weight of at least ``fine_keep`` times the ray's largest coarse weight; the others (empty
   space in front of the surface, space behind it) get density 0. The importance samples sit where the coarse
   weights are, so they are nearly all kept.
3. **bfloat16 point MLP** (``precision``): the implicit function's matrix products in bfloat16 (AMX on recent Xeons,
   tensor cores on GPUs); positional encoding, projection and volume rendering stay float32.

Skipped samples are left out of one compacted batch of points per pass (gather, evaluate, scatter into zero-density
tensors), so the work is proportional to the samples kept. The metric cost of each option on a trained checkpoint
is measured by ``benchmarks/inference_bench.py``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from torch.profiler import record_function

from viewseg.model.runtime import CompiledOrEager
from viewseg.model.rendering import MAX_OPTICAL_DEPTH, volume_render
from viewseg.model.sampling import importance_samples, stratified_samples
from viewseg.model.types import RayOutputs, Rays, RenderResult, SourceFeatures

#: ``InferenceConfig.precision`` values: ``auto`` = bf16 where the hardware runs it fast, else fp32.
PRECISIONS = ("auto", "fp32", "bf16")


@dataclass(frozen=True)
class InferenceConfig:
    """How :func:`viewseg.model.render_image` evaluates a whole image (no gradients; training is unaffected)."""

    precision: str = "auto"
    """Point MLP precision: ``fp32``, ``bf16``, or ``auto`` (bf16 on a CUDA device with bf16 support or a CPU with
    AVX-512-BF16/AMX, fp32 elsewhere)."""

    coarse_stages: int = 8
    """Groups of coarse samples evaluated front to back, for early ray termination (1 = all at once)."""

    termination: float = 1e-2
    """A ray stops being evaluated once its transmittance is below this (0 = never)."""

    fine_keep: float = 1e-2
    """Fine samples are evaluated where a neighbouring coarse weight is >= this fraction of the ray's largest coarse
    weight (0 = every fine sample)."""

    compile: bool = False
    """``torch.compile`` the per-point field (projection, feature sampling, encoding, MLP; inductor, which needs a C++
    compiler on a CPU; eager with a warning when compilation fails), evaluated in fixed blocks of points so that one
    static-shape graph serves every call. The first image of a process pays the compilation (tens of seconds)."""

    def __post_init__(self) -> None:
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {self.precision!r}")
        if self.coarse_stages < 1:
            raise ValueError(f"coarse_stages must be >= 1, got {self.coarse_stages}")
        if not (0.0 <= self.termination < 1.0 and 0.0 <= self.fine_keep <= 1.0):
            raise ValueError(f"need 0 <= termination < 1 and 0 <= fine_keep <= 1, got {self.termination}, "
                             f"{self.fine_keep}")

    @property
    def is_exact(self) -> bool:
        """True when every sample is evaluated in float32 (the training path)."""
        return self.precision == "fp32" and self.termination == 0.0 and self.fine_keep == 0.0 and not self.compile

    def mlp_dtype(self, device: torch.device) -> torch.dtype:
        """The point MLP's dtype on ``device`` under this config."""
        if self.precision == "fp32":
            return torch.float32
        if self.precision == "bf16" or fast_bf16(device):
            return torch.bfloat16
        return torch.float32


#: Every sample in float32: the training path, and the reference of the fast path's metrics.
EXACT = InferenceConfig(precision="fp32", coarse_stages=1, termination=0.0, fine_keep=0.0, compile=False)


def fast_bf16(device: torch.device) -> bool:
    """Whether bfloat16 matrix products are fast on ``device`` (CUDA with bf16, or a CPU with AMX / AVX-512-BF16)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    if device.type != "cpu":
        return False
    probes = [getattr(torch.cpu, name, None) for name in ("_is_amx_tile_supported", "_is_avx512_bf16_supported")]
    return any(p is not None and p() for p in probes)


def inference_mlp(model, fine: bool, dtype: torch.dtype):
    """The pass's MLP for inference: itself (float32) or a ``dtype`` copy, cached on the model as long as its
    weights are unchanged (same storage and version counters)."""
    mlp = model.mlp(fine)
    if dtype == torch.float32:
        return mlp
    key = (fine, dtype, tuple((p.data_ptr(), p._version) for p in mlp.parameters()))
    cache = model.__dict__.setdefault("_inference_mlps", {})
    if key not in cache:
        for old in [k for k in cache if k[:2] == key[:2]]:
            del cache[old]  # weights changed since: drop the stale copy
        cache[key] = copy.deepcopy(mlp).to(dtype).eval().requires_grad_(False)
    return cache[key]


def _field(model, mlp, fine: bool, maps: torch.Tensor, bias: torch.Tensor, image_size: tuple[int, int],
           src_K: torch.Tensor, src_c2w: torch.Tensor, points: torch.Tensor, viewdirs: torch.Tensor):
    """(P, 3) world points, (P, 3) unit view dirs -> sigma (P,), rgb (P, 3), logits (P, K) in the points' dtype
    (the function that ``compile`` compiles: projection, feature sampling, encoding and MLP fused in one graph)."""
    feats = SourceFeatures(features=maps, image_size=image_size)  # only image_size is read
    out = model._query(fine, (maps, bias), feats, src_K, src_c2w, points[None, :, None], viewdirs[None], mlp=mlp)
    return out.sigma[0, :, 0], out.rgb[0, :, 0], out.semantic_logits[0, :, 0]


_COMPILED: dict[str, object] = {}


def _compiled_field() -> CompiledOrEager:
    """``torch.compile(_field)`` with static shapes (eager on failure), made on first use (one per process)."""
    if "field" not in _COMPILED:
        _COMPILED["field"] = CompiledOrEager(_field, "point field", dynamic=False)
    return _COMPILED["field"]


class PassRunner:
    """Evaluates one pass's implicit function at a compacted subset of (ray, sample) positions.

    Holds the pass's MLP (a bf16 copy when asked) and its projected latent maps in the same dtype.
    """

    def __init__(self, model, fine: bool, latent: tuple[torch.Tensor, torch.Tensor], dtype: torch.dtype,
                 compile: bool = False, block: int = 16384):
        self.mlp = inference_mlp(model, fine, dtype)
        maps, bias = latent
        self.latent = (maps.to(dtype), bias.to(dtype))
        self.model = model
        self.fine = fine
        self.compile = compile
        self.block = block
        self.points_evaluated = 0
        """Points evaluated so far (for the benchmarks' work counts)."""

    def _outputs(self, feats, src_K, src_c2w, points: torch.Tensor, viewdirs: torch.Tensor):
        """sigma (M,), rgb (M, 3), logits (M, K) at (M, 3) points; compiled: in blocks of ``block`` points (the
        last one padded), so that one static-shape graph serves every call."""
        maps, bias = self.latent
        args = (self.model, self.mlp, self.fine, maps, bias, feats.image_size, src_K, src_c2w)
        if not self.compile:
            return _field(*args, points, viewdirs)
        parts = []
        for start in range(0, len(points), self.block):
            p, d = points[start:start + self.block], viewdirs[start:start + self.block]
            n = len(p)
            if n < self.block:  # pad with copies of the first point
                p = torch.cat([p, p[:1].expand(self.block - n, 3)])
                d = torch.cat([d, d[:1].expand(self.block - n, 3)])
            res = _compiled_field()(*args, p, d)
            parts.append([t[:n] for t in res])
        return [torch.cat(ts) for ts in zip(*parts)]

    def evaluate(self, feats, src_K, src_c2w, rays: Rays, t_vals: torch.Tensor, keep: torch.Tensor) -> RayOutputs:
        """Volume-render rays (1, R) at samples ``t_vals`` (1, R, S), evaluating only where ``keep`` (1, R, S);
        the other samples get density 0 (and colour / logits 0, which then carry no weight)."""
        sigma, rgb, logits = self.points(feats, src_K, src_c2w, rays, t_vals, keep)
        ray_norm = rays.dirs.norm(dim=-1)  # (1, R)
        with record_function("viewseg.rendering"):
            return volume_render(sigma, rgb, logits, t_vals, ray_norm)

    def points(self, feats, src_K, src_c2w, rays: Rays, t_vals: torch.Tensor, keep: torch.Tensor,
               out: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None):
        """Scatter the MLP's (sigma, rgb, logits) at the kept samples into zero tensors (1, R, S[, 3 | K])
        (or into ``out``)."""
        _, r, s = t_vals.shape
        k = self.model.cfg.num_classes
        if out is None:
            out = (t_vals.new_zeros(1, r, s), t_vals.new_zeros(1, r, s, 3), t_vals.new_zeros(1, r, s, k))
        sigma, rgb, logits = out
        ray_idx, sample_idx = keep[0].nonzero(as_tuple=True)  # (M,), (M,)
        if ray_idx.numel() == 0:
            return out
        dirs = rays.dirs[0, ray_idx]  # (M, 3)
        points = rays.origins[0, ray_idx] + t_vals[0, ray_idx, sample_idx, None] * dirs  # (M, 3)
        viewdirs = dirs / dirs.norm(dim=-1, keepdim=True)
        self.points_evaluated += ray_idx.numel()
        res_sigma, res_rgb, res_logits = self._outputs(feats, src_K, src_c2w, points, viewdirs)  # (M,), (M, 3|K)
        sigma[0, ray_idx, sample_idx] = res_sigma
        rgb[0, ray_idx, sample_idx] = res_rgb
        logits[0, ray_idx, sample_idx] = res_logits
        return out


def _staged_coarse(runner: PassRunner, feats, src_K, src_c2w, rays: Rays, t_vals: torch.Tensor,
                   stages: int, termination: float) -> RayOutputs:
    """The coarse pass front to back in ``stages`` groups of samples, dropping rays whose transmittance is spent."""
    _, r, s = t_vals.shape
    ray_norm = rays.dirs.norm(dim=-1)  # (1, R)
    deltas = (t_vals[..., 1:] - t_vals[..., :-1]) * ray_norm[..., None]  # (1, R, S-1); the last one is never needed
    bounds = [round(i * s / stages) for i in range(stages + 1)]
    alive = torch.ones(1, r, dtype=torch.bool, device=t_vals.device)
    out = None
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        if hi <= lo:
            continue
        keep = torch.zeros(1, r, s, dtype=torch.bool, device=t_vals.device)
        keep[:, :, lo:hi] = alive[..., None]
        out = runner.points(feats, src_K, src_c2w, rays, t_vals, keep, out)
        if hi < s and termination > 0:
            optical = (deltas[..., :hi] * out[0][..., :hi].clamp(min=0)).clamp(max=MAX_OPTICAL_DEPTH).sum(-1)
            alive = alive & (torch.exp(-optical) >= termination)  # (1, R)
            if not bool(alive.any()):
                break
    sigma, rgb, logits = out
    with record_function("viewseg.rendering"):
        return volume_render(sigma, rgb, logits, t_vals, ray_norm)


def fine_samples_to_keep(t_coarse: torch.Tensor, w_coarse: torch.Tensor, t_fine: torch.Tensor,
                         fine_keep: float) -> torch.Tensor:
    """(1, R, S) bool: fine samples with a neighbouring coarse sample of weight >= fine_keep * the ray's maximum.

    Args:
        t_coarse, w_coarse: (1, R, Sc) sorted coarse samples and their weights; t_fine: (1, R, S) sorted.
    """
    if fine_keep <= 0:
        return torch.ones_like(t_fine, dtype=torch.bool)
    big = w_coarse >= fine_keep * w_coarse.amax(dim=-1, keepdim=True)  # (1, R, Sc)
    sc = t_coarse.shape[-1]
    above = torch.searchsorted(t_coarse.contiguous(), t_fine.contiguous(), right=False)  # (1, R, S) in 0 .. Sc
    left, right = (above - 1).clamp(min=0), above.clamp(max=sc - 1)
    return torch.gather(big, -1, left) | torch.gather(big, -1, right)


def render_chunk(model, runners: dict[bool, PassRunner], cfg: InferenceConfig, feats, src_K, src_c2w,
                 rays: Rays) -> RenderResult:
    """Coarse and fine passes over one chunk of rays (1, R) under ``cfg`` (deterministic samples)."""
    mcfg = model.cfg
    r = rays.num_rays
    t_coarse = stratified_samples(mcfg.near, mcfg.far, mcfg.n_coarse, (1, r), False, rays.dirs.device,
                                  rays.dirs.dtype)  # (1, R, Sc)
    coarse = _staged_coarse(runners[False], feats, src_K, src_c2w, rays, t_coarse, cfg.coarse_stages,
                            cfg.termination)
    if mcfg.n_fine == 0:
        return RenderResult(coarse=coarse, fine=None)
    t_fine = importance_samples(t_coarse, coarse.weights, mcfg.n_fine, False)  # (1, R, Sc + Sf)
    keep = fine_samples_to_keep(t_coarse, coarse.weights, t_fine, cfg.fine_keep)
    fine = runners[True].evaluate(feats, src_K, src_c2w, rays, t_fine, keep)
    return RenderResult(coarse=coarse, fine=fine)
