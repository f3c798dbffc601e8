"""ViewSeg model: DeepLabv3+ source-view features, a semantic radiance field, volume rendering.

Glossary of dimension letters used in shapes throughout ``viewseg.model``:

====  =====================================================================================
B     batch (scenes / source-target groups)
V     source views per batch element
R     rays per batch element (of any camera: target and source views may be mixed)
S     samples per ray (n_coarse for the coarse pass, n_coarse + n_fine for the fine pass)
N     points per batch element and view (R * S, flattened)
K     semantic classes
C     channels of the encoder feature map (256)
L     latent-term channels of the implicit function (combine_layer * hidden)
H, W  image height and width in pixels (source: encoder input; h, w = H/4, W/4 feature map)
====  =====================================================================================

Frames and units follow :mod:`viewseg.core.camera`: Replica Z-up world in metres, ``c2w_opencv`` poses
(x right, y down, z forward), pixel-corner coordinates (pixel (i, j) centred at (j + 0.5, i + 0.5)), and planar
z-depth. Ray directions have camera-frame z = 1, so the ray parameter t, near/far and rendered depth are planar.

Data flow of one training step::

    feats = model.encode(src_rgb)                               # (B, V, 3, H, W) -> (B, V, C, H/4, W/4)
    out = model.render_rays(feats, src_K, src_c2w, rays, perturb=True)
    out.coarse.rgb, out.fine.semantic_logits, out.final.depth   # (B, R, 3), (B, R, K), (B, R)
"""

from viewseg.model.config import BACKBONES, ModelConfig
from viewseg.model.encoder import IMAGENET_MEAN, IMAGENET_STD, SegmentationEncoder, load_backbone_weights
from viewseg.model.encoding import encoding_dim, point_encoding, positional_encoding
from viewseg.model.mlp import ResidualBlock, ResnetFC
from viewseg.model.projection import project_to_grid, sample_features
from viewseg.model.runtime import prepare_device, resolve_device, tune_cpu_allocator
from viewseg.model.rendering import render_weights, volume_render
from viewseg.model.sampling import importance_samples, sample_pdf, stratified_samples
from viewseg.model.types import ImageResult, PointOutputs, RayOutputs, Rays, RenderResult, SourceFeatures
from viewseg.model.viewseg import ViewSeg, render_image

__all__ = [
    "BACKBONES",
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "ImageResult",
    "ModelConfig",
    "PointOutputs",
    "RayOutputs",
    "Rays",
    "RenderResult",
    "ResidualBlock",
    "ResnetFC",
    "SegmentationEncoder",
    "SourceFeatures",
    "ViewSeg",
    "encoding_dim",
    "importance_samples",
    "load_backbone_weights",
    "point_encoding",
    "positional_encoding",
    "project_to_grid",
    "render_image",
    "render_weights",
    "sample_features",
    "sample_pdf",
    "stratified_samples",
    "prepare_device",
    "resolve_device",
    "tune_cpu_allocator",
    "volume_render",
]
