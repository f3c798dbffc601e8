"""The one training loop of every method: data -> the method's loss -> Adam, with checkpoints, logs and previews.

The method (:mod:`viewseg.model.registry`, ``TrainConfig.method``) is built from ``cfg.model`` and asks for its
kind of data (:mod:`.batches`: pairs with sampled rays, or single views). One step: the next batch, optional
source-camera noise (pairs), ``method.loss(batch)`` (ViewSeg renders target and source-view rays in ONE model
call, :func:`viewseg.model.losses.pair_loss`), backward and an Adam step.

Noise-aware training (``data.camera_noise_deg`` > 0, :func:`noisy_sources`): before the step, every source
camera of the batch is perturbed as in :mod:`viewseg.trajectories.noise`, with a key made of the step, the
process rank and the item, so the noise is fresh at every step, the same in a resumed run, and independent of
the data order. The model then only knows the noisy poses: features are projected with them and the source-view
rays start from them (as with real noisy poses, whose true values are unknown); the target camera stays exact.
``data.camera_noise_fraction`` perturbs only that fraction of the steps (:func:`noisy_step`).

Devices: ``auto`` takes CUDA when present, with mixed precision (``torch.autocast``, bf16 when the GPU supports
it, else fp16 with a GradScaler). Under ``torchrun`` (WORLD_SIZE > 1) every process trains a
DistributedDataParallel replica on its shard of the pairs (DistributedSampler; gloo on CPU, nccl on CUDA) and
only rank 0 writes to the run folder.

Run folder (``TrainConfig.out_dir``)::

    config.yaml        the resolved config (with the method's name)
    checkpoints/       last.ckpt (+ step_XXXXXX.ckpt every optim.keep_every steps), see viewseg.model.checkpoint
    logs/              TensorBoard: loss/<term>, lr, rays_per_s, preview images
    metrics.jsonl      one JSON object per logged step: step, (epoch), loss terms, lr, s_per_step, (rays_per_s)
    previews/          step_XXXXXX.png: true (top) vs predicted (bottom) RGB | semantics | depth of one pair
                       (methods trained on pairs)

Failures and interruptions: nothing is written to the run folder before the inputs are checked (the run folder
itself, the checkpoints of ``--resume`` / ``--init-from`` / ``init_encoder_from``, the encoder weights file, the
dataset's JSON documents and the images of the first batch), so a run refused for bad input leaves the folder as
it was. Every file is written atomically except metrics.jsonl (appended) and the TensorBoard events. A run
killed at any moment, even in the middle of writing a checkpoint, is continued by ``resume`` from the last
complete checkpoint and ends bit-identical to an uninterrupted run; on start and resume the trainer deletes the
temporary files (``.NAME.XXXXXXXX.tmp``) a killed run left anywhere in the run folder, and drops the metrics
records after the checkpoint's step (and a last line cut short).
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

from viewseg.core.config import config_to_yaml
from viewseg.core.io import atomic_write, copy_file, output_folder_problem, remove_stale_temp_files
from viewseg.data import images
from viewseg.data.pairs import PairSample
from viewseg.labelmaps import colorize
from viewseg.model import checkpoint as ckpt_io
from viewseg.model.inference import fast_bf16
from viewseg.model.registry import build_method, method_class
from viewseg.trajectories.noise import CameraNoise, perturb_batch

from .batches import BATCH_SOURCES
from .config import TrainConfig, learning_rate, saved_config, validate


class RunFolderError(ValueError):
    """A run folder that cannot be used as asked (e.g. it holds a run and --resume was not given)."""


@dataclass
class TrainResult:
    """What :func:`train` did in this process."""

    model: torch.nn.Module
    """The trained method (unwrapped from DDP), on the training device."""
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



def make_optimizer(model: torch.nn.Module, lr: float, device: torch.device) -> torch.optim.Adam:
    """Adam over all parameters, one group; the fused single-kernel form where torch has one (CPU and CUDA): same
    update rule, on 2 CPU cores 17 ms instead of 74 ms per step for ViewSeg's 220 tensors (23 M parameters). The
    optimizer state (and so a checkpoint) is the same either way."""
    fused = device.type in ("cpu", "cuda")
    return torch.optim.Adam(model.parameters(), lr=lr, fused=fused or None)


def set_learning_rate(optimizer: torch.optim.Optimizer, o, step: int) -> None:
    """The lr of step ``step`` (:func:`~viewseg.train.config.learning_rate`) in every parameter group."""
    lr = learning_rate(o, step)
    for group in optimizer.param_groups:
        group["lr"] = lr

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
    """Autocast dtype, or None for full precision (``amp`` off on CUDA; on a CPU ``cpu_amp`` off or no fast bf16)."""
    if device.type == "cpu":
        return torch.bfloat16 if cfg.cpu_amp and fast_bf16(device) else None
    if device.type != "cuda" or not cfg.amp:
        return None
    if cfg.amp_dtype == "bf16" or (cfg.amp_dtype == "auto" and torch.cuda.is_bf16_supported()):
        return torch.bfloat16
    return torch.float16


def camera_noise(cfg: TrainConfig, step: int | None = None) -> CameraNoise | None:
    """The training run's source-camera noise at optimiser step ``step`` (0-based; None = the run's setting),
    seeded with ``optim.seed``, or None without noise. With ``data.camera_noise_fraction`` < 1, the steps that
    :func:`noisy_step` leaves out are exact (None)."""
    d = cfg.data
    if d.camera_noise_deg <= 0 and d.camera_noise_translation <= 0:
        return None
    if step is not None and not noisy_step(cfg, step):
        return None
    return CameraNoise(d.camera_noise_deg, d.camera_noise_translation, cfg.optim.seed)


def noisy_step(cfg: TrainConfig, step: int) -> bool:
    """Whether optimiser step ``step`` (0-based) is one of the ``data.camera_noise_fraction`` of steps with
    perturbed source cameras: a uniform draw seeded with ``(optim.seed, step)``, the same on every process and in a
    resumed run. Always True at fraction 1, never at 0."""
    f = cfg.data.camera_noise_fraction
    if f >= 1.0 or f <= 0.0:
        return f >= 1.0
    return bool(np.random.default_rng([int(cfg.optim.seed), int(step), 0x6E6F6973]).random() < f)


def noisy_sources(batch: PairSample, noise: CameraNoise, step: int, rank: int = 0) -> PairSample:
    """The batch with perturbed source cameras for optimiser step ``step`` (0-based) of process ``rank``: item b
    uses the key ``("train", step, rank, b)``; ``batch.src_c2w`` (B, V, 4, 4) is replaced, nothing else."""
    keys = [("train", int(step), int(rank), b) for b in range(batch.src_c2w.shape[0])]
    return dataclasses.replace(batch, src_c2w=perturb_batch(batch.src_c2w, noise, keys))  # (B, V, 4, 4)


def _noise_description(d) -> str:
    """The training log's words for the noise settings of DataConfig ``d`` ("" without noise)."""
    if not (d.camera_noise_deg or d.camera_noise_translation):
        return ""
    return (f", source-camera noise {d.camera_noise_deg:g} deg / {d.camera_noise_translation:g} m"
            + (f" on {100 * d.camera_noise_fraction:g}% of the steps" if d.camera_noise_fraction < 1 else ""))


