"""The model stage's one configuration: :class:`ModelConfig`.

Every field is a plain ``str``/``int``/``float``/``bool``/``None`` so that
``yaml.safe_dump(dataclasses.asdict(cfg))`` round-trips it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Backbones of the DeepLabv3+ encoder that are supported: segmentation_models_pytorch encoder names, and
#: ``deeplab-r50``, the official ViewSeg encoder (detectron2's DeepLabV3+, deeplab stem; viewseg.model.deeplab).
BACKBONES = ("resnet18", "resnet34", "resnet50", "deeplab-r50")

#: ``ModelConfig.density_activation`` values.
DENSITY_ACTIVATIONS = ("relu", "softplus")
SKIP_POOLS = ("mean", "learned", "contrast")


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
    """Add to the implicit function's semantic logits at every point the mean over source views of a linear 2D
    classifier (``lin_sem``, C -> K) of the view's feature sampled at the point's projection: CloudSeg's lifted 2D
    labels inside the radiance field, which then only has to learn where the surfaces are and what to correct.
    ``--init-encoder-from`` a 2D segmentation run copies that run's classifier into ``lin_sem`` (otherwise it
    starts at zero, the paper's model). Not in the paper: the paper preset keeps it off."""

    semantic_skip_pool: str = field(default="mean", metadata={"choices": SKIP_POOLS})
    """How the semantic skip combines the source views' 2D logits at a point: ``mean`` (every view alike, also a
    view the point projects outside of or that sees another surface in front of it) or ``learned``: a softmax over
    the views of a linear score (``skip_gate``, hidden -> 1) of each view's own hidden state at the views'
    combination, so the field can learn which views see the point. ``contrast``: ``learned``, and each view's score
    also gets a linear map (``skip_contrast``, hidden -> 1) of how its state differs from the views' mean there
    (per channel the absolute deviation), so that a view out of line with the others, as a perturbed source camera
    is, can be told from one that agrees. Measured at 300 fine-tuning steps (README, "Fine-tuning variants"), it did
    not help noise-aware training, and ``benchmarks/view_weights.py`` found that neither pool's gates weigh a
    perturbed view down. The gates start at zero (the mean), and a
    checkpoint without them (``--init-from`` a ``mean`` or ``learned`` run) loads with the missing ones at that
    start."""

    view_spread: bool = False
    """Add to the state where the source views meet a linear map (``lin_spread``, hidden -> hidden, zero at the
    start) of how much the views' states disagree there: per channel, the mean absolute deviation over views from
    their mean (IBRNet's variance cue, in a form whose gradient stays finite when the views agree). The mean alone
    cannot tell a point every view sees alike from one where they contradict each other, as they do off the
    surfaces and when source cameras are perturbed, so noise-aware training may have nothing to learn to hedge
    from. Measured at 300 fine-tuning steps with ``optim.zero_start_lr_scale=10`` (README, "Fine-tuning
    variants"), noise-aware training with it did worse under noise than clean training (-1.21 mIoU, interval
    excluding 0); 9-22% more time per training step on two VMs (README). A checkpoint without it (``--init-from``) loads with
    ``lin_spread`` at zero, computing what the checkpoint did. Not in the paper: every preset keeps it off."""

    gate_target_weight: float = 0.0
    """Weight of a loss that tells the learned view gates (``semantic_skip_pool`` ``learned`` or ``contrast``) how
    far each source view is off, on the steps of noise-aware training with perturbed cameras (which know the true
    ones, ``PairSample.src_true_c2w``): at the true surface point of every target ray with a depth, the KL
    divergence from the target weights ``softmax_v(-d_v / gate_target_px)`` to the pool's weights of the views,
    ``d_v`` the distance in pixels between the point's projections into view v with its perturbed and its true
    camera (views it projects outside of in either get target weight 0; occlusion is not modelled), averaged over
    such points and the passes (``viewseg.model.losses.gate_target_loss``). A perturbed view's features are
    displaced by ``d_v``, and ``benchmarks/view_weights.py`` found no gate that learned to weigh such a view down
    unaided. It acts on no other step, so a clean-trained run is the same with it on or off. 0 = off (every
    preset; not in the paper). Measured at 1 with the contrast pool, 300 fine-tuning steps on the quality
    benchmark's seed-0 rooms (README, "Fine-tuning variants"): noise- minus clean-trained at 10 deg +0.24 [-0.27,
    +0.67] and +0.23 [-0.29, +0.74] mIoU for two training seeds (noise-trained against the same recipe without
    the term: +0.40 [-0.38, +1.35] and +1.31 [+0.87, +1.80], depth 2.9 and 3.6 cm better); the gates still do not
    weigh a perturbed view
    down, and ``benchmarks/gate_probe.py`` found no gate head that learns the displacement from the views' states
    when every view is perturbed."""

    feature_blur: int = 0
    """Let the implicit function read, besides each source view's feature at a point's projection, the mean of the
    features around it: each pass's latent maps (the lin_z and semantic-skip projections of the features) are mixed,
    per channel, with their mean over a ``feature_blur`` x ``feature_blur`` window of feature cells (odd, >= 3; a
    cell is 4 px of the encoder input), by a learned weight that starts at 0 (``viewseg.model.feature_blur``). A
    perturbed source camera displaces a point's projection (10 deg: up to 19 px at 128x96), and a point's features
    cannot say by how much; the blurred features are a hedge that noise-aware training can learn to lean on. 0 =
    off (every preset; not in the paper). A checkpoint without it (``--init-from``) loads with the mix at 0,
    computing what the checkpoint did. Measured at 5, 300 fine-tuning steps on the quality benchmark's seed-0 rooms
    (README, "Fine-tuning variants"): the noise-trained model learned the same small mix as the clean-trained one
    (about +0.13 on the skip's channels), noise- minus clean-trained at 10 deg +0.00 [-0.85, +0.80] mIoU, and the
    clean-trained model 0.86 mIoU [0.49, 1.26] below the preset's."""

    gravity_cues: bool = False
    """Give the implicit function, per source view, three cues that a perturbed source rotation leaves exact
    (``viewseg.model.encoding.gravity_encoding``): the point's height above the view's camera centre, its
    horizontal distance from it, and the world Z of the target ray's direction (the world is Z-up). The point
    encoding in the camera's frame tilts with the camera; rotation noise (``viewseg.trajectories.noise``) moves
    neither the centres nor the target ray. Clean training has no reason to prefer the exact cues over the
    tilted frame, noise-aware training does, so this is a hedge noise-aware training can learn that clean training
    does not. A linear layer (``lin_gravity``, 27 -> hidden, initialised as ``lin_in``) adds them to each view's
    first state; a checkpoint without it (``--init-from``) loads with it at zero, computing what the checkpoint
    did. Off in every preset (not in the paper). Measured at 300 fine-tuning steps on the quality benchmark's
    seed-0 rooms (README, "Fine-tuning variants"): turned on from pre-training, noise- minus clean-trained at 10 deg
    +0.59 [+0.09, +1.08], -0.32 [-0.71, +0.04] and +0.25 [-0.16, +0.66] mIoU with three training seeds (+0.17
    [-0.94, +1.26] over them), the clean-trained models 22.34, 19.56 and 23.02 mIoU (the preset's of the same
    seeds 19.54, 17.71 and 21.17); turned on only for fine-tuning (loaded at zero) the layer hardly moves and the
    recipe is the preset's."""

    gate_target_px: float = 4.0
    """The temperature of ``gate_target_weight``'s target, in pixels at the training resolution: views off by
    this much more than another get e^-1 times its weight (4 px: one cell of the stride-4 feature maps)."""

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
        if self.view_spread and self.released_quirk:
            raise ValueError("view_spread needs released_quirk off (the released model has no such layer)")
        if not self.gate_target_weight >= 0 or not self.gate_target_px > 0:
            raise ValueError(f"need gate_target_weight >= 0 and gate_target_px > 0, got {self.gate_target_weight} "
                             f"and {self.gate_target_px}")
        if self.gate_target_weight > 0 and self.semantic_skip_pool == "mean":
            raise ValueError("gate_target_weight > 0 needs learned view gates (semantic_skip_pool learned or "
                             "contrast); the mean pool has none")
        if self.feature_blur and (self.feature_blur < 3 or self.feature_blur % 2 == 0):
            raise ValueError(f"feature_blur must be 0 (off) or an odd window >= 3 in feature cells, "
                             f"got {self.feature_blur}")
        if self.feature_blur and self.released_quirk:
            raise ValueError("feature_blur needs released_quirk off (the released model has no such layer)")
        if self.gravity_cues and self.released_quirk:
            raise ValueError("gravity_cues needs released_quirk off (the released model has no such layer)")
        if not self.depth_weight >= 0:
            raise ValueError(f"depth_weight must be >= 0, got {self.depth_weight}")

    @property
    def trunk_blocks(self) -> int:
        """Blocks before the two branches (``n_blocks - n_head_blocks``)."""
        return self.n_blocks - self.n_head_blocks
