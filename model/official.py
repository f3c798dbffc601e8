"""The released ViewSeg checkpoints (facebookresearch/viewseg) mapped onto this project's ViewSeg model.

The official training script saves ``torch.save({"model": state_dict, "optimizer": ..., "stats": bytes})``, the
state dict of its ``SemanticRadianceFieldRenderer`` (keys with a ``module.`` prefix when saved from
DistributedDataParallel; the official loader strips it, so does :func:`official_state_dict`). Its modules:

* ``scene_encoder.model``: detectron2's DeepLabV3+ (``backbone.*``, ``sem_seg_head.*``) -> ``encoder.*``, the
  ``deeplab-r50`` backbone of :mod:`viewseg.model.deeplab`;
* ``_implicit_function.{coarse,fine}.mlp_xyz``: PixelNeRF's ResnetFC with two heads (``lin_in``, ``lin_z.i``,
  ``blocks.i``, ``semantic_blocks.i``, ``lin_out``, ``lin_out_semantic``) -> ``mlp_coarse`` / ``mlp_fine``
  (:class:`~viewseg.model.mlp.ResnetFC`), run with ``released_quirk=True``;
* the rest holds no weight the released model uses (:data:`IGNORED`, each with its reason).

:data:`ENCODER_RULES` and :func:`mlp_rules` are the mapping table, written from the project's side: for every
tensor of the project's model, the official key it comes from (``T`` = trunk blocks = ``n_blocks - 2``):

    project key                                   <- official key (after ``module.``)
    encoder.encoder.stem.convK.weight             <- scene_encoder.model.backbone.stem.convK.weight
    encoder.encoder.stem.bnK.*                    <- scene_encoder.model.backbone.stem.convK.norm.*
    encoder.encoder.resS.B.convK.weight           <- scene_encoder.model.backbone.resS.B.convK.weight
    encoder.encoder.resS.B.bnK.*                  <- scene_encoder.model.backbone.resS.B.convK.norm.*
    encoder.encoder.resS.0.downsample.0.weight    <- scene_encoder.model.backbone.resS.0.shortcut.weight
    encoder.encoder.resS.0.downsample.1.*         <- scene_encoder.model.backbone.resS.0.shortcut.norm.*
    encoder.decoder.*                             <- scene_encoder.model.sem_seg_head.decoder.*
    mlp_P.lin_in.*, mlp_P.lin_z.i.*               <- _implicit_function.P.mlp_xyz.lin_in.*, .lin_z.i.*
    mlp_P.trunk.i.*            (i < T)            <- _implicit_function.P.mlp_xyz.blocks.i.*
    mlp_P.rgb_head.i.*                            <- _implicit_function.P.mlp_xyz.blocks.(T+i).*
    mlp_P.sem_head.i.*                            <- _implicit_function.P.mlp_xyz.semantic_blocks.(T+i).*
    mlp_P.rgb_out.*, mlp_P.sem_out.*              <- _implicit_function.P.mlp_xyz.lin_out.*, .lin_out_semantic.*

(P = coarse / fine.) One tensor changes on the way: ``lin_in.weight``. The official field encodes points and view
directions in PyTorch3D's view frame (+X left, +Y up), this project in OpenCV's camera frame (+X right, +Y down):
the columns of sin(2^k x), sin(2^k y), raw x, y and view direction x, y change sign (sin is odd, cos even), so the
converted layer computes the same function of the same physical point (:func:`pytorch3d_to_opencv_lin_in`).

Which blocks run: with the released quirk only ``blocks[-1]`` and ``semantic_blocks[-1]`` (our ``rgb_head[-1]``,
``sem_head[-1]``). The unused ``blocks[:-1]`` and ``semantic_blocks[T:-1]`` are carried over too (the official
code gives them no gradient, so they should still hold their initialisation, whose zero ``fc_1`` makes each block an
identity; only the real files can confirm it); ``semantic_blocks[:T]`` have no place here and are dropped.

Sampling: the official scripts build the renderer with ``n_pts_per_ray_fine = n_pts_per_ray = 64`` and the fine
raysampler adds the 64 coarse samples: 64 coarse + 128 fine points, i.e. ``n_coarse=64, n_fine=64`` here
(:data:`RELEASED_SAMPLING`); near 0.1, far 20 (``configs/viewseg_hypersim_base.yaml``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import torch

from viewseg.core.io import FileFormatError
from viewseg.model.config import ModelConfig
from viewseg.model.encoder import DEEPLAB_R50, read_weights_file

#: The official configs' sampling, as :class:`ModelConfig` fields (see the module docstring).
RELEASED_SAMPLING = dict(n_coarse=64, n_fine=64, near=0.1, far=20.0)

#: Residual blocks of each branch after the trunk (the paper's 2; with the quirk only the last one runs).
HEAD_BLOCKS = 2

_BB = "scene_encoder.model.backbone."
_MLP = r"_implicit_function.\1.mlp_xyz."

#: (project key pattern, official key template) of the encoder.
ENCODER_RULES: tuple[tuple[str, str], ...] = (
    (r"encoder\.encoder\.stem\.conv(\d)\.weight", _BB + r"stem.conv\1.weight"),
    (r"encoder\.encoder\.stem\.bn(\d)\.(\w+)", _BB + r"stem.conv\1.norm.\2"),
    (r"encoder\.encoder\.(res\d\.\d+)\.conv(\d)\.weight", _BB + r"\1.conv\2.weight"),
    (r"encoder\.encoder\.(res\d\.\d+)\.bn(\d)\.(\w+)", _BB + r"\1.conv\2.norm.\3"),
    (r"encoder\.encoder\.(res\d\.\d+)\.downsample\.0\.weight", _BB + r"\1.shortcut.weight"),
    (r"encoder\.encoder\.(res\d\.\d+)\.downsample\.1\.(\w+)", _BB + r"\1.shortcut.norm.\2"),
    (r"encoder\.decoder\.(.+)", r"scene_encoder.model.sem_seg_head.decoder.\1"),
)

#: Official keys that hold nothing the released model computes with: (pattern, reason).
IGNORED: tuple[tuple[str, str], ...] = (
    (r"scene_encoder\.model\.sem_seg_head\.predictor\.(weight|bias)",
     "the ADE20k pre-training classifier; ViewSeg runs the head decoder-only"),
    (r"_renderer\..+", "ray samplers' cached pixel grids (buffers of the image size)"),
    (r"_implicit_function\.(coarse|fine)\.harmonic_embedding_(xyz|dir)\._frequencies",
     "positional-encoding frequencies 2^k (fixed; lin_in's width fixes their count)"),
    (r"_implicit_function\.(coarse|fine)\.(intermediate_linear|density_layer|color_layer)\..+",
     "NeRF layers the semantic field inherits and never calls (resnetfc=True)"),
    (r"(mlp_xyz|intermediate_linear|density_layer|color_layer|harmonic_embedding_(xyz|dir))\..+",
     "the renderer's own NeRF field (it subclasses NeuralRadianceField), never called"),
)


def mlp_rules(n_blocks: int) -> tuple[tuple[str, str], ...]:
    """(project key pattern, official key template) of both implicit functions, for ``n_blocks`` official
    blocks per branch (trunk ``T = n_blocks - HEAD_BLOCKS``)."""
    trunk = n_blocks - HEAD_BLOCKS
    p = r"mlp_(coarse|fine)\."
    rules = [(p + r"(lin_in|lin_z\.\d+)\.(weight|bias)", _MLP + r"\2.\3"),
             (p + r"trunk\.(\d+)\.(fc_[01]\.(weight|bias))", _MLP + r"blocks.\2.\3"),
             (p + r"rgb_out\.(weight|bias)", _MLP + r"lin_out.\2"),
             (p + r"sem_out\.(weight|bias)", _MLP + r"lin_out_semantic.\2")]
    for i in range(HEAD_BLOCKS):
        rules.append((p + rf"rgb_head\.{i}\.(fc_[01]\.(weight|bias))", _MLP + rf"blocks.{trunk + i}.\2"))
        rules.append((p + rf"sem_head\.{i}\.(fc_[01]\.(weight|bias))", _MLP + rf"semantic_blocks.{trunk + i}.\2"))
    return tuple(rules)


def unused_semantic_blocks(n_blocks: int) -> tuple[str, str]:
    """The ignore rule of ``semantic_blocks[:T]``, which have no counterpart here."""
    trunk = n_blocks - HEAD_BLOCKS
    return (rf"_implicit_function\.(coarse|fine)\.mlp_xyz\.semantic_blocks\.({'|'.join(map(str, range(trunk)))})\..+",
            "semantic blocks before the head: never run by the released model, no counterpart here")


class OfficialCheckpointError(FileFormatError):
    """A released checkpoint that does not fit: the message names the file and lists the keys (unknown, missing,
    wrong shape, non-finite) or the layout problem."""


@dataclass(frozen=True)
class MappedTensor:
    """One tensor of the conversion: where it comes from, where it goes, what was done to it."""

    official: str
    project: str
    transform: str = ""
    """``""`` (copied) or ``"pytorch3d->opencv columns"`` (:func:`pytorch3d_to_opencv_lin_in`)."""


@dataclass
class OfficialConversion:
    """The result of :func:`convert_official_state`."""

    config: ModelConfig
    """The project model the weights are for (``backbone="deeplab-r50"``, ``released_quirk=True``)."""
    state: dict[str, torch.Tensor]
    """The project model's complete state dict (``ViewSeg(config).load_state_dict(state)`` is strict)."""
    mapped: list[MappedTensor] = field(default_factory=list)
    """Every project tensor and the official key it came from."""
    ignored: list[tuple[str, str]] = field(default_factory=list)
    """(official key, reason) of every official tensor left out."""
    filled: list[str] = field(default_factory=list)
    """Project buffers the file may lack and that were set to 0: ``num_batches_tracked`` of batch norms saved as
    detectron2's FrozenBatchNorm (which has none)."""


