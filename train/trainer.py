"""The training loop: data -> rays -> one model call -> loss -> Adam, with checkpoints, logs and previews.

One step (:func:`forward_loss`): build the target rays and the rays on every source view, concatenate them, and
render them all in ONE model call (the model encodes the source views once per call), then the ViewSeg loss
(:mod:`viewseg.train.losses`), backward and an Adam step.

Noise-aware training (``data.camera_noise_deg`` > 0, :func:`noisy_sources`): before the step, every source
camera of the batch is perturbed as in :mod:`viewseg.trajectories.noise`, with a key made of the step, the
process rank and the item, so the noise is fresh at every step, the same in a resumed run, and independent of
the data order. The model then only knows the noisy poses: features are projected with them and the source-view
rays start from them (as with real noisy poses, whose true values are unknown); the target camera stays exact.

Devices: ``auto`` takes CUDA when present, with mixed precision (``torch.autocast``, bf16 when the GPU supports
it, else fp16 with a GradScaler). Under ``torchrun`` (WORLD_SIZE > 1) every process trains a
DistributedDataParallel replica on its shard of the pairs (DistributedSampler; gloo on CPU, nccl on CUDA) and
only rank 0 writes to the run folder.

Run folder (``TrainConfig.out_dir``)::

    config.yaml        the resolved config
    checkpoints/       last.ckpt (+ step_XXXXXX.ckpt every optim.keep_every steps), see viewseg.train.checkpoint
    logs/              TensorBoard: loss/<term>, lr, rays_per_s, preview images
    metrics.jsonl      one JSON object per logged step: step, epoch, loss terms, lr, rays_per_s, s_per_step
    previews/          step_XXXXXX.png: true (top) vs predicted (bottom) RGB | semantics | depth of one pair
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler

from viewseg.labelmaps import colorize
from viewseg.model import Rays, ViewSeg, rays_for_pixels, render_image
from viewseg.render import images
from viewseg.scenes.ply import atomic_write
from viewseg.trajectories.noise import CameraNoise, perturb_batch

from . import checkpoint as ckpt_io
from .config import TrainConfig, config_to_yaml, validate
from .data import DatasetFolderError, PairSample, ViewSegDataset, collate_pairs
from .losses import LossTerms, viewseg_loss


class RunFolderError(ValueError):
    """A run folder that cannot be used as asked (e.g. it holds a run and --resume was not given)."""


@dataclass
class TrainResult:
    """What :func:`train` did in this process."""

    model: ViewSeg
    """The trained model (unwrapped from DDP), on the training device."""
    step: int
    """Optimiser steps done in total."""
    run_dir: Path
    history: list[dict] = field(default_factory=list)
    """The records logged by this call (as in metrics.jsonl; rank 0 and every rank alike)."""
    step_seconds: list[float] = field(default_factory=list)
    """Wall time of every step of this call."""


@dataclass(frozen=True)
class DistInfo:
    rank: int
    world_size: int
    local_rank: int
    created: bool
    """True when :func:`setup_distributed` started the process group (and tears it down)."""

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def setup_distributed(use_cuda: bool) -> DistInfo:
    """Join the process group torchrun describes in the environment (WORLD_SIZE > 1), else a single process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo(0, 1, 0, False)
    created = not dist.is_initialized()
    if created:
        dist.init_process_group(backend="nccl" if use_cuda else "gloo")
    return DistInfo(dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", "0")), created)


def resolve_device(name: str, info: DistInfo) -> torch.device:
    cuda = torch.cuda.is_available()
    if name == "cpu" or (name == "auto" and not cuda):
        return torch.device("cpu")
    if not cuda:
        raise RuntimeError(f"device {name!r} asked for but CUDA is not available")
    if info.world_size > 1:
        dev = torch.device("cuda", info.local_rank)
    else:
        dev = torch.device(name if name.startswith("cuda") else "cuda")
    torch.cuda.set_device(dev)
    return dev


def amp_dtype(cfg: TrainConfig, device: torch.device) -> torch.dtype | None:
    """Autocast dtype, or None for full precision (CPU, or ``amp`` off)."""
    if device.type != "cuda" or not cfg.amp:
        return None
    if cfg.amp_dtype == "bf16" or (cfg.amp_dtype == "auto" and torch.cuda.is_bf16_supported()):
        return torch.bfloat16
    return torch.float16


class ResumableSampler(DistributedSampler):
    """DistributedSampler (seeded shuffle per epoch, equal shards) that can start mid-epoch at a batch."""

    def __init__(self, dataset, batch_size: int, num_replicas: int, rank: int, seed: int):
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=True, seed=seed, drop_last=True)
        self.batch_size = batch_size
        self.start_batch = 0

    def __iter__(self):
        return iter(list(super().__iter__())[self.start_batch * self.batch_size:])

    def __len__(self) -> int:
        return max(super().__len__() - self.start_batch * self.batch_size, 0)

    @property
    def batches_per_epoch(self) -> int:
        return super().__len__() // self.batch_size


