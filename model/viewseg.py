"""ViewSeg: encode source views once, query the implicit function along rays of any camera, volume render.

The module is stateless: poses and features go in as arguments on every call (no ``encode()`` that stores state).
Hot path: all batch elements, source views, rays and samples go through single tensor operations (one bilinear
gather for all views, one MLP call per pass); the only Python loops are over the two passes and the residual
blocks. The slow, obvious versions the tests compare against are in ``tests/reference/``.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.profiler import record_function

from viewseg.core.camera_torch import pixel_grid, rays_for_pixels, rotate_to_camera, world_to_camera
from viewseg.model.checkpoint import CheckpointError, load_encoder_state
from viewseg.model.config import RETIRED, ModelConfig
from viewseg.model.encoder import FEATURE_STRIDE, SegmentationEncoder
from viewseg.model.encoding import encoding_dim, point_encoding
from viewseg.model.inference import EXACT, InferenceConfig, PassRunner, render_chunk
from viewseg.model.method import Method, TargetPrediction
from viewseg.model.mlp import ResnetFC
from viewseg.model.runtime import CompiledOrEager
from viewseg.model.projection import project_to_grid, sample_features
from viewseg.model.rendering import volume_render
from viewseg.model.sampling import importance_samples, stratified_samples
from viewseg.model.types import ImageResult, PointOutputs, RayOutputs, Rays, RenderResult, SourceFeatures

#: Per pass (False = coarse, True = fine): lin_z-projected feature maps (B, V, L, h, w) and their bias (L,).
_LatentMaps = dict[bool, tuple[torch.Tensor, torch.Tensor]]


class ViewSeg(nn.Module, Method):
    """The ViewSeg model (Qian et al., CVPR 2022): DeepLabv3+ features -> semantic radiance field -> rendering."""

    config_cls = ModelConfig
    trains_on = "pairs"
    retired_options = RETIRED
    zero_start_layers = ("skip_gate",)
    """The learned view gates: ``--init-from`` a ``semantic_skip_pool=mean`` run starts them at zero, the mean."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = SegmentationEncoder(cfg.backbone, cfg.feature_dim, cfg.encoder_weights)
        self.mlp_coarse = self._make_mlp()
        self.mlp_fine = self._make_mlp() if cfg.n_fine > 0 and cfg.separate_fine_mlp else None
        self.inference = InferenceConfig()
        """How :func:`render_image` (and so :meth:`predict`) evaluates whole images; not part of the weights."""
        if cfg.freeze_encoder_bn:
            for bn in self._encoder_batch_norms():
                bn.requires_grad_(False)

    def _encoder_batch_norms(self) -> list[nn.Module]:
        return [m for m in self.encoder.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]

    def train(self, mode: bool = True) -> "ViewSeg":
        """``nn.Module.train``; with ``freeze_encoder_bn`` the encoder's batch norms stay in eval mode."""
        super().train(mode)
        if self.cfg.freeze_encoder_bn:
            for bn in self._encoder_batch_norms():
                bn.eval()
        return self

    def _make_mlp(self) -> ResnetFC:
        cfg = self.cfg
        return ResnetFC(
            d_in=encoding_dim(cfg.num_freqs, cfg.use_viewdirs),
            d_latent=cfg.feature_dim,
            hidden=cfg.hidden,
            num_classes=cfg.num_classes,
            trunk_blocks=cfg.trunk_blocks,
            combine_layer=cfg.combine_layer,
            n_head_blocks=cfg.n_head_blocks,
            released_quirk=cfg.released_quirk,
            density_activation=cfg.density_activation,
            semantic_skip=cfg.semantic_skip,
            semantic_skip_pool=cfg.semantic_skip_pool,
        )

    def mlp(self, fine: bool) -> ResnetFC:
        """The implicit function of the coarse (False) or fine (True) pass."""
        return self.mlp_fine if fine and self.mlp_fine is not None else self.mlp_coarse

    def compile_point_mlps(self) -> None:
        """Evaluate the implicit functions through ``torch.compile`` from now on (training and :meth:`query_points`;
        parameters shared, nothing in the state dict changes). See :class:`viewseg.model.runtime.CompiledOrEager`."""
        self.__dict__["_compiled_mlps"] = {fine: CompiledOrEager(self.mlp(fine), "point MLP", dynamic=True)
                                           for fine in (False, True)}

    def compile_for_training(self) -> bool:
        """:meth:`compile_point_mlps` (the method interface's hook for ``TrainConfig.compile``)."""
        self.compile_point_mlps()
        return True

    @property
    def ddp_find_unused_parameters(self) -> bool:
        """With ``released_quirk`` the implicit function's trunk leaves blocks unused (:mod:`viewseg.model.mlp`)."""
        return self.cfg.released_quirk

    def set_inference(self, mode: str) -> None:
        """``fast``: :class:`~viewseg.model.inference.InferenceConfig`'s defaults; ``compiled``: those with
        ``compile=True``; ``exact``: :data:`~viewseg.model.inference.EXACT` (every sample, float32)."""
        modes = {"fast": InferenceConfig(), "compiled": InferenceConfig(compile=True), "exact": EXACT}
        if mode not in modes:
            raise ValueError(f"inference mode must be one of {', '.join(modes)}, got {mode!r}")
        self.inference = modes[mode]

    @property
    def num_classes(self) -> int:
        """``model.num_classes``."""
        return self.cfg.num_classes

    def init_encoder_from(self, ckpt, log=print) -> int:
        """The checkpoint's ``encoder.*`` weights (:func:`~viewseg.model.checkpoint.load_encoder_state`) and, with
        ``model.semantic_skip``, its 2D classifier as the skip (:meth:`_init_semantic_skip`)."""
        return load_encoder_state(self.encoder, ckpt, log) + self._init_semantic_skip(ckpt, log)

    def _init_semantic_skip(self, ckpt, log) -> int:
        """Copy a 2D network's ``classifier`` (1x1 convolution C -> K) into the semantic skip (``lin_sem``) of each
        implicit function that has one; returns the number of tensors copied. CheckpointError naming the file when
        the model has a skip and the checkpoint's classifier is missing or has another number of classes."""
        mlps = [m for m in (self.mlp_coarse, self.mlp_fine) if m is not None and m.lin_sem is not None]
        if not mlps:
            return 0
        w, b = ckpt.model.get("classifier.weight"), ckpt.model.get("classifier.bias")
        if w is None or b is None:
            raise CheckpointError(f"{ckpt.path}: has no classifier.* weights (method {ckpt.config.get('method')!r}) "
                                  f"for model.semantic_skip: initialise the encoder from a 2D segmentation (seg2d) "
                                  f"run")
        lin = mlps[0].lin_sem
        if tuple(w.shape[:2]) != tuple(lin.weight.shape) or tuple(b.shape) != tuple(lin.bias.shape):
            raise CheckpointError(f"{ckpt.path}: its classifier maps {w.shape[1]} channels to {w.shape[0]} classes; "
                                  f"model.semantic_skip needs {lin.weight.shape[1]} -> {lin.weight.shape[0]}")
        with torch.no_grad():
            for m in mlps:
                m.lin_sem.weight.copy_(w.reshape(lin.weight.shape))
                m.lin_sem.bias.copy_(b)
        log(f"init-encoder-from {ckpt.path}: its classifier ({w.shape[0]} classes) as the semantic skip of "
            f"{len(mlps)} implicit function(s)")
        return 2 * len(mlps)

    def _point_mlp(self, fine: bool):
        compiled = self.__dict__.get("_compiled_mlps")
        return compiled[fine] if compiled else self.mlp(fine)

    # ----------------------------------------------------------------------------------------------- encoding
    def encode(self, src_rgb: torch.Tensor) -> SourceFeatures:
        """(B, V, 3, H, W) RGB in [0, 1], H and W divisible by 16 -> features (B, V, C, H/4, W/4).

        Raises ValueError for other image sizes.
        """
        if src_rgb.ndim != 5 or src_rgb.shape[2] != 3:
            raise ValueError(f"src_rgb must be (B, V, 3, H, W), got {tuple(src_rgb.shape)}")
        b, v, _, h, w = src_rgb.shape
        with record_function("viewseg.encoder"):
            feats = self.encoder(src_rgb.reshape(b * v, 3, h, w))  # (B*V, C, H/4, W/4)
        if feats.shape[-2:] != (h // FEATURE_STRIDE, w // FEATURE_STRIDE):
            raise RuntimeError(f"encoder returned {tuple(feats.shape)} for {h}x{w} inputs, expected stride 4")
        return SourceFeatures(features=feats.reshape(b, v, *feats.shape[1:]), image_size=(h, w))  # (B, V, C, h, w)

    # ------------------------------------------------------------------------------------------ point queries
    def _latent_map(self, feats: SourceFeatures, fine: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """Apply a pass's stacked lin_z to the feature maps (see :mod:`viewseg.model.mlp`): (B, V, L, h, w), (L,)."""
        weight, bias = self.mlp(fine).latent_projection()  # (L, C), (L,)
        return torch.einsum("lc,bvchw->bvlhw", weight, feats.features), bias  # (B, V, L, h, w), (L,)

    def _latent_maps(self, feats: SourceFeatures) -> _LatentMaps:
        """Both passes' projected maps, computed once per encoding (render_image reuses them over chunks)."""
        return {fine: self._latent_map(feats, fine) for fine in ((False, True) if self.cfg.n_fine > 0 else (False,))}

    def _encode_points(
        self, points_cam: torch.Tensor, viewdirs: torch.Tensor, src_c2w: torch.Tensor, n_samples: int
    ) -> torch.Tensor:
        """(B, V, R*S, 3) camera-frame points, (B, R, 3) unit world view dirs -> (B, V, R*S, d_in)."""
        if not self.cfg.use_viewdirs:
            return point_encoding(points_cam, None, self.cfg.num_freqs)
        b, v, n, _ = points_cam.shape
        d_cam = rotate_to_camera(viewdirs[:, None], src_c2w)  # (B, V, R, 3)
        d_cam = d_cam[:, :, :, None].expand(-1, -1, -1, n_samples, -1).reshape(b, v, n, 3)  # (B, V, R*S, 3)
        return point_encoding(points_cam, d_cam, self.cfg.num_freqs)

    def _point_inputs(self, latent: tuple[torch.Tensor, torch.Tensor], feats: SourceFeatures, src_K: torch.Tensor,
                      src_c2w: torch.Tensor, points: torch.Tensor,
                      viewdirs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The implicit function's inputs at points (B, R, S, 3): the point encodings (B, V, R*S, d_in) and the
        sampled latent terms (B, V, R*S, L), in the dtype of the pass's maps ``latent``."""
        b, r, s, _ = points.shape
        maps, bias = latent
        with record_function("viewseg.feature_sampling"):
            points_cam = world_to_camera(points.reshape(b, 1, r * s, 3), src_c2w)  # (B, V, R*S, 3)
            _, grid, valid = project_to_grid(points_cam, src_K, feats.image_size)  # (B, V, R*S, 2), (B, V, R*S)
            z_terms = sample_features(maps, grid, valid, offset=bias)  # (B, V, R*S, L): lin_z terms incl. bias
        with record_function("viewseg.mlp"):
            x = self._encode_points(points_cam, viewdirs, src_c2w, s)  # (B, V, R*S, d_in)
        dtype = maps.dtype  # the MLP's (a bf16 copy gets bf16 maps, :mod:`viewseg.model.inference`)
        return x.to(dtype), z_terms.to(dtype)

    def _query(
        self,
        fine: bool,
        latent: tuple[torch.Tensor, torch.Tensor],
        feats: SourceFeatures,
        src_K: torch.Tensor,
        src_c2w: torch.Tensor,
        points: torch.Tensor,
        viewdirs: torch.Tensor,
        mlp=None,
    ) -> PointOutputs:
        """The pass's implicit function (or ``mlp``, e.g. a compiled bfloat16 copy whose dtype ``latent`` shares)
        at points (B, R, S, 3); outputs in the points' dtype."""
        mlp = mlp if mlp is not None else self._point_mlp(fine)
        b, r, s, _ = points.shape
        x, z_terms = self._point_inputs(latent, feats, src_K, src_c2w, points, viewdirs)
        with record_function("viewseg.mlp"):
            rgb, sigma, logits = mlp(x, z_terms)  # (B, R*S, 3), (B, R*S), (B, R*S, K)
        out_dtype = points.dtype  # float32 (or float64) whatever the MLP's precision
        return PointOutputs(rgb.reshape(b, r, s, 3).to(out_dtype), sigma.reshape(b, r, s).to(out_dtype),
                            logits.reshape(b, r, s, -1).to(out_dtype))

    def query_points(
        self,
        feats: SourceFeatures,
        src_K: torch.Tensor,
        src_c2w: torch.Tensor,
        points: torch.Tensor,
        viewdirs: torch.Tensor,
        fine: bool = False,
    ) -> PointOutputs:
        """The implicit function at world points (fast path).

        Args:
            feats: from :meth:`encode`; src_K (B, V, 3, 3) at the encoder-input resolution; src_c2w (B, V, 4, 4).
            points: (B, R, S, 3) world points; viewdirs: (B, R, 3) unit world viewing direction of each ray.
            fine: use the fine pass's implicit function.
        """
        return self._query(fine, self._latent_map(feats, fine), feats, src_K, src_c2w, points, viewdirs)

    # ---------------------------------------------------------------------------------------------- rendering
    def _render_pass(
        self,
        fine: bool,
        latent: tuple[torch.Tensor, torch.Tensor],
        feats: SourceFeatures,
        src_K: torch.Tensor,
        src_c2w: torch.Tensor,
        rays: Rays,
        t_vals: torch.Tensor,
    ) -> RayOutputs:
        ray_norm = rays.dirs.norm(dim=-1)  # (B, R)
        viewdirs = rays.dirs / ray_norm[..., None]  # (B, R, 3) unit
        points = rays.origins[:, :, None] + t_vals[..., None] * rays.dirs[:, :, None]  # (B, R, S, 3)
        out = self._query(fine, latent, feats, src_K, src_c2w, points, viewdirs)
        with record_function("viewseg.rendering"):
            return volume_render(out.sigma, out.rgb, out.semantic_logits, t_vals, ray_norm)

    def _render(
        self,
        feats: SourceFeatures,
        latents: _LatentMaps,
        src_K: torch.Tensor,
        src_c2w: torch.Tensor,
        rays: Rays,
        perturb: bool,
    ) -> RenderResult:
        cfg = self.cfg
        shape = (rays.batch_size, rays.num_rays)
        t_coarse = stratified_samples(
            cfg.near, cfg.far, cfg.n_coarse, shape, perturb, rays.dirs.device, rays.dirs.dtype
        )  # (B, R, n_coarse)
        coarse = self._render_pass(False, latents[False], feats, src_K, src_c2w, rays, t_coarse)
        fine = None
        if cfg.n_fine > 0:
            t_fine = importance_samples(t_coarse, coarse.weights, cfg.n_fine, perturb)  # (B, R, n_coarse + n_fine)
            fine = self._render_pass(True, latents[True], feats, src_K, src_c2w, rays, t_fine)
        return RenderResult(coarse=coarse, fine=fine)

    def render_rays(
        self,
        feats: SourceFeatures,
        src_K: torch.Tensor,
        src_c2w: torch.Tensor,
        rays: Rays,
        perturb: bool,
    ) -> RenderResult:
        """Coarse (stratified) and fine (importance-sampled) passes over rays of any camera(s).

        Args:
            feats: :meth:`encode` of the B x V source views.
            src_K: (B, V, 3, 3) source intrinsics at the encoder-input resolution ``feats.image_size``.
            src_c2w: (B, V, 4, 4) source ``c2w_opencv``.
            rays: (B, R) rays, e.g. ``Rays(*rays_for_pixels(...))`` (:mod:`viewseg.core.camera_torch`); target
                and source-view rays may be concatenated.
            perturb: stratified jitter and random importance samples (training); False is deterministic.
        """
        _check_sources(feats, src_K, src_c2w, rays)
        return self._render(feats, self._latent_maps(feats), src_K, src_c2w, rays, perturb)

    def forward(
        self,
        src_rgb: torch.Tensor,
        src_K: torch.Tensor,
        src_c2w: torch.Tensor,
        rays: Rays,
        perturb: bool = True,
    ) -> RenderResult:
        """``render_rays(encode(src_rgb), src_K, src_c2w, rays, perturb)``; src_rgb (B, V, 3, H, W) in [0, 1]."""
        return self.render_rays(self.encode(src_rgb), src_K, src_c2w, rays, perturb)

    # ------------------------------------------------------------------ the method interface (viewseg.model.method)

    def loss(self, batch) -> "LossTerms":
        """The paper's loss (:func:`viewseg.model.losses.pair_loss`) of a batched PairSample."""
        from viewseg.model.losses import pair_loss

        return pair_loss(self, batch, self.cfg.semantic_weight, self.cfg.depth_weight)

    def predict(self, sample, src_c2w: torch.Tensor, height: int, width: int) -> TargetPrediction:
        """The target camera of ``sample`` rendered whole from its source views (:func:`render_image`)."""
        out = render_image(self, sample.src_rgb, sample.src_K, src_c2w, sample.tgt_K, sample.tgt_c2w, height, width)
        return TargetPrediction(out.semantic.cpu().numpy(), out.depth.float().cpu().numpy(),
                                out.rgb.float().clamp(0, 1).cpu().numpy())


def _check_sources(feats: SourceFeatures, src_K: torch.Tensor, src_c2w: torch.Tensor, rays: Rays) -> None:
    b, v = feats.features.shape[:2]
    if src_K.shape != (b, v, 3, 3) or src_c2w.shape != (b, v, 4, 4):
        raise ValueError(
            f"features are for B={b}, V={v} source views: need src_K (B, V, 3, 3) and src_c2w (B, V, 4, 4), got "
            f"{tuple(src_K.shape)} and {tuple(src_c2w.shape)}"
        )
    if rays.batch_size != b:
        raise ValueError(f"rays have batch size {rays.batch_size}, source features {b}")


def render_image(
    model: ViewSeg,
    src_rgb: torch.Tensor,
    src_K: torch.Tensor,
    src_c2w: torch.Tensor,
    K_t: torch.Tensor,
    c2w_t: torch.Tensor,
    height: int,
    width: int,
    chunk: int = 4096,
    inference: InferenceConfig | None = None,
) -> ImageResult:
    """Render a whole target view with bounded memory: encode once, then ``chunk`` rays at a time.

    The model is run in eval mode (BatchNorm statistics, no dropout) without perturbation and under ``no_grad``;
    its previous train/eval mode is restored afterwards.

    Args:
        src_rgb: (V, 3, H_s, W_s) source views in [0, 1]; src_K: (V, 3, 3) at (H_s, W_s); src_c2w: (V, 4, 4).
        K_t: (3, 3) target intrinsics at (height, width), which may differ from the source resolution.
        c2w_t: (4, 4) target ``c2w_opencv``.
        inference: how to evaluate the samples (:mod:`viewseg.model.inference`); None = ``model.inference``
            (default :class:`InferenceConfig`: early termination, fine samples where the coarse pass has weight,
            bf16 MLP where fast). :data:`viewseg.model.inference.EXACT` evaluates every sample in float32.
    """
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    cfg = inference if inference is not None else model.inference
    device = next(model.parameters()).device
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            feats = model.encode(src_rgb[None].to(device))
            dtype = feats.features.dtype
            src_K_b, src_c2w_b = src_K[None].to(device, dtype), src_c2w[None].to(device, dtype)  # (1, V, 3|4, 3|4)
            uv = pixel_grid(height, width, device)[None]  # (1, H*W, 2)
            rays = Rays(*rays_for_pixels(K_t[None].to(device, dtype), c2w_t[None].to(device, dtype), uv.to(dtype)))
            _check_sources(feats, src_K_b, src_c2w_b, rays)
            latents = model._latent_maps(feats)
            runners = None
            if not cfg.is_exact:
                mlp_dtype = cfg.mlp_dtype(device)
                runners = {fine: PassRunner(model, fine, latent, mlp_dtype, cfg.compile)
                           for fine, latent in latents.items()}
            parts = []
            for start in range(0, height * width, chunk):
                part = rays.slice(start, start + chunk)
                if runners is None:
                    res = model._render(feats, latents, src_K_b, src_c2w_b, part, False)
                else:
                    res = render_chunk(model, runners, cfg, feats, src_K_b, src_c2w_b, part)
                parts.append(res.final)
    finally:
        model.train(was_training)
    logits = torch.cat([p.semantic_logits[0] for p in parts]).reshape(height, width, -1)  # (H, W, K)
    return ImageResult(
        semantic=logits.argmax(dim=-1),
        semantic_logits=logits,
        depth=torch.cat([p.depth[0] for p in parts]).reshape(height, width),
        rgb=torch.cat([p.rgb[0] for p in parts]).reshape(height, width, 3),
        acc=torch.cat([p.acc[0] for p in parts]).reshape(height, width),
        points_evaluated=None if runners is None else sum(r.points_evaluated for r in runners.values()),
    )