def official_state_dict(obj, source: str | Path) -> dict[str, torch.Tensor]:
    """The model state dict of a loaded official checkpoint: ``obj["model"]`` (or ``obj`` itself when it is a
    state dict), a ``module.`` prefix stripped from every key."""
    if isinstance(obj, dict) and isinstance(obj.get("model"), dict):
        state = obj["model"]
    elif isinstance(obj, dict) and obj and all(isinstance(v, torch.Tensor) for v in obj.values()):
        state = obj
    else:
        keys = sorted(map(str, obj))[:8] if isinstance(obj, dict) else []
        raise OfficialCheckpointError(source, "expected the official training checkpoint (a dict with 'model': the "
                                      f"state dict) or a state dict; got {type(obj).__name__}"
                                      + (f" with keys {keys}" if keys else ""))
    bad = sorted(str(k) for k, v in state.items() if not isinstance(k, str) or not isinstance(v, torch.Tensor))
    if bad:
        raise OfficialCheckpointError(source, f"the state dict holds {len(bad)} entries that are not named tensors: "
                                              f"{bad[:8]}")
    return {k[len("module."):] if k.startswith("module.") else k: v for k, v in state.items()}


def read_official_checkpoint(path: str | Path) -> dict[str, torch.Tensor]:
    """The model state dict of a released checkpoint file, read with ``torch.load(weights_only=True)`` only
    (:func:`viewseg.model.encoder.read_weights_file`; a pickle that would run code raises its WeightsFileError)."""
    path = Path(path)
    if not path.is_file():
        raise OfficialCheckpointError(path, "no such file (the official checkpoint, e.g. "
                                            "checkpoints/<experiment>/checkpoint.pth)")
    advice = ("the released files hold tensors and plain containers only; if this one does not, load it where you "
              "trust it and save torch.save({'model': ckpt['model']}, FILE)")
    return official_state_dict(read_weights_file(path, advice), path)


