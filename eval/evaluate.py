"""The one evaluation loop of every method: every pair's target view, predicted whole, against the truth.

For each pair a method (:mod:`viewseg.model.registry`) predicts the target camera from the pair's source views
(optionally with noisy cameras, :mod:`viewseg.trajectories.noise`; the same draws for every method); what else it
may look at is the method's own rule (the oracle sees the target image). The prediction is compared with the
target's true classes and planar depth (:mod:`.metrics`). Predictions can be saved in the dataset's encodings.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from viewseg.core.io import atomic_folder, atomic_write
from viewseg.data import images, layout
from viewseg.eval.bootstrap import PairAccumulators
from viewseg.eval.metrics import DepthAccumulator, DepthMetrics, SemanticConfusion, SemanticMetrics
from viewseg.labelmaps import IGNORE_INDEX, NO_PREDICTION, get_label_set
from viewseg.trajectories.noise import CameraNoise, perturb_sources


@dataclass
class EvalResult:
    """Metrics of one model on one dataset (at one camera-noise level)."""

    semantic: SemanticMetrics
    depth: DepthMetrics
    num_pairs: int
    label_set: str
    camera_noise_deg: float
    predictions: list[dict] = field(default_factory=list)
    """Per saved prediction: scene, target, sources and file paths (with ``save_dir``)."""
    per_pair: list[PairAccumulators] = field(default_factory=list)
    """Each pair's own counts, in dataset order (for :func:`viewseg.eval.bootstrap.paired_bootstrap`); not part of
    :meth:`to_dict` (empty after :meth:`from_dict`)."""

    def to_dict(self) -> dict:
        return {"num_pairs": self.num_pairs, "label_set": self.label_set, "camera_noise_deg": self.camera_noise_deg,
                "semantic": self.semantic.to_dict(), "depth": self.depth.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "EvalResult":
        """Inverse of :meth:`to_dict`, e.g. from a ``metrics.json`` (KeyError / TypeError when it is not one)."""
        return cls(SemanticMetrics.from_dict(d["semantic"]), DepthMetrics.from_dict(d["depth"]),
                   int(d["num_pairs"]), d["label_set"], float(d.get("camera_noise_deg", 0.0)))


def load_model(checkpoint: str | Path, device: str | torch.device = "cpu", method: str | None = None,
               overrides: dict | None = None, inference: str = "fast"):
    """The method of a training checkpoint (file or run folder), in eval mode, and the run's config dict
    (:func:`viewseg.model.registry.load_method`: ``method`` evaluates shared weights as another method).

    The config is read as training reads it (:func:`viewseg.train.config.saved_config`): retired settings at their
    off values are dropped, and a checkpoint trained with one switched on (``data.hflip: true``) is a
    CheckpointError of one line naming the option and the git tag of its code.

    ``inference`` (:data:`viewseg.model.method.INFERENCE_MODES`) is the method's inference setting
    (:meth:`~viewseg.model.method.Method.set_inference`: ``fast``, the default, ``compiled`` or ``exact``; methods
    with one way to predict ignore it)."""
    from viewseg.core.retired import RetiredOptionError
    from viewseg.model.checkpoint import CheckpointError, resolve_checkpoint
    from viewseg.model.method import INFERENCE_MODES
    from viewseg.model.registry import load_method
    from viewseg.train.config import saved_config

    if inference not in INFERENCE_MODES:
        raise ValueError(f"inference must be one of {INFERENCE_MODES}, got {inference!r}")
    model, cfg = load_method(checkpoint, method, overrides, device)
    try:
        cfg = saved_config(cfg, str(resolve_checkpoint(checkpoint)))
    except RetiredOptionError as e:
        raise CheckpointError(str(e)) from None
    model.set_inference(inference)
    return model, cfg


def source_poses(sample, noise: CameraNoise | None):
    """The source cameras a model is given for ``sample`` in evaluation: (V, 4, 4) c2w_opencv, perturbed by
    ``noise`` with the pair's key ``"scene:target"`` (the same draws for every model), or exact without noise."""
    if noise is None or noise.rotation_deg + noise.translation_m <= 0:
        return sample.src_c2w
    return perturb_sources(sample.src_c2w, noise, key=f"{sample.scene}:{sample.target}")


def predict_pair(model, dataset, index: int, noise: CameraNoise | None = None):
    """Pair ``index`` of ``dataset`` (with its whole target) and the method's prediction of its target:
    ``(PairSample, TargetPrediction)`` at the dataset's target resolution."""
    s = dataset.sample(index, epoch=0, include_full_target=True)
    return s, model.predict(s, source_poses(s, noise), dataset.height, dataset.width)


def evaluate(model, dataset, noise: CameraNoise | None = None, save_dir: str | Path | None = None,
             progress: bool = True, desc: str = "evaluate") -> EvalResult:
    """Metrics of ``model`` over every pair of ``dataset`` (a :class:`viewseg.data.pairs.PairDataset`).

    ``noise`` perturbs the source cameras only (:func:`source_poses`), so that every model sees the same noise
    for the same pair. With ``save_dir``: ``<scene>/semantic/<target>.png`` (uint8 class ids, 255 never
    predicted), ``<scene>/depth/<target>.png`` (uint16 mm) and, for methods that predict colour,
    ``<scene>/rgb/<target>.png`` (8-bit) plus ``predictions.json`` listing each pair.
    """
    if save_dir is not None:  # all predictions or none: a failure part-way leaves save_dir as it was
        with atomic_folder(save_dir) as staging:
            return _evaluate(model, dataset, noise, staging, progress, desc)
    return _evaluate(model, dataset, noise, None, progress, desc)