class _LossModule(torch.nn.Module):
    """``forward(batch) = method.loss(batch)``, so that DistributedDataParallel sees the loss as a forward call."""

    def __init__(self, method: torch.nn.Module):
        super().__init__()
        self.method = method

    def forward(self, batch):
        return self.method.loss(batch)


def _depth_image(depth: np.ndarray, vmax: float) -> np.ndarray:
    g = np.clip(np.nan_to_num(depth) / max(vmax, 1e-6), 0.0, 1.0)
    return np.repeat((g * 255).astype(np.uint8)[..., None], 3, axis=-1)


@torch.no_grad()
def render_preview(method, sample: PairSample, label_set: str, device: torch.device) -> np.ndarray:
    """(2H, 3W, 3) uint8: true (top) vs predicted (bottom) RGB | semantic colours | depth of one pair."""
    H, W = int(sample.src_rgb.shape[-2]), int(sample.src_rgb.shape[-1])
    with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):  # training RNG untouched
        pred = method.predict(sample, sample.src_c2w, H, W)  # eval mode, no grad
    true_rgb = (sample.tgt_rgb_full.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    true_sem = sample.tgt_sem_full.numpy().astype(np.uint8)
    true_depth = sample.tgt_depth_full.numpy()
    vmax = float(true_depth.max()) if true_depth.size else 1.0
    rgb = pred.rgb if pred.rgb is not None else np.zeros((H, W, 3), np.float32)
    pred_rgb = (rgb * 255).round().astype(np.uint8)
    pred_sem = pred.semantic.clip(0, 255).astype(np.uint8)
    top = np.concatenate([true_rgb, colorize(true_sem, label_set), _depth_image(true_depth, vmax)], axis=1)
    bottom = np.concatenate([pred_rgb, colorize(pred_sem, label_set), _depth_image(pred.depth, vmax)], axis=1)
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
    """Drop records after ``last_step`` (logged by a run killed before its next checkpoint), and a last line cut
    short by a kill; a malformed line elsewhere is an error naming the file and the line."""
    if not path.exists():
        return
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    keep = []
    for n, ln in enumerate(lines):
        try:
            rec = json.loads(ln)
            step = rec["step"]
        except (json.JSONDecodeError, KeyError, TypeError):
            if n == len(lines) - 1:
                break  # written when the process was killed
            raise RunFolderError(f"{path}: line {n + 1} is not a metrics record") from None
        if step <= last_step:
            keep.append(ln)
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
    problem = output_folder_problem(run_dir)
    if problem:
        raise RunFolderError(f"{run_dir}: cannot be the run folder (--out): {problem}")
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


class _Absent:
    """A config field one side lacks, as :func:`_changed_settings` prints it."""

    def __repr__(self) -> str:
        return "<absent>"


_ABSENT = _Absent()


def _changed_settings(saved: dict, now: dict, sections=("data", "optim"), absent_differs: bool = False,
                      defaults: dict | None = None) -> list[str]:
    """``section.field old -> new`` for every field of the ``sections`` of config ``now`` that differs from the
    checkpoint's ``saved`` config (both as ``dataclasses.asdict``).

    A field that only one of them has is skipped (a checkpoint from before the field existed), unless
    ``absent_differs``: then it is listed, its missing side shown as ``<absent>`` (used for the model settings,
    which must match exactly). ``defaults`` ({section: {field: default}}) fills the fields the checkpoint lacks: a
    field added later defaults to the behaviour from before it existed, so such a checkpoint was trained with it.
    """
    out = []
    for section in sections:
        old_s, new_s = {**(defaults or {}).get(section, {}), **saved.get(section, {})}, now.get(section, {})
        for k in [*new_s, *(k for k in old_s if k not in new_s)]:
            old, new = old_s.get(k, _ABSENT), new_s.get(k, _ABSENT)
            if old != new and (absent_differs or (old is not _ABSENT and new is not _ABSENT)):
                out.append(f"{section}.{k} {old!r} -> {new!r}")
    return out


def _field_defaults(cfg: TrainConfig, sections: tuple[str, ...]) -> dict:
    """{section: {field: default}} of ``cfg``'s config sections, for :func:`_changed_settings`: what a checkpoint
    from before a field existed was trained with (a field added later defaults to the behaviour before it)."""
    return {s: dataclasses.asdict(type(getattr(cfg, s))()) for s in sections}


def _load_saved(path) -> ckpt_io.Checkpoint:
    """A checkpoint (file or run folder) whose config is read as :func:`~viewseg.train.config.saved_config`."""
    ckpt = ckpt_io.load_checkpoint(path)
    return dataclasses.replace(ckpt, config=saved_config(ckpt.config, str(ckpt.path)))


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
    if state is not None:  # saved before an experiment was retired: its keys dropped, or refused when on
        state = dataclasses.replace(state, config=saved_config(state.config, str(last_path)))
    if resume and state is None:
        log(f"resume: no checkpoint in {run_dir / 'checkpoints'}, starting from step 0")
    # the method first: another method's run differs in every model field, and "is a 'seg2d' run" says why
    if state is not None and state.config.get("method", "viewseg") != cfg.method:
        raise RunFolderError(f"{last_path}: is a {state.config.get('method', 'viewseg')!r} run, not {cfg.method!r}")
    cfg_dict = dataclasses.asdict(cfg)
    model_diff = [] if state is None else _changed_settings(
        state.config, cfg_dict, ("model",), absent_differs=True, defaults=_field_defaults(cfg, ("model",)))
    if model_diff:
        raise RunFolderError(f"{last_path}: was trained with other model settings ({', '.join(model_diff)}); "
                             f"resume with the same ones, or start a new run with --init-from")

    # Seeds: every rank builds the same initial model, then (most methods) draws its own training randomness.
    method_cls = method_class(cfg.method)
    torch.manual_seed(o.seed)
    np.random.seed(o.seed)
    random.seed(o.seed)
    batches = BATCH_SOURCES[method_cls.trains_on](cfg, info.rank, info.world_size, device.type == "cuda")
    model = build_method(cfg.method, cfg.model).to(device)
    if method_cls.reseed_per_rank:
        torch.manual_seed(o.seed + 1 + info.rank)
    optimizer = make_optimizer(model, o.lr, device)
    scaler = torch.amp.GradScaler("cuda", enabled=ac_dtype == torch.float16)
    step = 0
    if state is not None:
        model.load_state_dict(state.model)
        optimizer.load_state_dict(state.optimizer)
        if state.scaler:
            scaler.load_state_dict(state.scaler)
        step = state.step
        batches.restore(state.sampler)
        rng = state.rng.get(info.rank)
        if rng is None or len(state.rng) != info.world_size:
            log(f"resume: checkpoint has RNG states of {len(state.rng)} process(es), this run has "
                f"{info.world_size}; the continuation is not bit-exact")
            rng = rng or state.rng[0]
        ckpt_io.restore_rng(*rng)
        log(f"resumed {last_path} at step {step}" + (f" (--init-from {init_from} ignored)" if init_from else ""))
        changed = _changed_settings(state.config, cfg_dict, defaults=_field_defaults(cfg, ("data", "optim")))
        if changed:
            spans = o.lr_schedule == "cosine" and any(c.startswith("optim.steps ") for c in changed)
            log("resume: settings differ from the checkpoint's (" + ", ".join(changed) + "); the steps from here on "
                "use the new ones" + ("; the cosine learning rate now spans the new optim.steps" if spans else ""))
    else:
        if init_from is not None:
            ckpt_io.load_for_finetune(model, _load_saved(init_from), log)
        if cfg.init_encoder_from:
            ckpt_io.load_encoder_from(model, _load_saved(cfg.init_encoder_from), log)

    if cfg.compile:
        if hasattr(model, "compile_point_mlps"):
            model.compile_point_mlps()
        else:
            log(f"compile: method {cfg.method} has no compiled path; training eagerly")
    net: torch.nn.Module = _LossModule(model)
    if info.world_size > 1:
        net = torch.nn.parallel.DistributedDataParallel(
            net, device_ids=[device.index] if device.type == "cuda" else None,
            find_unused_parameters=getattr(cfg.model, "released_quirk", False))  # the quirk leaves blocks unused

    # The first batch is read before anything is written: a bad dataset file leaves the run folder as it was.
    pending = batches.next(step).to(device, non_blocking=True) if step < o.steps else None
    writer = metrics_file = None
    if info.is_main:
        stale = remove_stale_temp_files(run_dir)  # temporary files of a killed earlier run (atomic writes)
        if stale:
            log(f"removed {len(stale)} temporary file(s) left by an interrupted run: "
                f"{', '.join(str(q.relative_to(run_dir)) for q in stale[:4])}{' ...' if len(stale) > 4 else ''}")
        (run_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
        with atomic_write(run_dir / "config.yaml") as f:
            f.write(config_to_yaml(cfg).encode())
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(run_dir / "logs"), purge_step=step if state is not None else None)
        trim_metrics(run_dir / "metrics.jsonl", step)
        metrics_file = open(run_dir / "metrics.jsonl", "a")
    n_params = sum(p.numel() for p in model.parameters())
    log(f"viewseg-train: {cfg.method}, {batches.describe()} at {d.width}x{d.height}, "
        f"{n_params / 1e6:.2f} M parameters, device {device}"
        f"{', ' + str(ac_dtype).removeprefix('torch.') + ' autocast' if ac_dtype else ''}, "
        f"{info.world_size} process(es), steps {step} -> {o.steps}{_noise_description(d)}")

    def save(at: int) -> None:
        rng = _gather_rng(info)
        if not info.is_main:
            return
        path = ckpt_io.save_checkpoint(
            last_path, model_state=model.state_dict(), optimizer_state=optimizer.state_dict(), step=at,
            config=dataclasses.asdict(cfg), sampler_state=batches.state(),
            rng_states=rng, scaler_state=scaler.state_dict() if scaler.is_enabled() else None)
        if o.keep_every and at % o.keep_every == 0:
            copy_file(path, path.parent / ckpt_io.step_name(at), link=True)  # a hard link where possible

    result = TrainResult(model, step, run_dir)
    noisy = method_cls.trains_on == "pairs" and camera_noise(cfg) is not None
    window: list[float] = []
    bar = tqdm(total=o.steps, initial=step, desc="train", unit="step", disable=not progress, dynamic_ncols=True)
    model.train()
    try:
        while step < o.steps:
            t0 = time.perf_counter()
            batch = pending if pending is not None else batches.next(step).to(device, non_blocking=True)
            pending = None
            noise = camera_noise(cfg, step) if noisy else None
            if noise is not None:
                batch = noisy_sources(batch, noise, step, info.rank)
            optimizer.zero_grad(set_to_none=True)
            set_learning_rate(optimizer, o, step)
            with torch.autocast(device.type, dtype=ac_dtype or torch.float32, enabled=ac_dtype is not None):
                terms = net(batch)
            if not math.isfinite(terms.as_dict()["total"]):
                where = f" (pair {batch.scene} target {batch.target})" if isinstance(batch, PairSample) else ""
                raise FloatingPointError(f"step {step + 1}: loss is {terms.as_dict()}{where}; the training diverged "
                                         f"(weights loaded from checkpoints are checked to be finite): lower optim.lr?")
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
                rec = {"step": step, **batches.log_fields(), "loss": vals.pop("total"), **vals,
                       "lr": optimizer.param_groups[0]["lr"], "s_per_step": sum(window) / len(window)}
                if batches.rays_per_step:
                    rec["rays_per_s"] = batches.rays_per_step * info.world_size * len(window) / sum(window)
                window = []
                result.history.append(rec)
                bar.set_postfix(loss=f"{rec['loss']:.4f}")
                if info.is_main:
                    writer.add_scalar("loss/total", rec["loss"], step)
                    for k, v in vals.items():
                        writer.add_scalar(f"loss/{k}", v, step)
                    writer.add_scalar("lr", rec["lr"], step)
                    if "rays_per_s" in rec:
                        writer.add_scalar("rays_per_s", rec["rays_per_s"], step)
                    metrics_file.write(json.dumps(rec) + "\n")
                    metrics_file.flush()
            preview = batches.preview_sample() if info.is_main and o.preview_every and step % o.preview_every == 0 \
                else None
            if preview is not None:
                img = render_preview(model, preview, d.label_set, device)
                writer.add_image("preview/true_top_pred_bottom", img, step, dataformats="HWC")
                (run_dir / "previews").mkdir(exist_ok=True)
                images.write_rgb(run_dir / "previews" / f"step_{step:06d}.png", img)
            if step % o.checkpoint_every == 0 or step == o.steps:
                save(step)
        if state is None and o.steps == 0:
            save(step)  # a run of 0 steps still leaves its (initial) checkpoint
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        if metrics_file is not None:
            metrics_file.close()
    result.step = step
    return result