def released_model_config(state: dict[str, torch.Tensor], source: str | Path = "<state dict>") -> ModelConfig:
    """The project config of the released model, read off the implicit function's shapes (classes, width,
    latent channels, blocks, combine layer, positional-encoding frequencies) plus :data:`RELEASED_SAMPLING`."""
    pre = "_implicit_function.coarse.mlp_xyz."
    need = [pre + "lin_in.weight", pre + "lin_out_semantic.weight", pre + "lin_z.0.weight"]
    if missing := [k for k in need if k not in state]:
        raise OfficialCheckpointError(source, f"not a ViewSeg (resnetfc) checkpoint: missing keys {missing}")
    hidden, d_in = state[need[0]].shape
    num_classes = state[need[1]].shape[0]
    feature_dim = state[need[2]].shape[1]
    combine = len({k for k in state if re.fullmatch(re.escape(pre) + r"lin_z\.\d+\.weight", k)})
    n_blocks = len({k for k in state if re.fullmatch(re.escape(pre) + r"blocks\.\d+\.fc_0\.weight", k)})
    if d_in % 3 or d_in < 3:
        raise OfficialCheckpointError(source, f"{need[0]} has {d_in} input channels: not 3 (2F + 1) (+ 3) of a "
                                              f"positional encoding")
    use_viewdirs = d_in % 6 == 0  # 3 (2F + 1) point channels, + 3 direction channels
    num_freqs = (d_in - (6 if use_viewdirs else 3)) // 6
    try:
        return ModelConfig(backbone=DEEPLAB_R50, num_classes=num_classes, feature_dim=feature_dim, hidden=hidden,
                           n_blocks=n_blocks, combine_layer=combine, n_head_blocks=HEAD_BLOCKS, num_freqs=num_freqs,
                           use_viewdirs=use_viewdirs, separate_fine_mlp=True, released_quirk=True,
                           density_activation="relu", **RELEASED_SAMPLING)
    except ValueError as e:
        raise OfficialCheckpointError(source, f"its implicit function ({n_blocks} blocks, {combine} lin_z) does not "
                                              f"fit: {e}") from None


