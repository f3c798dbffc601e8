"""The baselines of the paper's tables, evaluated on the same pairs and with the same metrics as ViewSeg.

Every variant uses the 2D network of :mod:`viewseg.train.seg2d` (the ViewSeg encoder + a classifier and a depth
head, trained on the training scenes' views) or the true source labels:

=======================  ==========================================  ===================================
name                     source labels lifted                        with depth
=======================  ==========================================  ===================================
``cloudseg``             2D network on each source RGB               2D network's depth (the baseline)
``cloudseg-true-depth``  2D network on each source RGB               true source depth
``cloudseg-true-labels`` true source labels (upper bound)            true source depth
``oracle``               the 2D network on the TRUE TARGET RGB, which ViewSeg never sees (semantics and depth)
=======================  ==========================================  ===================================

The 2D network runs at its training resolution (the dataset's source resolution, :func:`.evaluate.eval_dataset`);
the CloudSeg variants z-buffer the lifted points into the target camera at the evaluation resolution
(:mod:`.cloudseg`; holes count as wrong) and the oracle's outputs are resized to it (nearest). With
``noise`` the source cameras are perturbed exactly as in ViewSeg's evaluation (same keys, so the same draws), which
moves the lifted points; the oracle does not use source cameras and is unaffected.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from viewseg.eval.cloudseg import cloudseg_predict
from viewseg.eval.evaluate import EvalResult, source_poses
from viewseg.eval.metrics import DepthAccumulator, SemanticConfusion
from viewseg.labelmaps import IGNORE_INDEX
from viewseg.trajectories.noise import CameraNoise

#: Variant name -> one-line description (the table's model column uses the name).
VARIANTS: dict[str, str] = {
    "cloudseg": "CloudSeg: 2D-network labels and depth of the source views lifted to 3D, z-buffered into the target",
    "cloudseg-true-depth": "CloudSeg with the true source depth",
    "cloudseg-true-labels": "CloudSeg upper bound: true source labels and true source depth",
    "oracle": "target-view oracle: the 2D network on the true target RGB",
}


def evaluate_baselines(seg2d, dataset, variants: Sequence[str] = tuple(VARIANTS), noise: CameraNoise | None = None,
                       radius: int = 1, progress: bool = True) -> dict[str, EvalResult]:
    """Metrics of each variant over every pair of ``dataset`` (a :class:`viewseg.train.ViewSegDataset`).

    Args:
        seg2d: a :class:`viewseg.model.seg2d.Seg2DNet` (eval mode) for the dataset's label set.
        radius: CloudSeg splat radius in target pixels ((2r+1)^2 footprint per point).
    """
    from tqdm import tqdm

    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        raise ValueError(f"unknown baseline(s) {unknown}; choose from {list(VARIANTS)}")
    ls = dataset.label_set
    if seg2d.cfg.num_classes != ls.num_classes:
        raise ValueError(f"the 2D network has {seg2d.cfg.num_classes} classes, label set {ls.name!r} has "
                         f"{ls.num_classes}")
    device = next(seg2d.parameters()).device
    sem_acc = {v: SemanticConfusion(ls.num_classes) for v in variants}
    depth_acc = {v: DepthAccumulator() for v in variants}
    H, W = dataset.height, dataset.width
    for i in tqdm(range(len(dataset)), desc="baselines", unit="pair", disable=not progress, leave=False):
        s = dataset.sample(i, epoch=0, include_full_target=True)
        src_c2w = source_poses(s, noise)  # as ViewSeg's evaluation: the same draws
        scene = dataset.scenes[dataset.items[i][0]]
        src_size = (dataset.source_width, dataset.source_height)  # the 2D network's training resolution
        src_out = seg2d.predict(s.src_rgb.to(device))
        pred_sem = src_out.semantic.cpu().numpy()  # (V, Hs, Ws)
        pred_depth = src_out.depth.float().cpu().numpy()  # (V, Hs, Ws)
        true_src = [dataset.load_view(scene, v, src_size) for v in s.sources]
        src_sem_true = np.stack([t[1] for t in true_src])  # (V, Hs, Ws), 255 = ignore
        src_depth_true = np.stack([t[2] for t in true_src])  # (V, Hs, Ws)
        args = (s.src_K.double().numpy(), src_c2w.double().numpy(), s.tgt_K.double().numpy(),
                s.tgt_c2w.double().numpy(), H, W, radius)
        gt_sem, gt_depth = s.tgt_sem_full.numpy(), s.tgt_depth_full.numpy()
        for v in variants:
            if v == "oracle":
                sem, depth = _oracle(seg2d, dataset, scene, s.target, src_size, (W, H), device)
            else:
                labels = src_sem_true if v == "cloudseg-true-labels" else pred_sem
                lift_depth = pred_depth if v == "cloudseg" else src_depth_true
                if v == "cloudseg-true-labels":  # ignored source pixels are not lifted (no label to carry)
                    lift_depth = np.where(labels == IGNORE_INDEX, 0.0, lift_depth)
                sp = cloudseg_predict(labels, lift_depth, *args)
                sem, depth = sp.semantic, sp.depth
            sem_acc[v].update(sem, gt_sem)
            depth_acc[v].update(depth, gt_depth, gt_sem, stuff_ids=ls.stuff_ids)
    level = 0.0 if noise is None else float(noise.rotation_deg)
    return {v: EvalResult(sem_acc[v].compute(ls.stuff_ids, ls.class_names), depth_acc[v].compute(), len(dataset),
                          ls.name, level) for v in variants}


def _oracle(seg2d, dataset, scene, target: int, net_size: tuple[int, int], size: tuple[int, int], device):
    """The 2D network on the true target RGB at its own resolution, resized (nearest) to the evaluation's."""
    rgb = dataset.load_view(scene, target, net_size)[0]  # (Hn, Wn, 3)
    out = seg2d.predict(torch.from_numpy(rgb.transpose(2, 0, 1).copy())[None].to(device))
    W, H = size
    sem = F.interpolate(out.semantic[:, None].float(), size=(H, W), mode="nearest-exact")[0, 0]  # (H, W)
    depth = F.interpolate(out.depth[:, None].float(), size=(H, W), mode="nearest-exact")[0, 0]  # (H, W)
    return sem.long().cpu().numpy(), depth.cpu().numpy()


def write_baselines(results: dict[str, EvalResult], out_dir: str | Path, extra: dict | None = None) -> list[Path]:
    """``<out>/<variant>/metrics.json`` + ``metrics.md`` per variant, as viewseg-eval writes them."""
    from viewseg.eval.evaluate import write_report

    out = Path(out_dir)
    paths = []
    for name, res in results.items():
        js, _ = write_report(res, out / name, name, extra={"description": VARIANTS[name], **(extra or {})})
        paths.append(js)
    return paths
