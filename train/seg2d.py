"""Training the baselines' 2D network (:class:`viewseg.model.seg2d.Seg2DNet`) on single rendered views.

Every rendered view of the training scenes is an example (RGB -> class ids of the label set + planar depth), as the
paper trains its oracle's segmentation model on all training images. Loss per step::

    L = CE(logits, classes; ignore 255) + depth_weight * mean |depth - true depth|   (pixels with true depth > 0)

The views of step ``s`` are drawn with ``numpy.random.default_rng([seed, s])``; the only other randomness, the
dropout of DeepLabv3+'s ASPP, draws from torch's generator, whose state every checkpoint saves, so ``--resume``
from ``checkpoints/last.ckpt`` continues exactly (bitwise, tested). Checkpoints use
the training stage's safetensors format (:mod:`viewseg.train.checkpoint`, never unpickled) with
``config["kind"] == "seg2d"``.

Run folder: ``config.yaml``, ``checkpoints/last.ckpt``, ``metrics.jsonl`` (step, loss, ce, depth_l1, s_per_step).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.nn.functional as F
import yaml

from viewseg.labelmaps import IGNORE_INDEX, get_label_set
from viewseg.model.seg2d import Seg2DConfig, Seg2DNet
from viewseg.scenes.ply import atomic_write

from . import checkpoint as ckpt_io
from .data import ViewSegDataset
from .trainer import trim_metrics

#: ``config["kind"]`` of a 2D-network checkpoint (ViewSeg checkpoints have none).
SEG2D_KIND = "seg2d"


@dataclass
class Seg2DTrainConfig:
    """A 2D-network training run; saved as ``config.yaml`` and inside every checkpoint."""

    model: Seg2DConfig = field(default_factory=Seg2DConfig)
    """The network."""
    root: str = ""
    """Dataset folder written by viewseg-render."""
    scenes: list[str] | None = None
    """Scene folders to train on (None = all)."""
    label_set: str = "nyu40"
    """Label set of the targets; its class count must equal model.num_classes."""
    width: int = 128
    """Training width (a multiple of 16); views are resized, labels and depth nearest."""
    height: int = 96
    """Training height (a multiple of 16)."""
    steps: int = 300
    """Optimiser steps."""
    batch_size: int = 8
    """Views per step (>= 2: BatchNorm in training mode)."""
    lr: float = 5e-4
    """Adam learning rate."""
    depth_weight: float = 1.0
    """Weight of the depth L1 term."""
    seed: int = 0
    """Seed of the initialisation and of the views drawn at each step."""
    log_every: int = 10
    """Append to metrics.jsonl every this many steps."""
    checkpoint_every: int = 50
    """Overwrite checkpoints/last.ckpt every this many steps (and at the end)."""
    out_dir: str = ""
    """Run folder."""

    def validate(self) -> None:
        k = get_label_set(self.label_set).num_classes
        if self.model.num_classes != k:
            raise ValueError(f"model.num_classes is {self.model.num_classes}, label set {self.label_set!r} has {k}")
        if self.width % 16 or self.height % 16 or self.width <= 0 or self.height <= 0:
            raise ValueError(f"width x height = {self.width}x{self.height}: both must be positive multiples of 16")
        if self.batch_size < 2 or self.steps < 0 or self.lr <= 0 or self.log_every < 1 or self.checkpoint_every < 1:
            raise ValueError("need batch_size >= 2, steps >= 0, lr > 0, log_every >= 1, checkpoint_every >= 1")
        if not self.out_dir:
            raise ValueError("no run folder (out_dir)")


class ViewBank:
    """Every view of a dataset's scenes at one resolution, loaded once and kept in memory (uint8 / float16)."""

    def __init__(self, root: str | Path, scenes, label_set: str, width: int, height: int):
        self.pairs = ViewSegDataset(root, scenes, label_set, (width, height), rays_per_image=1,
                                    source_rays_per_image=0)
        self.index = [(si, v) for si, s in enumerate(self.pairs.scenes) for v in range(len(s.c2w))]
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.index)

    def view(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """rgb (H, W, 3) float32 [0, 1], classes (H, W) int64, depth (H, W) float32 metres."""
        if i not in self._cache:
            si, v = self.index[i]
            rgb, sem, depth, _ = self.pairs.load_view(self.pairs.scenes[si], v)
            self._cache[i] = ((rgb * 255).round().astype(np.uint8), sem.astype(np.uint8), depth.astype(np.float16))
        rgb, sem, depth = self._cache[i]
        return rgb.astype(np.float32) / 255.0, sem.astype(np.int64), depth.astype(np.float32)

    def batch(self, ids) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, 3, H, W) rgb, (B, H, W) int64 classes, (B, H, W) depth."""
        views = [self.view(int(i)) for i in ids]
        rgb = torch.from_numpy(np.stack([v[0] for v in views]).transpose(0, 3, 1, 2).copy())
        return rgb, torch.from_numpy(np.stack([v[1] for v in views])), torch.from_numpy(np.stack([v[2] for v in views]))


def seg2d_loss(out, sem: torch.Tensor, depth: torch.Tensor, depth_weight: float) -> tuple[torch.Tensor, dict]:
    """CE (ignore 255; 0 when every pixel is ignored) + depth_weight * L1 on pixels with true depth > 0."""
    valid = sem != IGNORE_INDEX
    ce = F.cross_entropy(out.logits, sem, ignore_index=IGNORE_INDEX) if valid.any() else out.logits.sum() * 0
    hit = depth > 0
    l1 = (out.depth[hit] - depth[hit]).abs().mean() if hit.any() else out.depth.sum() * 0
    total = ce + depth_weight * l1
    return total, {"loss": float(total.detach()), "ce": float(ce.detach()), "depth_l1": float(l1.detach())}


def load_seg2d(path: str | Path, device: str | torch.device = "cpu") -> tuple[Seg2DNet, dict]:
    """The 2D network of a checkpoint (file or run folder), in eval mode, and its run config dict."""
    ckpt = ckpt_io.load_checkpoint(path)
    if ckpt.config.get("kind") != SEG2D_KIND:
        raise ckpt_io.CheckpointError(f"{ckpt.path}: not a 2D-network checkpoint (train one with viewseg-train-2d)")
    net = Seg2DNet(Seg2DConfig(**dict(ckpt.config["model"], encoder_weights=None)))
    try:
        net.load_state_dict(ckpt.model)
    except RuntimeError as e:
        raise ckpt_io.CheckpointError(f"{ckpt.path}: weights do not fit the network: {e}") from e
    return net.to(device).eval(), ckpt.config


def train_seg2d(cfg: Seg2DTrainConfig, resume: bool = False, progress: bool = True, device: str = "cpu",
                log: Callable[[str], None] = print) -> Path:
    """Train (or resume) the run in ``cfg.out_dir``; returns the last checkpoint's path."""
    from tqdm import tqdm

    cfg.validate()
    run = Path(cfg.out_dir)
    last = run / "checkpoints" / ckpt_io.LAST
    if last.exists() and not resume:
        raise ckpt_io.CheckpointError(f"{run}: holds a run already (checkpoints/{ckpt_io.LAST}); pass --resume")
    bank = ViewBank(cfg.root, cfg.scenes, cfg.label_set, cfg.width, cfg.height)
    torch.manual_seed(cfg.seed)
    net = Seg2DNet(cfg.model).to(device)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    config = {"kind": SEG2D_KIND, **dataclasses.asdict(cfg)}
    step = 0
    if resume and last.exists():
        state = ckpt_io.load_checkpoint(last)
        net.load_state_dict(state.model)
        opt.load_state_dict(state.optimizer)
        step = state.step
        ckpt_io.restore_rng(*state.rng[0])
        log(f"resumed {last} at step {step}")
    run.mkdir(parents=True, exist_ok=True)
    with atomic_write(run / "config.yaml") as f:
        f.write(yaml.safe_dump(config, sort_keys=False).encode())
    log(f"viewseg-train-2d: {len(bank)} views of {len(bank.pairs.scenes)} scene(s) at {cfg.width}x{cfg.height}, "
        f"{sum(p.numel() for p in net.parameters()) / 1e6:.2f} M parameters, steps {step} -> {cfg.steps}")

    def save(at: int) -> None:
        ckpt_io.save_checkpoint(last, model_state=net.state_dict(), optimizer_state=opt.state_dict(), step=at,
                                config=config, sampler_state={}, rng_states=[ckpt_io.capture_rng()])

    metrics = run / "metrics.jsonl"
    trim_metrics(metrics, step)  # drop records a killed run logged after its last checkpoint
    net.train()
    with open(metrics, "a") as mf, tqdm(total=cfg.steps, initial=step, desc="train-2d", unit="step",
                                         disable=not progress) as bar:
        while step < cfg.steps:
            t0 = time.perf_counter()
            ids = np.random.default_rng([cfg.seed, step]).choice(len(bank), cfg.batch_size,
                                                                  replace=cfg.batch_size > len(bank))
            rgb, sem, depth = (t.to(device) for t in bank.batch(ids))
            opt.zero_grad(set_to_none=True)
            loss, terms = seg2d_loss(net(rgb), sem, depth, cfg.depth_weight)
            if not np.isfinite(terms["loss"]):
                raise FloatingPointError(f"step {step + 1}: loss {terms}; lower the learning rate?")
            loss.backward()
            opt.step()
            step += 1
            bar.update(1)
            bar.set_postfix(loss=f"{terms['loss']:.3f}")
            if step % cfg.log_every == 0 or step == cfg.steps:
                mf.write(json.dumps({"step": step, **terms, "s_per_step": time.perf_counter() - t0}) + "\n")
                mf.flush()
            if step % cfg.checkpoint_every == 0 or step == cfg.steps:
                save(step)
    if not last.exists():
        save(step)
    return last