def make_rays(batch: PairSample) -> Rays:
    """Target rays (B, R) followed by the source-view rays (B, V * Rs), world frame, for one model call."""
    B, V = batch.src_rgb.shape[:2]
    parts = [rays_for_pixels(batch.tgt_K, batch.tgt_c2w, batch.tgt_uv)]  # (B, R)
    n_src = batch.src_uv.shape[1]
    if n_src:
        Rs = n_src // V  # view-major: rows v*Rs .. (v+1)*Rs-1 of src_uv lie in source view v
        r = rays_for_pixels(batch.src_K.reshape(B * V, 3, 3), batch.src_c2w.reshape(B * V, 4, 4),
                            batch.src_uv.reshape(B * V, Rs, 2))  # (B*V, Rs)
        parts.append(Rays(r.origins.reshape(B, V * Rs, 3), r.dirs.reshape(B, V * Rs, 3)))
    return Rays.cat(parts)


def camera_noise(cfg: TrainConfig) -> CameraNoise | None:
    """The training run's source-camera noise (seeded with ``optim.seed``), or None without noise."""
    d = cfg.data
    if d.camera_noise_deg <= 0 and d.camera_noise_translation <= 0:
        return None
    return CameraNoise(d.camera_noise_deg, d.camera_noise_translation, cfg.optim.seed)


def noisy_sources(batch: PairSample, noise: CameraNoise, step: int, rank: int = 0) -> PairSample:
    """The batch with perturbed source cameras for optimiser step ``step`` (0-based) of process ``rank``.

    Item b uses the key ``("train", step, rank, b)``; ``batch.src_c2w`` (B, V, 4, 4) is replaced, nothing else.
    """
    keys = [("train", int(step), int(rank), b) for b in range(batch.src_c2w.shape[0])]
    return dataclasses.replace(batch, src_c2w=perturb_batch(batch.src_c2w, noise, keys))  # (B, V, 4, 4)


def forward_loss(model: torch.nn.Module, batch: PairSample, semantic_weight: float,
                 autocast_dtype: torch.dtype | None) -> LossTerms:
    """The ViewSeg loss of one batch: all rays rendered in one call (the source views encoded once)."""
    rays = make_rays(batch)
    device_type = batch.src_rgb.device.type
    with torch.autocast(device_type, dtype=autocast_dtype or torch.float32, enabled=autocast_dtype is not None):
        result = model(batch.src_rgb, batch.src_K, batch.src_c2w, rays, perturb=True)
    return viewseg_loss(result, batch.tgt_rgb, batch.tgt_sem, batch.src_ray_rgb, batch.src_ray_sem, semantic_weight)


def _depth_image(depth: np.ndarray, vmax: float) -> np.ndarray:
    g = np.clip(np.nan_to_num(depth) / max(vmax, 1e-6), 0.0, 1.0)
    return np.repeat((g * 255).astype(np.uint8)[..., None], 3, axis=-1)


