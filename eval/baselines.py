"""The baselines of the paper's tables, evaluated on the same pairs and with the same metrics as ViewSeg.

Every variant is a method of :mod:`viewseg.model.registry` built from ONE checkpoint of the 2D network
(``viewseg-train-2d``: the ViewSeg encoder + a classifier and a depth head, trained on the training scenes' views),
and is evaluated by the common loop (:func:`viewseg.eval.evaluate.evaluate`):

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
(:mod:`viewseg.model.cloudseg`; holes count as wrong) and the oracle's outputs are resized to it (nearest). With
``noise`` the source cameras are perturbed exactly as in ViewSeg's evaluation (same keys, so the same draws), which
moves the lifted points; the oracle does not use source cameras and is unaffected.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from viewseg.eval.evaluate import EvalResult, evaluate, load_model, write_report
from viewseg.trajectories.noise import CameraNoise

#: Variant name -> (method, config overrides, one-line description); the table's model column uses the name.
VARIANTS: dict[str, tuple[str, dict, str]] = {
    "cloudseg": ("cloudseg", {}, "CloudSeg: 2D-network labels and depth of the source views lifted to 3D, "
                                 "z-buffered into the target"),
    "cloudseg-true-depth": ("cloudseg", {"depth_source": "true"}, "CloudSeg with the true source depth"),
    "cloudseg-true-labels": ("cloudseg", {"label_source": "true", "depth_source": "true"},
                             "CloudSeg upper bound: true source labels and true source depth"),
    "oracle": ("oracle", {}, "target-view oracle: the 2D network on the true target RGB"),
}


def evaluate_baselines(checkpoint, dataset, variants: Sequence[str] = tuple(VARIANTS),
                       noise: CameraNoise | None = None, radius: int = 1, device="cpu",
                       progress: bool = True) -> dict[str, EvalResult]:
    """Metrics of each variant over every pair of ``dataset`` (a :class:`viewseg.data.pairs.PairDataset`).

    Args:
        checkpoint: a 2D-network checkpoint (file or run folder) for the dataset's label set.
        radius: CloudSeg splat radius in target pixels ((2r+1)^2 footprint per point).
    """
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        raise ValueError(f"unknown baseline(s) {unknown}; choose from {list(VARIANTS)}")
    out = {}
    for v in variants:
        method, overrides, _ = VARIANTS[v]
        if method == "cloudseg":
            overrides = {**overrides, "radius": radius}
        model, _ = load_model(checkpoint, device, method, overrides)
        if model.cfg.num_classes != dataset.label_set.num_classes:
            raise ValueError(f"the 2D network has {model.cfg.num_classes} classes, label set "
                             f"{dataset.label_set.name!r} has {dataset.label_set.num_classes}")
        out[v] = evaluate(model, dataset, noise, progress=progress, desc=v)
    return out


def write_baselines(results: dict[str, EvalResult], out_dir: str | Path, extra: dict | None = None) -> list[Path]:
    """``<out>/<variant>/metrics.json`` + ``metrics.md`` per variant, as viewseg-eval writes them."""
    out = Path(out_dir)
    paths = []
    for name, res in results.items():
        js, _ = write_report(res, out / name, name, extra={"description": VARIANTS[name][2], **(extra or {})})
        paths.append(js)
    return paths
