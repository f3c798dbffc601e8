"""The model stage's one configuration: :class:`ModelConfig`.

Every field is a plain ``str``/``int``/``float``/``bool``/``None`` so that
``yaml.safe_dump(dataclasses.asdict(cfg))`` round-trips it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from viewseg.core.retired import ANY_VALUE, Retired

#: Backbones of the DeepLabv3+ encoder that are supported: segmentation_models_pytorch encoder names, and
#: ``deeplab-r50``, the official ViewSeg encoder (detectron2's DeepLabV3+, deeplab stem; viewseg.model.deeplab).
BACKBONES = ("resnet18", "resnet34", "resnet50", "deeplab-r50")

#: ``ModelConfig.density_activation`` values.
DENSITY_ACTIVATIONS = ("relu", "softplus")
#: ``ModelConfig.semantic_skip_pool`` values.
SKIP_POOLS = ("mean", "learned")


#: The model's retired experiments (:mod:`viewseg.core.retired`), keys of :class:`ModelConfig`: a saved config
#: with one at its ``off`` value loads without it; one switched on is refused with the tag of their code.
RETIRED: tuple[Retired, ...] = (
    Retired("view_spread", off=False),
    Retired("semantic_skip_pool", values=("contrast",)),
    Retired("gate_target_weight", off=0.0),
    Retired("gate_target_px", off=ANY_VALUE),
    Retired("feature_blur", off=0),
    Retired("gravity_cues", off=False),
)


def weights_problem(backbone: str, weights: str | None) -> str | None:
    """Why encoder ``weights`` cannot be had for ``backbone``, or None: ``imagenet`` is a segmentation_models_pytorch
    download, which ``deeplab-r50`` has not. Checked by :class:`ModelConfig` and by the encoder itself (for direct
    construction)."""
    if backbone == "deeplab-r50" and weights == "imagenet":
        return ("encoder_weights 'imagenet' is a segmentation_models_pytorch download, which backbone 'deeplab-r50' "
                "has not: give a local state dict of its backbone (stem.*, res2.* ... res5.*), convert a released "
                "ViewSeg checkpoint with viewseg-convert-official, or None")
    return None


@dataclass
class ModelConfig:
    """ViewSeg: DeepLabv3+ encoder, PixelNeRF-style ResnetFC implicit function, NeRF volume rendering."""

    backbone: str = "resnet34"
    """DeepLabv3+ encoder backbone: ``resnet18``, ``resnet34``, ``resnet50`` (segmentation_models_pytorch), or
    ``deeplab-r50``: the official model's (detectron2's DeepLabV3+ on a ResNet-50 with the three-convolution deeplab
    stem, dilated multi-grid res5; the backbone of checkpoints converted by ``viewseg-convert-official``)."""

    encoder_weights: str | None = None
    """Backbone initialisation: ``None`` (random), ``"imagenet"`` (segmentation_models_pytorch's own download from the
    Hugging Face Hub; fails with an error naming the backbone when offline), or a local file path to a torchvision-style
    ResNet state dict or an smp encoder state dict (``torch.save``-d, loaded with ``weights_only=True``, or
    ``.safetensors``). Keys may carry an ``encoder.`` prefix; ``fc.*`` keys are ignored."""

    num_classes: int = 41
    """K, the number of semantic classes (logits per ray). 41 = NYU-40 + "unlabelled"."""

    feature_dim: int = 256
    """C, channels of the encoder's stride-4 feature map (DeepLabv3+ decoder channels; the paper's 256)."""

    hidden: int = 128
    """Width of every residual block of the implicit function (paper supplementary: 128)."""

    n_blocks: int = 5
    """Depth of the implicit function in residual blocks along each path from input to output:
    ``n_blocks - n_head_blocks`` trunk blocks (the first ``combine_layer`` of them per source view, any others after
    the mean over views) followed by ``n_head_blocks`` blocks in each branch."""

    combine_layer: int = 3
    """Number of trunk blocks run separately per source view, each preceded by adding ``Linear(C -> hidden)`` of that
    view's sampled feature; the views are averaged after block ``combine_layer - 1``."""

    n_head_blocks: int = 2
    """Residual blocks in each of the two branches after the trunk: colour + density, and semantics."""

    num_freqs: int = 10
    """Positional-encoding frequencies 2^0 .. 2^(num_freqs-1) (no pi factor, as the official code): the point
    encoding has 3 * (2 * num_freqs + 1) channels ([sin, cos, x])."""

    use_viewdirs: bool = True
    """Append the raw unit viewing direction (in each source camera's frame) to the point encoding: +3 channels."""

    n_coarse: int = 64
    """Stratified samples per ray for the coarse pass."""

    n_fine: int = 64
    """Importance samples per ray for the fine pass, merged with the coarse ones (64 + 64 = 128 points evaluated);
    0 disables the fine pass (``RenderResult.fine is None``)."""

    near: float = 0.1
    """Nearest sample, planar depth in metres (set globally for every scene, as the paper)."""

    far: float = 20.0
    """Farthest sample, planar depth in metres."""

    separate_fine_mlp: bool = True
    """Use a second implicit function for the fine pass (as the official code and NeRF); False shares one MLP."""

    released_quirk: bool = False
    """Reproduce the official code's indentation slip: each point gets ``lin_in(x) + sum_i lin_z[i](z)`` (averaged over
    views), then only the LAST residual block of each branch; the trunk blocks and the other head blocks exist (so a
    released checkpoint's tensors have somewhere to go) but are unused. False follows the paper."""

    semantic_weight: float = 0.04
    """lambda of the training loss L = L_rgb + lambda * L_semantic (the paper: 0.04; viewseg.model.losses)."""

    density_activation: str = field(default="relu", metadata={"choices": DENSITY_ACTIVATIONS})
    """sigma = relu(raw) (the paper, NeRF, PixelNeRF) or softplus(raw): positive everywhere, so a ray whose raw
    densities all start negative still gets a gradient (with relu such a ray renders nothing and learns nothing)."""

    depth_weight: float = 0.0
    """Weight of an optional L1 term between each pass's rendered depth and the true planar depth of the rays
    (target and source-view rays with a hit; viewseg.model.losses). The paper trains without one: 0 = off."""

    freeze_encoder_bn: bool = False
    """Keep the encoder's batch-norm layers frozen in training (running statistics used and not updated, affine
    parameters not trained; detectron2's FrozenBatchNorm), as the official code does at batch size 1. Meant
    with a pretrained encoder (``--init-encoder-from``): a random encoder's BN statistics are 0 / 1."""

    semantic_skip: bool = False
    """Add to the implicit function's semantic logits at every point a linear 2D classifier (``lin_sem``, C -> K)
    of each source view's feature sampled at the point's projection, pooled over the views
    (``semantic_skip_pool``): CloudSeg's lifted 2D labels inside the radiance field. ``--init-encoder-from`` a 2D
    segmentation run copies that run's classifier into ``lin_sem`` (otherwise it starts at zero, the paper's
    model). Not in the paper; the cpu-quality presets use it (docs/experiments.md)."""

    semantic_skip_pool: str = field(default="mean", metadata={"choices": SKIP_POOLS})
    """How the semantic skip combines the source views' 2D logits at a point: ``mean`` (every view alike) or
    ``learned``: a softmax over the views of a linear score (``skip_gate``, hidden -> 1) of each view's own hidden
    state where the views meet, so that the field can learn which views see the point. The gates start at zero
    (the mean); ``--init-from`` a ``mean`` run loads with them there. Needs ``semantic_skip``."""

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone must be one of {BACKBONES}, got {self.backbone!r}")
        problem = weights_problem(self.backbone, self.encoder_weights)
        if problem:
            raise ValueError(problem)
        for name in ("num_classes", "feature_dim", "hidden", "n_coarse"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.n_head_blocks < 1:
            raise ValueError(f"n_head_blocks must be >= 1, got {self.n_head_blocks}")
        if not 1 <= self.combine_layer <= self.n_blocks - self.n_head_blocks:
            raise ValueError(
                f"need 1 <= combine_layer <= n_blocks - n_head_blocks, got combine_layer={self.combine_layer}, "
                f"n_blocks={self.n_blocks}, n_head_blocks={self.n_head_blocks}"
            )
        if self.n_fine < 0 or self.num_freqs < 0:
            raise ValueError("n_fine and num_freqs must be >= 0")
        if self.n_fine > 0 and self.n_coarse < 3:
            raise ValueError(f"importance sampling needs n_coarse >= 3, got {self.n_coarse}")
        if not 0.0 < self.near < self.far:
            raise ValueError(f"need 0 < near < far, got near={self.near}, far={self.far}")
        if self.density_activation not in DENSITY_ACTIVATIONS:
            raise ValueError(f"density_activation must be one of {DENSITY_ACTIVATIONS}, "
                             f"got {self.density_activation!r}")
        if self.semantic_skip and self.released_quirk:
            raise ValueError("semantic_skip needs released_quirk off (the released model has no such layer)")
        if self.semantic_skip_pool not in SKIP_POOLS:
            raise ValueError(f"semantic_skip_pool must be one of {SKIP_POOLS}, got {self.semantic_skip_pool!r}")
        if self.semantic_skip_pool != "mean" and not self.semantic_skip:
            raise ValueError(f"semantic_skip_pool={self.semantic_skip_pool!r} needs semantic_skip on "
                             f"(without the skip, set semantic_skip_pool=mean too)")
        if not self.depth_weight >= 0:
            raise ValueError(f"depth_weight must be >= 0, got {self.depth_weight}")

    @property
    def trunk_blocks(self) -> int:
        """Blocks before the two branches (``n_blocks - n_head_blocks``)."""
        return self.n_blocks - self.n_head_blocks
