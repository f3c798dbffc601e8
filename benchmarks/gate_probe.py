"""Can a view gate learn from what the views see where they meet which of them is off? A probe of
``model.gate_target_weight``'s target (:func:`viewseg.model.losses.gate_target_weights`).

    python benchmarks/gate_probe.py DATASET --run RUN --train-scenes A B ... --test-scenes C D ... \\
        [--head gates|mlp] [--steps 1000] [--lr 1e-3] [--one-view]

The run's model is frozen; only a gate head is trained, on the gate-target KL divergence alone
(:func:`viewseg.model.losses.gate_target_loss`), over pairs of the training scenes with fresh source-camera noise
at every step. ``--head gates`` trains the run's own gates (``skip_gate``, and ``skip_contrast`` for the contrast
pool: linear in each view's state and its deviation from the views' mean); ``--head mlp`` replaces them by a fresh
two-hidden-layer MLP of both. The KL is reported on fixed noisy pairs of the test scenes every ``--eval-every``
steps, beside two references that know nothing of the noise: equal weights for all views, and equal weights for
the views the point projects into (visibility alone). A head below the second has learned something of which
view is displaced. ``--one-view`` perturbs source view 0 alone (the other views are then a reference), as
``benchmarks/view_weights.py`` does; by default every view is perturbed, as in training and evaluation.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import math
import os
import platform
import sys
import time
from pathlib import Path

import torch
from torch import nn


def perturbed(batch, deg: float, seed: int, step: int, one_view: bool):
    """The batch with noisy source cameras (:func:`viewseg.train.trainer.noisy_sources`), view 0's alone with
    ``one_view``."""
    from viewseg.train.trainer import noisy_sources
    from viewseg.trajectories.noise import CameraNoise

    n = noisy_sources(batch, CameraNoise(deg, 0.0, seed), step)
    if not one_view:
        return n
    c2w = n.src_true_c2w.clone()  # (B, V, 4, 4)
    c2w[:, 0] = n.src_c2w[:, 0]
    return dataclasses.replace(n, src_c2w=c2w)


def reference_kls(batch, temperature_px: float) -> tuple[float, float]:
    """KL of the target from equal weights over all V views, and over the views that see each point (the mean over
    the target's points)."""
    from viewseg.model.losses import gate_target_weights, target_kl

    target = gate_target_weights(batch, temperature_px)
    t = target.weights  # (B, V, R)
    seeing = (t > 0).sum(dim=1, keepdim=True).float()  # (B, 1, R)
    return (float(target_kl(target, torch.full_like(t, -math.log(t.shape[1]))).mean()),
            float(target_kl(target, (-seeing.log()).expand_as(t)).mean()))


def mlp_heads(model) -> list[torch.nn.Parameter]:
    """Replace both passes' gate scores by fresh MLPs of (state, deviation); their parameters."""
    from viewseg.model.mlp import view_deviation

    params = []
    for fine in (False, True):
        mlp = model.mlp(fine)
        hidden = mlp.skip_gate.in_features
        head = nn.Sequential(nn.Linear(2 * hidden, 128), nn.ReLU(), nn.Linear(128, 64), nn.ReLU(), nn.Linear(64, 1))

        def view_weights(h, dev, head=head):  # (B, V, N, hidden) -> (B, V, N, 1), as ResnetFC.view_weights
            dev = view_deviation(h, h.mean(dim=1)) if dev is None else dev  # the learned pool passes None
            return torch.softmax(head(torch.cat([h, dev], dim=-1)), dim=1)

        mlp.view_weights = view_weights  # an instance attribute shadows the method
        params += list(head.parameters())
    return params


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path, help="dataset folder (viewseg-render), e.g. <quality out>/dataset")
    ap.add_argument("--run", required=True, help="a ViewSeg run folder or checkpoint with learned view gates")
    ap.add_argument("--train-scenes", nargs="+", required=True, help="scenes whose pairs train the head")
    ap.add_argument("--test-scenes", nargs="+", required=True, help="scenes whose pairs measure it")
    ap.add_argument("--head", choices=("gates", "mlp"), default="mlp",
                    help="gates: the run's own (linear) gates; mlp: a fresh MLP of each view's state and its "
                         "deviation (default)")
    ap.add_argument("--steps", type=int, default=1000, help="training steps, one pair each (default 1000)")
    ap.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    ap.add_argument("--eval-every", type=int, default=250, help="steps between test measurements (default 250)")
    ap.add_argument("--test-pairs", type=int, default=24, help="test pairs, spread over the test scenes (24)")
    ap.add_argument("--noise-deg", type=float, default=10.0, help="source-camera rotation noise bound (10)")
    ap.add_argument("--one-view", action="store_true", help="perturb source view 0 alone")
    ap.add_argument("--temperature-px", type=float, default=None,
                    help="the target's temperature (default: the run's model.gate_target_px)")
    ap.add_argument("--rays", type=int, default=512, help="target rays per pair (default 512)")
    ap.add_argument("--threads", type=int, default=2, help="CPU threads (default 2)")
    args = ap.parse_args(argv)
    if args.steps < 0 or args.eval_every < 1 or args.test_pairs < 1:
        ap.error("need --steps >= 0, --eval-every >= 1 and --test-pairs >= 1")
    from viewseg.data.pairs import PairDataset, collate_pairs
    from viewseg.eval.evaluate import load_model
    from viewseg.model.losses import gate_target_loss

    from quality import command_line  # the neighbour script's shell-quoted form

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model, cfg = load_model(args.run, "cpu", inference="exact")
    if model.mlp(False).skip_gate is None:
        raise SystemExit("gate_probe: the run's model has no learned view gates (model.semantic_skip_pool)")
    tau = args.temperature_px or model.cfg.gate_target_px
    size = (int(cfg["data"]["width"]), int(cfg["data"]["height"]))  # the run's training resolution
    model.eval()
    model.requires_grad_(False)
    if args.head == "gates":
        params = [p for n, p in model.named_parameters() if "skip_gate" in n or "skip_contrast" in n]
    else:
        params = mlp_heads(model)
    for p in params:
        p.requires_grad_(True)
    opt = torch.optim.Adam(params, lr=args.lr)
    train = PairDataset(args.dataset, scenes=args.train_scenes, image_size=size, rays_per_image=args.rays,
                        source_rays_per_image=0, seed=1)
    test = PairDataset(args.dataset, scenes=args.test_scenes, image_size=size, rays_per_image=args.rays,
                       source_rays_per_image=0, seed=5)
    picks = [round(i * len(test) / args.test_pairs) for i in range(min(args.test_pairs, len(test)))]
    tests = [perturbed(collate_pairs([test[i]]), args.noise_deg, 7, i, args.one_view) for i in picks]
    refs = [reference_kls(b, tau) for b in tests]

    def test_kl() -> float:
        with torch.no_grad():
            return sum(gate_target_loss(model, model.encode(b.src_rgb), b, tau).item() for b in tests) / len(tests)

    print(f"# gate_probe: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), torch "
          f"{torch.__version__}, {args.threads} threads; run {args.run}; head {args.head}; "
          f"{'view 0 alone' if args.one_view else 'every view'} perturbed by up to {args.noise_deg:g} deg; "
          f"target temperature {tau:g} px; {len(tests)} test pairs, {len(train)} training pairs; "
          f"command: {command_line('gate_probe.py', argv)}\n")
    print(f"references: equal weights for all views {sum(r[0] for r in refs) / len(refs):.4f}, for the views that "
          f"see the point (visibility alone) {sum(r[1] for r in refs) / len(refs):.4f}\n")
    print("| step | test KL | seconds |\n|---|---|---|")
    print(f"| 0 | {test_kl():.4f} | 0 |", flush=True)
    g = torch.Generator().manual_seed(0)
    t0 = time.perf_counter()
    for step in range(1, args.steps + 1):
        item = train[int(torch.randint(len(train), (1,), generator=g))]
        b = perturbed(collate_pairs([item]), args.noise_deg, 11, step, args.one_view)
        with torch.no_grad():
            feats = model.encode(b.src_rgb)
        opt.zero_grad(set_to_none=True)
        gate_target_loss(model, feats, b, tau).backward()
        opt.step()
        if step % args.eval_every == 0 or step == args.steps:
            print(f"| {step} | {test_kl():.4f} | {time.perf_counter() - t0:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