def pytorch3d_to_opencv_lin_in(weight: torch.Tensor, num_freqs: int, use_viewdirs: bool) -> torch.Tensor:
    """``lin_in.weight`` (hidden, d_in) of points in PyTorch3D's view frame -> the same layer for points in OpenCV's
    camera frame (x and y negated): the columns of sin(2^k x_c), raw x_c and direction x_c for c = x, y change
    sign, cos columns stay (layout of :func:`viewseg.model.encoding.positional_encoding`)."""
    f = num_freqs
    sign = torch.ones(weight.shape[1], dtype=weight.dtype)
    sign[: 2 * f] = -1  # sin(2^k x), sin(2^k y): coordinate-major, frequencies fastest
    sign[6 * f: 6 * f + 2] = -1  # raw x, y
    if use_viewdirs:
        sign[6 * f + 3: 6 * f + 5] = -1  # direction x, y
    return weight * sign  # (hidden, d_in)


def _official_key(rules, key: str) -> str | None:
    for pattern, template in rules:
        if m := re.fullmatch(pattern, key):
            return m.expand(template)
    return None


def _listed(keys: list[str], limit: int = 12) -> str:
    return f"{len(keys)}: {', '.join(keys[:limit])}" + (", ..." if len(keys) > limit else "")


def convert_official_state(state: dict[str, torch.Tensor], source: str | Path = "<state dict>",
                           config: ModelConfig | None = None) -> OfficialConversion:
    """Map an official state dict (:func:`official_state_dict`) onto the project's ViewSeg model.

    Every official key must be mapped or :data:`IGNORED`, every project tensor must come from the file (except
    batch norms' ``num_batches_tracked``, set to 0 when absent), shapes must agree and values be finite;
    otherwise :class:`OfficialCheckpointError` lists the offending keys of each kind.
    """
    from viewseg.model.registry import build_method

    cfg = config or released_model_config(state, source)
    own = build_method("viewseg", replace(cfg, encoder_weights=None)).state_dict()
    rules = ENCODER_RULES + mlp_rules(cfg.n_blocks)
    ignore = IGNORED + (unused_semantic_blocks(cfg.n_blocks),)
    out = OfficialConversion(cfg, {})
    expected, missing, shapes = set(), [], []
    for key, mine in own.items():
        official = _official_key(rules, key)
        if official is None:
            raise RuntimeError(f"no mapping rule for the project key {key!r}")  # the table lags behind the model
        expected.add(official)
        if official not in state:
            if key.endswith("num_batches_tracked"):
                out.state[key] = torch.zeros_like(mine)
                out.filled.append(key)
            else:
                missing.append(official)
            continue
        theirs = state[official]
        if theirs.shape != mine.shape:
            shapes.append(f"{official} {tuple(theirs.shape)} (expected {tuple(mine.shape)})")
            continue
        transform = ""
        if re.fullmatch(r"mlp_(coarse|fine)\.lin_in\.weight", key):
            theirs = pytorch3d_to_opencv_lin_in(theirs, cfg.num_freqs, cfg.use_viewdirs)
            transform = "pytorch3d->opencv columns"
        out.state[key] = theirs.to(mine.dtype).clone()
        out.mapped.append(MappedTensor(official, key, transform))
    unknown = []
    for key in state:
        if key in expected:
            continue
        reason = next((why for pattern, why in ignore if re.fullmatch(pattern, key)), None)
        if reason is None:
            unknown.append(key)
        else:
            out.ignored.append((key, reason))
    nonfinite = sorted(m.official for m in out.mapped
                       if out.state[m.project].is_floating_point() and not torch.isfinite(out.state[m.project]).all())
    problems = [f"{what} keys {_listed(sorted(keys))}" for what, keys in
                (("unknown", unknown), ("missing", missing), ("wrong-shape", shapes), ("non-finite", nonfinite))
                if keys]
    if problems:
        raise OfficialCheckpointError(source, f"does not fit the ViewSeg model (backbone {DEEPLAB_R50}, "
                                              f"{cfg.n_blocks} blocks, {cfg.num_classes} classes): "
                                              + "; ".join(problems))
    return out