@torch.no_grad()
def render_preview(model: ViewSeg, sample: PairSample, label_set: str, device: torch.device) -> np.ndarray:
    """(2H, 3W, 3) uint8: true (top) vs predicted (bottom) RGB | semantic colours | depth of one pair."""
    with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):  # training RNG untouched
        out = render_image(model, sample.src_rgb, sample.src_K, sample.src_c2w, sample.tgt_K, sample.tgt_c2w,
                           int(sample.src_rgb.shape[-2]), int(sample.src_rgb.shape[-1]))  # eval mode, no grad
    true_rgb = (sample.tgt_rgb_full.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    true_sem = sample.tgt_sem_full.numpy().astype(np.uint8)
    true_depth = sample.tgt_depth_full.numpy()
    vmax = float(true_depth.max()) if true_depth.size else 1.0
    pred_rgb = (out.rgb.float().clamp(0, 1).cpu().numpy() * 255).round().astype(np.uint8)
    pred_sem = out.semantic.cpu().numpy().clip(0, 255).astype(np.uint8)
    top = np.concatenate([true_rgb, colorize(true_sem, label_set), _depth_image(true_depth, vmax)], axis=1)
    bottom = np.concatenate([pred_rgb, colorize(pred_sem, label_set), _depth_image(out.depth.float().cpu().numpy(),
                                                                                   vmax)], axis=1)
    return np.concatenate([top, bottom], axis=0)


def _gather_rng(info: DistInfo) -> list[tuple[dict, dict]]:
    mine = ckpt_io.capture_rng()
    if info.world_size == 1:
        return [mine]
    out: list = [None] * info.world_size
    dist.all_gather_object(out, mine)  # in memory between the processes; files never hold pickles
    return out


def _mean_terms(terms: dict[str, float], info: DistInfo) -> dict[str, float]:
    if info.world_size == 1:
        return terms
    keys = sorted(terms)
    t = torch.tensor([terms[k] for k in keys], dtype=torch.float64)
    dist.all_reduce(t)
    return {k: float(v) / info.world_size for k, v in zip(keys, t)}


def trim_metrics(path: Path, last_step: int) -> None:
    """Drop records after ``last_step`` (logged by a run killed before its next checkpoint)."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln)["step"] <= last_step]
    with atomic_write(path) as f:
        f.write("".join(ln + "\n" for ln in keep).encode())


def train(cfg: TrainConfig, resume: bool = False, init_from: str | Path | None = None, progress: bool = True,
          log: Callable[[str], None] = print) -> TrainResult:
    """Train (or resume) the run described by ``cfg`` in ``cfg.out_dir``; see the module docstring.

    Args:
        resume: continue from ``out_dir/checkpoints/last.ckpt`` (model, Adam, step, data position and every
            RNG: the result is the same as one uninterrupted run). Without a checkpoint there, start anew.
        init_from: initialise the model weights from this checkpoint (fine-tuning; a semantic head with another
            class count is re-initialised). Ignored when resuming from a checkpoint.
    """
    validate(cfg)
    run_dir = Path(cfg.out_dir)
    if not cfg.out_dir:
        raise RunFolderError("no run folder: set out_dir (--out)")
    info = setup_distributed(use_cuda=torch.cuda.is_available() and cfg.device != "cpu")
    threads = torch.get_num_threads()
    if cfg.cpu_threads:
        torch.set_num_threads(cfg.cpu_threads)
    try:
        return _train(cfg, run_dir, info, resume, init_from, progress and info.is_main,
                      log if info.is_main else (lambda _m: None))
    finally:
        torch.set_num_threads(threads)
        if info.created and dist.is_initialized():
            dist.destroy_process_group()


def _train(cfg: TrainConfig, run_dir: Path, info: DistInfo, resume: bool, init_from, progress: bool,
           log: Callable[[str], None]) -> TrainResult:
    from tqdm import tqdm

    o, d = cfg.optim, cfg.data
    device = resolve_device(cfg.device, info)
    ac_dtype = amp_dtype(cfg, device)
    last_path = run_dir / "checkpoints" / ckpt_io.LAST
    if last_path.exists() and not resume:
        raise RunFolderError(f"{run_dir}: holds a run already (checkpoints/{ckpt_io.LAST}); pass --resume to "
                             f"continue it or choose another --out")
    state = ckpt_io.load_checkpoint(last_path) if resume and last_path.exists() else None
    if resume and state is None:
        log(f"resume: no checkpoint in {run_dir / 'checkpoints'}, starting from step 0")
    if state is not None and state.config.get("model") != dataclasses.asdict(cfg.model):
        diff = [k for k, v in dataclasses.asdict(cfg.model).items() if state.config.get("model", {}).get(k) != v]
        raise RunFolderError(f"{last_path}: was trained with other model settings ({', '.join(diff)})")

    # Seeds: every rank builds the same initial model, then draws its own ray perturbations.
    torch.manual_seed(o.seed)
    np.random.seed(o.seed)
    random.seed(o.seed)
    dataset = ViewSegDataset(d.root, d.scenes, d.label_set, (d.width, d.height), d.rays_per_image,
                             d.source_rays_per_image, o.seed, include_full_target=False, max_pairs=d.max_pairs)
    sampler = ResumableSampler(dataset, o.batch_size, info.world_size, info.rank, o.seed)
    if sampler.batches_per_epoch < 1:
        raise DatasetFolderError(f"{d.root}: {len(dataset)} pairs cannot fill one batch of {o.batch_size} on each of "
                         f"{info.world_size} processes")
    model = ViewSeg(cfg.model).to(device)
    torch.manual_seed(o.seed + 1 + info.rank)
    optimizer = torch.optim.Adam(model.parameters(), lr=o.lr)
    scaler = torch.amp.GradScaler("cuda", enabled=ac_dtype == torch.float16)
    step, epoch, batch_in_epoch = 0, 0, 0
    if state is not None:
        model.load_state_dict(state.model)
        optimizer.load_state_dict(state.optimizer)
        if state.scaler:
            scaler.load_state_dict(state.scaler)
        step, epoch, batch_in_epoch = state.step, state.sampler["epoch"], state.sampler["batch_in_epoch"]
        rng = state.rng.get(info.rank)
        if rng is None or len(state.rng) != info.world_size:
            log(f"resume: checkpoint has RNG states of {len(state.rng)} process(es), this run has "
                f"{info.world_size}; the continuation is not bit-exact")
            rng = rng or state.rng[0]
        ckpt_io.restore_rng(*rng)
        log(f"resumed {last_path} at step {step}" + (f" (--init-from {init_from} ignored)" if init_from else ""))
    elif init_from is not None:
        ckpt_io.load_for_finetune(model, ckpt_io.load_checkpoint(init_from), log)

    net: torch.nn.Module = model
    if info.world_size > 1:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None,
            find_unused_parameters=cfg.model.released_quirk)  # the quirk leaves blocks unused

    writer = metrics_file = None
    if info.is_main:
        (run_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
        with atomic_write(run_dir / "config.yaml") as f:
            f.write(config_to_yaml(cfg).encode())
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(run_dir / "logs"), purge_step=step if state is not None else None)
        trim_metrics(run_dir / "metrics.jsonl", step)
        metrics_file = open(run_dir / "metrics.jsonl", "a")
    n_params = sum(p.numel() for p in model.parameters())
    log(f"viewseg-train: {len(dataset)} pairs from {len(dataset.scenes)} scene(s) at {d.width}x{d.height}, "
        f"{n_params / 1e6:.2f} M parameters, device {device}"
        f"{', ' + str(ac_dtype).removeprefix('torch.') + ' autocast' if ac_dtype else ''}, "
        f"{info.world_size} process(es), steps {step} -> {o.steps}"
        + (f", source-camera noise {d.camera_noise_deg:g} deg / {d.camera_noise_translation:g} m" if
           d.camera_noise_deg or d.camera_noise_translation else ""))

    def loader_for(ep: int, start: int):
        dataset.set_epoch(ep)
        sampler.set_epoch(ep)
        sampler.start_batch = start
        return iter(DataLoader(dataset, batch_size=o.batch_size, sampler=sampler, collate_fn=collate_pairs,
                               num_workers=d.num_workers, drop_last=True, pin_memory=device.type == "cuda",
                               generator=torch.Generator()))  # own generator: the global RNG stays untouched

    def save(at: int) -> None:
        rng = _gather_rng(info)
        if not info.is_main:
            return
        path = ckpt_io.save_checkpoint(
            last_path, model_state=model.state_dict(), optimizer_state=optimizer.state_dict(), step=at,
            config=dataclasses.asdict(cfg), sampler_state={"epoch": epoch, "batch_in_epoch": batch_in_epoch},
            rng_states=rng, scaler_state=scaler.state_dict() if scaler.is_enabled() else None)
        if o.keep_every and at % o.keep_every == 0:
            ckpt_io.keep_copy(path, path.parent / ckpt_io.step_name(at))

    result = TrainResult(model, step, run_dir)
    noise = camera_noise(cfg)
    rays_per_step = o.batch_size * (d.rays_per_image + dataset.num_sources * d.source_rays_per_image)
    it = loader_for(epoch, batch_in_epoch) if step < o.steps else None
    window: list[float] = []
    bar = tqdm(total=o.steps, initial=step, desc="train", unit="step", disable=not progress, dynamic_ncols=True)
    model.train()
    try:
        while step < o.steps:
            t0 = time.perf_counter()
            try:
                batch = next(it)
            except StopIteration:
                epoch, batch_in_epoch = epoch + 1, 0
                it = loader_for(epoch, 0)
                batch = next(it)
            batch_in_epoch += 1
            batch = batch.to(device, non_blocking=True)
            if noise is not None:
                batch = noisy_sources(batch, noise, step, info.rank)
            optimizer.zero_grad(set_to_none=True)
            terms = forward_loss(net, batch, o.semantic_weight, ac_dtype)
            if not math.isfinite(terms.as_dict()["total"]):
                raise FloatingPointError(f"step {step + 1}: loss is {terms.as_dict()} (pair {batch.scene} "
                                         f"target {batch.target}); lower optim.lr?")
            scaler.scale(terms.total).backward()
            scaler.step(optimizer)
            scaler.update()
            step += 1
            dt = time.perf_counter() - t0
            result.step_seconds.append(dt)
            window.append(dt)
            bar.update(1)
            if step % o.log_every == 0 or step == o.steps:
                vals = _mean_terms(terms.as_dict(), info)
                rec = {"step": step, "epoch": epoch, "loss": vals.pop("total"), **vals,
                       "lr": optimizer.param_groups[0]["lr"], "s_per_step": sum(window) / len(window),
                       "rays_per_s": rays_per_step * info.world_size * len(window) / sum(window)}
                window = []
                result.history.append(rec)
                bar.set_postfix(loss=f"{rec['loss']:.4f}")
                if info.is_main:
                    writer.add_scalar("loss/total", rec["loss"], step)
                    for k, v in vals.items():
                        writer.add_scalar(f"loss/{k}", v, step)
                    writer.add_scalar("lr", rec["lr"], step)
                    writer.add_scalar("rays_per_s", rec["rays_per_s"], step)
                    metrics_file.write(json.dumps(rec) + "\n")
                    metrics_file.flush()
            if info.is_main and o.preview_every and step % o.preview_every == 0:
                img = render_preview(model, dataset.sample(0, epoch=0, include_full_target=True), d.label_set, device)
                writer.add_image("preview/true_top_pred_bottom", img, step, dataformats="HWC")
                (run_dir / "previews").mkdir(exist_ok=True)
                images.write_rgb(run_dir / "previews" / f"step_{step:06d}.png", img)
            if step % o.checkpoint_every == 0 or step == o.steps:
                save(step)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        if metrics_file is not None:
            metrics_file.close()
    result.step = step
    return result
