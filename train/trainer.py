"""The one training loop of every method: data -> the method's loss -> Adam, with checkpoints, logs and previews.

The method (:mod:`viewseg.model.registry`, ``TrainConfig.method``) is built from ``cfg.model`` and asks for its
kind of data (:mod:`.batches`: pairs with sampled rays, or single views). One step: the next batch, optional
source-camera noise (pairs), ``method.loss(batch)`` (ViewSeg renders target and source-view rays in ONE model
call, :func:`viewseg.model.losses.pair_loss`), backward and an Adam step.

Noise-aware training (``data.camera_noise_deg`` > 0): :mod:`.noise`.

Devices: ``auto`` takes CUDA when present, with mixed precision (``torch.autocast``, bf16 when the GPU supports
it, else fp16 with a GradScaler). Under ``torchrun`` (WORLD_SIZE > 1) every process trains a
DistributedDataParallel replica on its shard of the pairs (:mod:`.distributed`) and only rank 0 writes to the
run folder.

The steps of a run (:class:`_Run`, in :func:`_train`'s order): the checkpoint to resume, checked against the
config; the batches, the method and Adam; their resumed or initial weights; compilation and DDP; the run
folder's outputs; then the loop: a step, its log record, preview and checkpoint when due.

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
records after the checkpoint's step (and a last line cut short). While a run writes, rank 0 holds the run folder's
lock (:mod:`viewseg.core.lock`): a second run into the same folder is refused, naming the first.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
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
from viewseg.core.lock import hold_folder
from viewseg.data import images
from viewseg.data.pairs import PairSample
from viewseg.labelmaps import colorize
from viewseg.model import checkpoint as ckpt_io
from viewseg.model.method import Method
from viewseg.model.inference import fast_bf16
from viewseg.model.registry import build_method, method_class

from .batches import BATCH_SOURCES
from .config import TrainConfig, learning_rate, saved_config, validate
from .distributed import DistInfo, gather_rng, mean_terms, resolve_device, setup_distributed
from .noise import camera_noise, noise_description, noisy_sources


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


def make_optimizer(model: torch.nn.Module, lr: float, device: torch.device) -> torch.optim.Adam:
    """Adam over the method's parameter groups (:meth:`viewseg.model.method.Method.parameter_groups`; every
    parameter of another module, one group); the fused single-kernel form where torch has one (CPU and CUDA): same
    update rule, on 2 CPU cores 17 ms instead of 74 ms per step for ViewSeg's 220 tensors (23 M parameters). The
    optimizer state (and so a checkpoint) is the same either way."""
    fused = device.type in ("cpu", "cuda")
    groups = model.parameter_groups() if isinstance(model, Method) else model.parameters()
    return torch.optim.Adam(groups, lr=lr, fused=fused or None)


def set_learning_rate(optimizer: torch.optim.Optimizer, o, step: int) -> None:
    """The lr of step ``step`` (:func:`~viewseg.train.config.learning_rate`) in every parameter group."""
    lr = learning_rate(o, step)
    for group in optimizer.param_groups:
        group["lr"] = lr

def amp_dtype(cfg: TrainConfig, device: torch.device) -> torch.dtype | None:
    """Autocast dtype, or None for full precision (``amp`` off on CUDA; on a CPU ``cpu_amp`` off or no fast bf16)."""
    if device.type == "cpu":
        return torch.bfloat16 if cfg.cpu_amp and fast_bf16(device) else None
    if device.type != "cuda" or not cfg.amp:
        return None
    if cfg.amp_dtype == "bf16" or (cfg.amp_dtype == "auto" and torch.cuda.is_bf16_supported()):
        return torch.bfloat16
    return torch.float16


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
    try:  # one writer per run folder (FolderLockedError names the other); only rank 0 writes
        with hold_folder(run_dir, "run folder", log) if info.is_main else contextlib.nullcontext():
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
    """One call of :func:`train` in this process, step by step (:class:`_Run`)."""
    run = _Run(cfg, run_dir, info, log)
    state = run.checkpoint_to_resume(resume)  # checked before anything is built
    run.build()
    if state is not None:
        run.resume_from(state, init_from)
    else:
        run.initialise(init_from)
    run.prepare()
    run.open_outputs(resumed=state is not None)
    try:
        return run.loop(progress, fresh=state is None)
    finally:
        run.close()


class _Run:
    """The pieces of one training run in one process and the steps that use them, in :func:`_train`'s order:
    the checkpoint to resume; the method, its batches and Adam; their resumed or initial state; compilation and
    DistributedDataParallel; the run folder's outputs; then the loop of steps with its logs, previews and
    checkpoints. Only rank 0 writes (``info.is_main``)."""

    def __init__(self, cfg: TrainConfig, run_dir: Path, info: DistInfo, log: Callable[[str], None]):
        self.cfg, self.run_dir, self.info, self.log = cfg, run_dir, info, log
        self.device = resolve_device(cfg.device, info)
        self.ac_dtype = amp_dtype(cfg, self.device)
        """The autocast dtype, or None for full precision."""
        self.last_path = run_dir / "checkpoints" / ckpt_io.LAST
        self.step = 0
        """Optimiser steps done."""
        self.pending = None
        """The first batch, read before anything is written (:meth:`open_outputs`)."""
        self.writer = self.metrics_file = None

    # ------------------------------------------------------------------------------------------ load or resume
    def checkpoint_to_resume(self, resume: bool) -> ckpt_io.Checkpoint | None:
        """``last.ckpt`` to continue, or None to start anew; RunFolderError when the folder holds a run and
        ``resume`` is off, or the run is another method's or was trained with other model settings."""
        cfg, last_path = self.cfg, self.last_path
        if last_path.exists() and not resume:
            raise RunFolderError(f"{self.run_dir}: holds a run already (checkpoints/{ckpt_io.LAST}); pass --resume "
                                 f"to continue it or choose another --out")
        if not (resume and last_path.exists()):
            if resume:
                self.log(f"resume: no checkpoint in {self.run_dir / 'checkpoints'}, starting from step 0")
            return None
        state = _load_saved(last_path)  # saved before an experiment was retired: its keys dropped, or refused
        # the method first: another method's run differs in every model field, and "is a 'seg2d' run" says why
        if state.config.get("method", "viewseg") != cfg.method:
            raise RunFolderError(f"{last_path}: is a {state.config.get('method', 'viewseg')!r} run, not "
                                 f"{cfg.method!r}")
        model_diff = _changed_settings(state.config, dataclasses.asdict(cfg), ("model",), absent_differs=True,
                                       defaults=_field_defaults(cfg, ("model",)))
        if model_diff:
            raise RunFolderError(f"{last_path}: was trained with other model settings ({', '.join(model_diff)}); "
                                 f"resume with the same ones, or start a new run with --init-from")
        return state

    # -------------------------------------------------------------------------------------------------- setup
    def build(self) -> None:
        """Seeds, the batches, the method and its optimiser: every rank builds the same initial model, then (most
        methods, ``Method.reseed_per_rank``) draws its own training randomness."""
        cfg, o, info = self.cfg, self.cfg.optim, self.info
        method_cls = method_class(cfg.method)
        torch.manual_seed(o.seed)
        np.random.seed(o.seed)
        random.seed(o.seed)
        self.batches = BATCH_SOURCES[method_cls.trains_on](cfg, info.rank, info.world_size, self.device.type == "cuda")
        self.model = build_method(cfg.method, cfg.model).to(self.device)
        if method_cls.reseed_per_rank:
            torch.manual_seed(o.seed + 1 + info.rank)
        self.optimizer = make_optimizer(self.model, o.lr, self.device)
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.ac_dtype == torch.float16)
        self.noisy = method_cls.trains_on == "pairs" and camera_noise(cfg) is not None
        """Whether the source cameras are perturbed on (some) steps (:func:`camera_noise`)."""

    def resume_from(self, state: ckpt_io.Checkpoint, init_from) -> None:
        """The model, Adam, GradScaler, step, data position and this rank's RNG states of ``state``."""
        self.model.load_state_dict(state.model)
        self.optimizer.load_state_dict(state.optimizer)
        if state.scaler:
            self.scaler.load_state_dict(state.scaler)
        self.step = state.step
        self.batches.restore(state.sampler)
        rng = state.rng.get(self.info.rank)
        if rng is None or len(state.rng) != self.info.world_size:
            self.log(f"resume: checkpoint has RNG states of {len(state.rng)} process(es), this run has "
                     f"{self.info.world_size}; the continuation is not bit-exact")
            rng = rng or state.rng[0]
        ckpt_io.restore_rng(*rng)
        self.log(f"resumed {self.last_path} at step {self.step}"
                 + (f" (--init-from {init_from} ignored)" if init_from else ""))
        cfg = self.cfg
        changed = _changed_settings(state.config, dataclasses.asdict(cfg),
                                    defaults=_field_defaults(cfg, ("data", "optim")))
        if changed:
            spans = cfg.optim.lr_schedule == "cosine" and any(c.startswith("optim.steps ") for c in changed)
            self.log("resume: settings differ from the checkpoint's (" + ", ".join(changed) + "); the steps from "
                     "here on use the new ones" + ("; the cosine learning rate now spans the new optim.steps"
                                                   if spans else ""))

    def initialise(self, init_from) -> None:
        """A fresh run's weights: ``--init-from`` a checkpoint, then ``init_encoder_from`` another's encoder."""
        if init_from is not None:
            ckpt_io.load_for_finetune(self.model, _load_saved(init_from), self.log)
        if self.cfg.init_encoder_from:
            self.model.init_encoder_from(_load_saved(self.cfg.init_encoder_from), self.log)

    def prepare(self) -> None:
        """The method's compiled path (``compile``) and the module the steps call: the loss, in
        DistributedDataParallel under torchrun."""
        cfg = self.cfg
        if cfg.compile and not self.model.compile_for_training():
            self.log(f"compile: method {cfg.method} has no compiled path; training eagerly")
        self.net: torch.nn.Module = _LossModule(self.model)
        if self.info.world_size > 1:
            self.net = torch.nn.parallel.DistributedDataParallel(
                self.net, device_ids=[self.device.index] if self.device.type == "cuda" else None,
                find_unused_parameters=self.model.ddp_find_unused_parameters)

    def open_outputs(self, resumed: bool) -> None:
        """Read the first batch (a bad dataset file leaves the run folder as it was), then, on rank 0, remove the
        temporary files of a killed run, write config.yaml and open the logs (metrics.jsonl trimmed to the
        checkpoint's step)."""
        cfg, run_dir, o = self.cfg, self.run_dir, self.cfg.optim
        self.pending = self.batches.next(self.step).to(self.device, non_blocking=True) if self.step < o.steps \
            else None
        if self.info.is_main:
            stale = remove_stale_temp_files(run_dir)  # temporary files of a killed earlier run (atomic writes)
            if stale:
                self.log(f"removed {len(stale)} temporary file(s) left by an interrupted run: "
                         f"{', '.join(str(q.relative_to(run_dir)) for q in stale[:4])}"
                         f"{' ...' if len(stale) > 4 else ''}")
            (run_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
            with atomic_write(run_dir / "config.yaml") as f:
                f.write(config_to_yaml(cfg).encode())
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(str(run_dir / "logs"), purge_step=self.step if resumed else None)
            trim_metrics(run_dir / "metrics.jsonl", self.step)
            self.metrics_file = open(run_dir / "metrics.jsonl", "a")
        n_params = sum(p.numel() for p in self.model.parameters())
        ac = self.ac_dtype
        self.log(f"viewseg-train: {cfg.method}, {self.batches.describe()} at {cfg.data.width}x{cfg.data.height}, "
                 f"{n_params / 1e6:.2f} M parameters, device {self.device}"
                 f"{', ' + str(ac).removeprefix('torch.') + ' autocast' if ac else ''}, "
                 f"{self.info.world_size} process(es), steps {self.step} -> {o.steps}{noise_description(cfg.data)}")

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.metrics_file is not None:
            self.metrics_file.close()

    # ----------------------------------------------------------------------------------------------- the loop
    def loop(self, progress: bool, fresh: bool) -> TrainResult:
        """The steps up to ``optim.steps``, each followed by its log record, preview and checkpoint when due; a
        ``fresh`` run of 0 steps still leaves its initial checkpoint."""
        from tqdm import tqdm

        o = self.cfg.optim
        result = TrainResult(self.model, self.step, self.run_dir)
        window: list[float] = []
        bar = tqdm(total=o.steps, initial=self.step, desc="train", unit="step", disable=not progress,
                   dynamic_ncols=True)
        self.model.train()
        try:
            while self.step < o.steps:
                t0 = time.perf_counter()
                batch = self.pending if self.pending is not None else \
                    self.batches.next(self.step).to(self.device, non_blocking=True)
                self.pending = None
                terms = self.train_step(batch)
                self.step += 1
                dt = time.perf_counter() - t0
                result.step_seconds.append(dt)
                window.append(dt)
                bar.update(1)
                if self.step % o.log_every == 0 or self.step == o.steps:
                    rec = self.log_record(terms, window)
                    window = []
                    result.history.append(rec)
                    bar.set_postfix(loss=f"{rec['loss']:.4f}")
                if self.info.is_main and o.preview_every and self.step % o.preview_every == 0:
                    self.preview()
                if self.step % o.checkpoint_every == 0 or self.step == o.steps:
                    self.save()
            if fresh and o.steps == 0:
                self.save()
        finally:
            bar.close()
        result.step = self.step
        return result

    def train_step(self, batch):
        """One optimiser step (:attr:`step`, 0-based) on ``batch``: its source cameras perturbed when the step
        is a noisy one, the method's loss under autocast, backward and Adam; returns the loss terms."""
        step, cfg = self.step, self.cfg
        noise = camera_noise(cfg, step) if self.noisy else None
        if noise is not None:
            batch = noisy_sources(batch, noise, step, self.info.rank)
        self.optimizer.zero_grad(set_to_none=True)
        set_learning_rate(self.optimizer, cfg.optim, step)
        with torch.autocast(self.device.type, dtype=self.ac_dtype or torch.float32, enabled=self.ac_dtype is not None):
            terms = self.net(batch)
        if not math.isfinite(terms.as_dict()["total"]):
            where = f" (pair {batch.scene} target {batch.target})" if isinstance(batch, PairSample) else ""
            raise FloatingPointError(f"step {step + 1}: loss is {terms.as_dict()}{where}; the training diverged "
                                     f"(weights loaded from checkpoints are checked to be finite): lower optim.lr?")
        self.scaler.scale(terms.total).backward()
        self.scaler.step(self.optimizer)
        self.scaler.update()
        return terms

    def log_record(self, terms, window: list[float]) -> dict:
        """The metrics record of the step just done (loss terms averaged over the processes, lr, mean step time
        over ``window``), written by rank 0 to TensorBoard and metrics.jsonl."""
        vals = mean_terms(terms.as_dict(), self.info)
        rec = {"step": self.step, **self.batches.log_fields(), "loss": vals.pop("total"), **vals,
               "lr": self.optimizer.param_groups[0]["lr"], "s_per_step": sum(window) / len(window)}
        if self.batches.rays_per_step:
            rec["rays_per_s"] = self.batches.rays_per_step * self.info.world_size * len(window) / sum(window)
        if self.info.is_main:
            self.writer.add_scalar("loss/total", rec["loss"], self.step)
            for k, v in vals.items():
                self.writer.add_scalar(f"loss/{k}", v, self.step)
            self.writer.add_scalar("lr", rec["lr"], self.step)
            if "rays_per_s" in rec:
                self.writer.add_scalar("rays_per_s", rec["rays_per_s"], self.step)
            self.metrics_file.write(json.dumps(rec) + "\n")
            self.metrics_file.flush()
        return rec

    def preview(self) -> None:
        """Rank 0: the preview image of the step just done, to TensorBoard and previews/ (methods without a
        preview sample: none)."""
        sample = self.batches.preview_sample()
        if sample is None:
            return
        img = render_preview(self.model, sample, self.cfg.data.label_set, self.device)
        self.writer.add_image("preview/true_top_pred_bottom", img, self.step, dataformats="HWC")
        (self.run_dir / "previews").mkdir(exist_ok=True)
        images.write_rgb(self.run_dir / "previews" / f"step_{self.step:06d}.png", img)

    def save(self) -> None:
        """checkpoints/last.ckpt at the current step (every rank's RNG states gathered; rank 0 writes), and a
        kept copy every ``optim.keep_every`` steps."""
        rng = gather_rng(self.info)
        if not self.info.is_main:
            return
        o, at = self.cfg.optim, self.step
        path = ckpt_io.save_checkpoint(
            self.last_path, model_state=self.model.state_dict(), optimizer_state=self.optimizer.state_dict(),
            step=at, config=dataclasses.asdict(self.cfg), sampler_state=self.batches.state(),
            rng_states=rng, scaler_state=self.scaler.state_dict() if self.scaler.is_enabled() else None)
        if o.keep_every and at % o.keep_every == 0:
            copy_file(path, path.parent / ckpt_io.step_name(at), link=True)  # a hard link where possible
