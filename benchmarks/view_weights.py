"""Do the learned view gates weigh a perturbed source view down? For each run (a ViewSeg checkpoint with the
learned or contrast pool, ``model.semantic_skip_pool``), the same test pairs are rendered twice: with exact source
cameras, and with source view 0 alone perturbed (``CameraNoise(rotation_deg=--noise-deg)``, the pair's own draw,
as the evaluation's, :func:`viewseg.eval.evaluate.source_poses`). Every target pixel's fine pass is rendered on
the exact path (every sample) and the pool's weights of the views (:meth:`viewseg.model.mlp.ResnetFC.view_weights`)
are averaged over the samples with the rendering weights, so that the points near the surfaces count. Equal
weights are 1 / V; a gate that tells a misaligned view would give view 0 less when it is perturbed.

    python benchmarks/view_weights.py DATASET --scenes synth_000 synth_001 synth_002 --runs RUN [RUN ...] \\
        [--pairs 4] [--size 64x48] [--noise-deg 10]

For the quality benchmark's folder: ``DATASET = <out>/dataset``, its test rooms and ``<out>/runs/<run>``.
Per run: view 0's share with exact cameras and with view 0 perturbed, their difference (a bootstrap 95% interval
over the pairs), and how unequal the weights are (the rendering-weighted mean of max_v - min_v over the views).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch


@dataclass
class PairWeights:
    """One pair rendered once: view 0's rendering-weighted share of the pool, and the weights' mean spread."""

    share0: float
    """sum over target samples of w_render * weight_0 / sum of w_render (1 / V for equal weights)."""
    spread: float
    """the same average of max_v weight_v - min_v weight_v (0 for equal weights)."""


def pool_weights(model, sample, poses: list[torch.Tensor], height: int, width: int,
                 chunk: int = 512) -> list[PairWeights]:
    """For each of ``poses`` (source cameras (V, 4, 4) c2w_opencv), render every pixel of ``sample``'s target
    (exact path) from its source images, encoded once, and record the fine pass's pool weights of the views,
    ``chunk`` rays at a time."""
    from viewseg.core.camera_torch import pixel_grid, rays_for_pixels
    from viewseg.model.types import Rays

    mlp = model.mlp(fine=True)
    if getattr(mlp, "skip_gate", None) is None:
        raise SystemExit("view_weights: the run's model has no learned view gates (model.semantic_skip_pool)")
    seen: list[torch.Tensor] = []
    own = mlp.view_weights

    def record(h_views, dev):
        w = own(h_views, dev)  # (B, V, N, 1)
        seen.append(w)
        return w

    mlp.view_weights = record  # an instance attribute shadows the method while this pair renders
    results = []
    try:
        uv = pixel_grid(height, width)[None]  # (1, R, 2)
        rays = Rays(*rays_for_pixels(sample.tgt_K[None], sample.tgt_c2w[None], uv))
        with torch.no_grad():
            feats = model.encode(sample.src_rgb[None])
            for src_c2w in poses:
                total = share = spread = 0.0
                for start in range(0, rays.num_rays, chunk):
                    final = model.render_rays(feats, sample.src_K[None], src_c2w[None],
                                              rays.slice(start, start + chunk), perturb=False).final
                    b, r, s = final.weights.shape
                    w = seen[-1][0, ..., 0].reshape(-1, r, s)  # (V, r, S): the last call is the fine pass's
                    wr = final.weights[0]  # (r, S) rendering weights
                    total += float(wr.sum())
                    share += float((wr * w[0]).sum())
                    spread += float((wr * (w.max(dim=0).values - w.min(dim=0).values)).sum())
                    seen.clear()
                total = max(total, 1e-12)
                results.append(PairWeights(share / total, spread / total))
    finally:
        del mlp.view_weights
    return results


def run_table(run: str, data: str, scenes, pairs: int, size: tuple[int, int], noise_deg: float) -> list[str]:
    from viewseg.data.layout import find_scenes
    from viewseg.eval.bootstrap import mean_interval
    from viewseg.eval.evaluate import eval_dataset, load_model, source_poses
    from viewseg.trajectories.noise import CameraNoise

    model, cfg = load_model(run, "cpu", inference="exact")
    noise = CameraNoise(rotation_deg=noise_deg)
    clean, noisy = [], []
    for scene_dir in find_scenes(data, scenes):
        ds = eval_dataset(scene_dir, cfg, None, None, size, pairs)  # the scene's first pairs
        for i in range(len(ds)):
            s = ds.sample(i, epoch=0, include_full_target=True)
            moved = s.src_c2w.clone()
            moved[0] = torch.as_tensor(source_poses(s, noise)[0], dtype=moved.dtype)  # view 0 alone perturbed
            exact, perturbed = pool_weights(model, s, [s.src_c2w, moved], ds.height, ds.width)
            clean.append(exact)
            noisy.append(perturbed)
    c0 = np.array([p.share0 for p in clean])
    n0 = np.array([p.share0 for p in noisy])
    fmt = "{:.3f} [{:.3f}, {:.3f}]".format
    return [Path(run).name, str(len(clean)), fmt(*mean_interval(c0)), fmt(*mean_interval(n0)),
            fmt(*mean_interval(n0 - c0)),
            f"{np.mean([p.spread for p in clean]):.3f}", f"{np.mean([p.spread for p in noisy]):.3f}"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", help="dataset folder (viewseg-render), e.g. <quality out>/dataset")
    ap.add_argument("--scenes", nargs="+", default=None, help="scenes of the dataset (default all)")
    ap.add_argument("--runs", nargs="+", required=True, help="training run folders or checkpoint files")
    ap.add_argument("--pairs", type=int, default=4, help="the first N pairs of each scene (default 4)")
    ap.add_argument("--size", default="64x48", help="target size WxH (default 64x48, the quality benchmark's)")
    ap.add_argument("--noise-deg", type=float, default=10.0, help="rotation noise of view 0, degrees (default 10)")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    print(f"# view_weights: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), torch "
          f"{torch.__version__}, {torch.get_num_threads()} threads; view 0 perturbed by up to {args.noise_deg:g} deg "
          f"about each axis; targets {w}x{h}; fine pass, exact path\n")
    print("| run | pairs | view 0's share, exact | view 0's share, view 0 perturbed | perturbed - exact | "
          "max - min, exact | max - min, perturbed |")
    print("|---|---|---|---|---|---|---|")
    for run in args.runs:
        print("| " + " | ".join(run_table(run, args.dataset, args.scenes, args.pairs, (w, h), args.noise_deg))
              + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
