"""Evaluation of novel-view predictions: metrics, evaluation runs, robustness studies, baselines and pictures.

- :mod:`.metrics`: :class:`SemanticConfusion` accumulates ``conf[pred, gt]`` over a dataset and computes
  :class:`SemanticMetrics` (mIoU, fwIoU, mACC, pACC exactly as detectron2's current SemSegEvaluator, plus
  ViewSeg's IoU^T / IoU^S); :class:`DepthAccumulator` pools depth errors over every valid pixel and computes
  :class:`DepthMetrics` (L1, Rel, delta < 1.25^k, each also on things and stuff); :func:`markdown_table` prints
  results in the paper's column order.
- :class:`CameraNoise` and :func:`perturb_sources` / :func:`perturb_batch` (defined in
  :mod:`viewseg.trajectories.noise`, since training uses them too): the paper's noisy source cameras.
- :mod:`.evaluate` (``viewseg-eval``): a checkpoint on every pair of a dataset -> :class:`~.evaluate.EvalResult`,
  reports and saved predictions. :mod:`.robustness` (``viewseg-robustness``): every model at every noise level.
- :mod:`.cloudseg` and :mod:`.baselines` (``viewseg-baselines``): the CloudSeg-style explicit baseline (labels
  lifted with depth and z-buffered into the target; holes are :data:`~viewseg.labelmaps.NO_PREDICTION`) and the
  target-view oracle, both with the 2D network of :mod:`viewseg.train.seg2d`. :mod:`.compare` (``viewseg-compare``):
  one table.
- :mod:`.figures`, :mod:`.video`, :mod:`.pointcloud` (``viewseg-figures``, ``viewseg-video``,
  ``viewseg-pointcloud``): the paper's figure layout, a GIF along a trajectory, a semantic point cloud.

Typical use::

    from viewseg import eval as ve
    from viewseg.labelmaps import get_label_set

    ls = get_label_set("nyu37")
    sem, depth = ve.SemanticConfusion(ls.num_classes), ve.DepthAccumulator()
    for i, (src_c2w, gt_sem, gt_depth) in enumerate(pairs):
        src_c2w = ve.perturb_sources(src_c2w, ve.CameraNoise(rotation_deg=10.0), key=i)  # noisy runs only
        sem_logits, pred_depth = predict(i, src_c2w)              # target camera stays exact
        sem.update(sem_logits.argmax(0), gt_sem)                   # (H, W) ids, 255 = ignore
        depth.update(pred_depth, gt_depth, gt_sem, stuff_ids=ls.stuff_ids)
    print(ve.markdown_table({"ours": (sem.compute(ls.stuff_ids, ls.class_names), depth.compute())}))
"""

from .metrics import (
    DELTA_NOTE,
    DEPTH_COLUMNS,
    DEPTH_COLUMNS_COMPACT,
    DEPTH_EPS,
    PACC_MACC_NOTE,
    SEMANTIC_COLUMNS,
    DepthAccumulator,
    DepthMetrics,
    SemanticConfusion,
    SemanticMetrics,
    markdown_header,
    markdown_row,
    markdown_table,
)
from viewseg.trajectories.noise import (  # re-exported: evaluation's noisy cameras
    CameraNoise,
    CameraPerturbation,
    draw_angles,
    draw_noise,
    max_rotation_deg,
    noise_rng,
    perturb_batch,
    perturb_sources,
)

__all__ = [
    "DELTA_NOTE",
    "DEPTH_COLUMNS",
    "DEPTH_COLUMNS_COMPACT",
    "DEPTH_EPS",
    "PACC_MACC_NOTE",
    "SEMANTIC_COLUMNS",
    "CameraNoise",
    "CameraPerturbation",
    "DepthAccumulator",
    "DepthMetrics",
    "SemanticConfusion",
    "SemanticMetrics",
    "draw_angles",
    "draw_noise",
    "markdown_header",
    "markdown_row",
    "markdown_table",
    "max_rotation_deg",
    "noise_rng",
    "perturb_batch",
    "perturb_sources",
]