def _evaluate(model, dataset, noise, save: Path | None, progress: bool, desc: str) -> EvalResult:
    from tqdm import tqdm

    ls = dataset.label_set
    sem_acc = SemanticConfusion(ls.num_classes)
    depth_acc = DepthAccumulator()
    per_pair: list[PairAccumulators] = []
    preds: list[dict] = []
    for i in tqdm(range(len(dataset)), desc=desc, unit="pair", disable=not progress, leave=False):
        s, out = predict_pair(model, dataset, i, noise)
        pred_sem, pred_depth = out.semantic, out.depth  # (H, W) class ids, (H, W) metres
        gt_sem = s.tgt_sem_full.numpy()
        pair = PairAccumulators(SemanticConfusion(ls.num_classes), DepthAccumulator())
        pair.semantic.update(pred_sem, gt_sem)
        pair.depth.update(pred_depth, s.tgt_depth_full.numpy(), gt_sem, stuff_ids=ls.stuff_ids)
        sem_acc.merge(pair.semantic)
        depth_acc.merge(pair.depth)
        per_pair.append(pair)
        if save is not None:
            kinds = ("semantic", "depth") + (("rgb",) if out.rgb is not None else ())
            paths = {kind: layout.view_file(save / s.scene, kind, s.target) for kind in kinds}
            for p in paths.values():
                p.parent.mkdir(parents=True, exist_ok=True)
            images.write_label8(paths["semantic"], np.where(pred_sem == NO_PREDICTION, IGNORE_INDEX, pred_sem))
            images.write_depth(paths["depth"], pred_depth)
            if out.rgb is not None:
                images.write_rgb(paths["rgb"], (out.rgb * 255).round().astype(np.uint8))
            preds.append({"scene": s.scene, "target": s.target, "sources": list(s.sources),
                          **{k: str(p.relative_to(save)) for k, p in paths.items()}})
    if save is not None:
        doc = {"label_set": ls.name, "depth_scale": images.DEPTH_SCALE, "width": dataset.width,
               "height": dataset.height, "camera_noise_deg": 0.0 if noise is None else float(noise.rotation_deg),
               "predictions": preds}
        with atomic_write(save / "predictions.json") as f:
            f.write((json.dumps(doc, indent=1) + "\n").encode())
    return EvalResult(sem_acc.compute(ls.stuff_ids, ls.class_names), depth_acc.compute(), len(dataset), ls.name,
                      0.0 if noise is None else float(noise.rotation_deg), preds, per_pair)


def eval_dataset(data: str | Path, run_config: dict, scenes=None, label_set: str | None = None,
                 size: tuple[int, int] | None = None, max_pairs: int | None = None, max_sources: int | None = None):
    """The evaluation dataset at the training run's label set: targets at ``size`` = (W, H) (default the run's
    training resolution), source views always at the training resolution, as the model was trained on them
    (the model renders any target resolution: rays come from the target's own intrinsics). ``max_sources``: give
    every pair only its first so many source views (the paper's input study). Release data (a folder holding
    ``cameras_{split}.pt``) is read at its TEST split with the run's image root and depth units; give the
    ``cameras_val.pt`` file itself as ``data`` for another split."""
    from viewseg.data.pairs import PairDataset
    from viewseg.data.release import ReleaseOptions

    d = run_config["data"]
    ls = get_label_set(label_set or d["label_set"])
    train_size = (int(d["width"]), int(d["height"]))
    release = ReleaseOptions("test", d.get("release_image_root", ""), d.get("release_depth_units", "metres"))
    return PairDataset(data, scenes=scenes, label_set=ls.name, image_size=size or train_size, rays_per_image=1,
                          source_rays_per_image=0, include_full_target=True, max_pairs=max_pairs,
                          source_size=train_size, max_sources=max_sources, release=release)


def write_report(result: EvalResult, out_dir: str | Path, name: str, extra: dict | None = None) -> tuple[Path, Path]:
    """``metrics.json`` (plus the ``extra`` keys) and ``metrics.md`` (paper column order + the pACC/mACC note +
    per-class IoU), each written atomically."""
    from viewseg.eval.metrics import PACC_MACC_NOTE, markdown_table

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    js = out / "metrics.json"
    with atomic_write(js) as f:
        f.write((json.dumps({"model": name, **result.to_dict(), **(extra or {})}, indent=1) + "\n").encode())
    md = out / "metrics.md"
    lines = [f"# {name}: {result.num_pairs} pairs, label set {result.label_set}, "
             f"camera noise {result.camera_noise_deg:g} deg", "",
             markdown_table({name: (result.semantic, result.depth)}), "", PACC_MACC_NOTE, "",
             "| class | IoU |", "|---|---|"]
    lines += [f"| {c} | {v:.1f} |" for c, v in result.semantic.per_class_iou.items() if v == v]
    with atomic_write(md) as f:
        f.write(("\n".join(lines) + "\n").encode())
    return js, md
