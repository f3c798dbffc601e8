"""Training checkpoints: one safetensors file per checkpoint, loadable without executing pickled code.

File layout (``checkpoints/last.ckpt``, ``checkpoints/step_XXXXXX.ckpt``): a safetensors file whose tensors are

    model/<name>                 model weights and buffers (the unwrapped model, no ``module.`` prefix)
    optim/<param index>/<name>   Adam state tensors (exp_avg, exp_avg_sq, step)
    rng/<rank>/torch_cpu         torch CPU generator state (uint8) of each training process
    rng/<rank>/cuda/<device>     CUDA generator states, when CUDA is initialised

and whose safetensors metadata holds one JSON document under ``"viewseg"``: format + version, ``step``, the
resolved ``config`` (as config.yaml), the optimizer's ``param_groups`` and non-tensor state, the GradScaler
state, the data sampler's state (``epoch``, ``batch_in_epoch``) and, per rank, numpy's and Python's ``random``
states. Reading uses only ``safetensors`` and ``json``: nothing is unpickled. Files are written atomically
(temporary file + ``os.replace``), so a crash leaves the previous checkpoint intact (and at most a stale
``.last.ckpt.XXXXXXXX.tmp``, which the trainer removes when a run starts or resumes).

:func:`load_checkpoint` checks what it reads (for ``--resume``, ``--init-from``, ``--init-encoder-from`` and every
evaluation): the metadata's fields and types, and that every floating-point tensor is finite; a
:class:`CheckpointError` names the file and the field or tensor.
"""

from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import safetensors
import safetensors.torch
import torch

from viewseg.core.io import atomic_write

CHECKPOINT_FORMAT = "viewseg-train-checkpoint"
CHECKPOINT_VERSION = 1
LAST = "last.ckpt"


class CheckpointError(ValueError):
    """A checkpoint that cannot be read or does not fit the model (the message names the file / parameter)."""


def step_name(step: int) -> str:
    return f"step_{step:06d}.ckpt"


# ---------------------------------------------------------------------------------------------- RNG states


def capture_rng() -> tuple[dict[str, torch.Tensor], dict]:
    """This process's generator states: (tensors: torch CPU + CUDA, json: numpy + python random)."""
    tensors = {"torch_cpu": torch.get_rng_state()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        for i, s in enumerate(torch.cuda.get_rng_state_all()):
            tensors[f"cuda/{i}"] = s
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    version, state, gauss = random.getstate()
    meta = {
        "numpy": {"kind": kind, "keys": [int(k) for k in keys], "pos": int(pos), "has_gauss": int(has_gauss),
                  "cached_gaussian": float(cached)},
        "python": {"version": version, "state": list(state), "gauss": gauss},
    }
    return tensors, meta


def restore_rng(tensors: dict[str, torch.Tensor], meta: dict) -> None:
    """Inverse of :func:`capture_rng` (CUDA states only when CUDA is available)."""
    torch.set_rng_state(tensors["torch_cpu"])
    cuda = sorted((k for k in tensors if k.startswith("cuda/")), key=lambda k: int(k.split("/")[1]))
    if cuda and torch.cuda.is_available():
        torch.cuda.set_rng_state_all([tensors[k] for k in cuda][: torch.cuda.device_count()])
    n = meta["numpy"]
    np.random.set_state((n["kind"], np.asarray(n["keys"], dtype=np.uint32), n["pos"], n["has_gauss"],
                         n["cached_gaussian"]))
    p = meta["python"]
    random.setstate((p["version"], tuple(p["state"]), p["gauss"]))


# ---------------------------------------------------------------------------------------------- save / load


@dataclass
class Checkpoint:
    """A checkpoint read back (:func:`load_checkpoint`)."""

    path: Path
    step: int
    """Optimiser steps done."""
    config: dict
    """The run's resolved config (``dataclasses.asdict(TrainConfig)``)."""
    model: dict[str, torch.Tensor]
    """Model state dict (CPU tensors)."""
    optimizer: dict | None
    """``torch.optim`` state dict (param indices as keys), or None."""
    scaler: dict | None
    """GradScaler state dict, or None."""
    sampler: dict
    """Data sampler state: ``{"epoch", "batch_in_epoch"}``."""
    rng: dict[int, tuple[dict[str, torch.Tensor], dict]]
    """Per rank: (tensor states, JSON states) for :func:`restore_rng`."""


def _cpu(t: torch.Tensor) -> torch.Tensor:
    return t.detach().to("cpu").contiguous().clone()  # a copy: safetensors refuses shared storage


def save_checkpoint(path: str | Path, *, model_state: dict, optimizer_state: dict | None, step: int, config: dict,
                    sampler_state: dict, rng_states: list[tuple[dict, dict]], scaler_state: dict | None = None) -> Path:
    """Write a checkpoint atomically.

    Args:
        model_state: the unwrapped model's ``state_dict()``.
        optimizer_state: ``optimizer.state_dict()`` (Adam: tensors per parameter index, JSON param groups).
        rng_states: :func:`capture_rng` of every rank, in rank order.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {f"model/{k}": _cpu(v) for k, v in model_state.items()}
    meta: dict = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "step": int(step), "config": config,
                  "sampler": sampler_state, "scaler": scaler_state, "optimizer": None, "rng": []}
    if optimizer_state is not None:
        scalars: dict[str, dict] = {}
        for pid, st in optimizer_state["state"].items():
            for name, v in st.items():
                if isinstance(v, torch.Tensor):
                    tensors[f"optim/{pid}/{name}"] = _cpu(v)
                else:
                    scalars.setdefault(str(pid), {})[name] = v
        meta["optimizer"] = {"param_groups": optimizer_state["param_groups"], "scalars": scalars,
                             "params": sorted(int(p) for p in optimizer_state["state"])}
    for rank, (rt, rj) in enumerate(rng_states):
        for k, v in rt.items():
            tensors[f"rng/{rank}/{k}"] = _cpu(v)
        meta["rng"].append(rj)
    blob = safetensors.torch.save(tensors, metadata={"viewseg": json.dumps(meta)})
    with atomic_write(path) as f:
        f.write(blob)
    return path


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint file, or a run folder / its checkpoints/ folder (-> checkpoints/last.ckpt)."""
    p = Path(path)
    for cand in (p, p / LAST, p / "checkpoints" / LAST):
        if cand.is_file():
            return cand
    raise CheckpointError(f"{p}: no checkpoint (neither a file nor a folder holding {LAST} or checkpoints/{LAST})")


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_metadata(path: Path, meta: dict, tensors: dict[str, torch.Tensor]) -> None:
    """The ``"viewseg"`` metadata has the fields and types :func:`save_checkpoint` writes; CheckpointError naming
    the file and the field otherwise."""

    def bad(field: str, problem: str) -> CheckpointError:
        return CheckpointError(f"{path}: metadata field {field!r} {problem}")

    def need(field: str, value, ok: bool, what: str) -> None:
        if not ok:
            raise bad(field, f"must be {what}, got {json.dumps(value)[:80]}")

    for key in ("step", "config", "sampler", "scaler", "optimizer", "rng"):
        if key not in meta:
            raise bad(key, "is missing")
    need("step", meta["step"], _is_int(meta["step"]) and meta["step"] >= 0, "a non-negative integer")
    need("config", meta["config"], isinstance(meta["config"], dict), "an object (the run's config)")
    for part in ("model", "data", "optim"):
        if part in meta["config"]:
            need(f"config.{part}", meta["config"][part], isinstance(meta["config"][part], dict), "an object")
    sampler = meta["sampler"]
    need("sampler", sampler, isinstance(sampler, dict), "an object")
    for key, value in sampler.items():
        need(f"sampler.{key}", value, _is_int(value) and value >= 0, "a non-negative integer")
    need("scaler", meta["scaler"], meta["scaler"] is None or isinstance(meta["scaler"], dict), "null or an object")
    om = meta["optimizer"]
    if om is not None:
        need("optimizer", om, isinstance(om, dict), "null or an object")
        need("optimizer.param_groups", om.get("param_groups"), isinstance(om.get("param_groups"), list)
             and all(isinstance(g, dict) for g in om["param_groups"]), "a list of objects")
        need("optimizer.scalars", om.get("scalars"), isinstance(om.get("scalars"), dict)
             and all(isinstance(v, dict) for v in om["scalars"].values()), "an object of objects")
        need("optimizer.params", om.get("params"), isinstance(om.get("params"), list)
             and all(_is_int(i) and i >= 0 for i in om["params"]), "a list of non-negative integers")
        for g, group in enumerate(om["param_groups"]):
            for key in ("lr", "eps", "weight_decay"):
                if key in group:
                    v = group[key]
                    need(f"optimizer.param_groups[{g}].{key}", v, isinstance(v, (int, float))
                         and not isinstance(v, bool) and math.isfinite(v) and v >= 0, "a finite number >= 0")
        names = [k for k in tensors if k.startswith("optim/")]
        for k in names:
            pid = k.split("/")[1]
            if not pid.isdigit() or int(pid) not in om["params"]:
                raise CheckpointError(f"{path}: tensor {k!r} belongs to no parameter of metadata field "
                                      f"'optimizer.params'")
    rng = meta["rng"]
    need("rng", rng, isinstance(rng, list) and all(isinstance(r, dict) for r in rng),
         "a list of objects (one per process)")
    for rank, rj in enumerate(rng):
        for key in ("numpy", "python"):
            need(f"rng[{rank}].{key}", rj.get(key), isinstance(rj.get(key), dict), "an object")
        if f"rng/{rank}/torch_cpu" not in tensors:
            raise CheckpointError(f"{path}: no tensor 'rng/{rank}/torch_cpu' for process {rank} of metadata "
                                  f"field 'rng'")


def _check_finite(path: Path, tensors: dict[str, torch.Tensor]) -> None:
    """Every floating-point tensor finite; CheckpointError naming the first one with NaN/inf values."""
    for name, t in tensors.items():
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            n = int((~torch.isfinite(t)).sum())
            shown = name[len("model/"):] if name.startswith("model/") else name
            what = "model weights" if name.startswith("model/") else "optimizer state"
            raise CheckpointError(f"{path}: tensor {shown!r} has {n} NaN/inf values (of {t.numel()}, {what}); "
                                  f"the run that wrote it diverged or the file is damaged")


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint` (safetensors + JSON only, no pickle).

    Checked on load, CheckpointError naming the file and the problem: readable safetensors, the format and
    version, the metadata's fields and types (``step`` a non-negative integer, ...), and every floating-point
    tensor finite (the error names the tensor).
    """
    path = resolve_checkpoint(path)
    try:
        with safetensors.safe_open(str(path), framework="pt") as f:
            meta = json.loads((f.metadata() or {}).get("viewseg", "null"))
            if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
                raise CheckpointError(f"{path}: not a viewseg training checkpoint")
            if meta.get("version") != CHECKPOINT_VERSION:
                raise CheckpointError(f"{path}: checkpoint version {meta.get('version')}, this code reads "
                                      f"{CHECKPOINT_VERSION}")
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except (safetensors.SafetensorError, OSError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{path}: unreadable checkpoint ({e})") from None
    _check_metadata(path, meta, tensors)
    _check_finite(path, tensors)
    model = {k[len("model/"):]: v for k, v in tensors.items() if k.startswith("model/")}
    optimizer = None
    if meta["optimizer"] is not None:
        om = meta["optimizer"]
        state: dict[int, dict] = {int(p): dict(om["scalars"].get(str(p), {})) for p in om["params"]}
        for k, v in tensors.items():
            if k.startswith("optim/"):
                _, pid, name = k.split("/", 2)
                state.setdefault(int(pid), {})[name] = v
        groups = [dict(g, betas=tuple(g["betas"])) if "betas" in g else dict(g) for g in om["param_groups"]]
        optimizer = {"state": state, "param_groups": groups}
    rng = {}
    for rank, rj in enumerate(meta["rng"]):
        prefix = f"rng/{rank}/"
        rng[rank] = ({k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}, rj)
    return Checkpoint(path, meta["step"], meta["config"], model, optimizer, meta["scaler"], meta["sampler"], rng)


# ---------------------------------------------------------------------------------------------- fine-tuning


def zero_start_names(model: torch.nn.Module, names) -> list[str]:
    """The parameter or buffer names among ``names`` (``mlp_fine.skip_gate.weight``) that belong to one of the
    method's ``zero_start_layers`` (:class:`viewseg.model.method.Method`), sorted."""
    layers = set(model.zero_start_layers)
    return sorted(n for n in names if len(parts := n.split(".")) >= 2 and parts[-2] in layers)


def load_for_finetune(model: torch.nn.Module, ckpt: Checkpoint, log: Callable[[str], None] = print) -> list[str]:
    """Initialise ``model`` from a checkpoint's weights (``--init-from``); returns the re-initialised names.

    Parameters whose shape differs only in the class dimension (the checkpoint's ``model.num_classes`` against
    the method's :attr:`~viewseg.model.method.Method.num_classes`) belong to the semantic head: they keep the
    model's fresh initialisation, and a message names them. The method's ``zero_start_layers``
    (:func:`zero_start_names`; ViewSeg's view gates ``skip_gate``) that the checkpoint lacks start at zero, where
    the model computes what the checkpoint did, and a message names them. Any other shape mismatch, missing or
    unexpected parameter raises :class:`CheckpointError` naming it.
    """
    own = model.state_dict()
    old_k = int(ckpt.config.get("model", {}).get("num_classes", -1))
    new_k = int(model.num_classes)
    zero_started = zero_start_names(model, set(own) - set(ckpt.model))
    missing = sorted(set(own) - set(ckpt.model) - set(zero_started))
    unexpected = sorted(set(ckpt.model) - set(own))
    if missing or unexpected:
        raise CheckpointError(f"{ckpt.path}: does not fit the model: missing {missing[:8]}, "
                              f"unexpected {unexpected[:8]} (different backbone or architecture settings?)")
    reinit, load = [], {}
    if zero_started:
        log(f"init-from {ckpt.path}: it has no {' or '.join(sorted({k.split('.')[-2] for k in zero_started}))}; "
            f"{', '.join(zero_started)} start at zero (computing what the checkpoint did)")
    for name, mine in own.items():
        if name in zero_started:
            load[name] = torch.zeros_like(mine)
            continue
        theirs = ckpt.model[name]
        if theirs.shape == mine.shape:
            load[name] = theirs
            continue
        diff = [i for i, (a, b) in enumerate(zip(theirs.shape, mine.shape)) if a != b]
        is_class_dim = (theirs.ndim == mine.ndim and len(diff) == 1 and old_k != new_k
                        and theirs.shape[diff[0]] == old_k and mine.shape[diff[0]] == new_k)
        if not is_class_dim:
            raise CheckpointError(f"{ckpt.path}: parameter {name} has shape {tuple(theirs.shape)} in the checkpoint "
                                  f"and {tuple(mine.shape)} in the model")
        reinit.append(name)
    model.load_state_dict({**own, **load})
    if reinit:
        log(f"init-from {ckpt.path}: {old_k} -> {new_k} classes; re-initialised the semantic head layer(s) "
            f"{', '.join(reinit)}; every other parameter loaded")
    return reinit + zero_started


def load_encoder_state(encoder: torch.nn.Module, ckpt: Checkpoint, log: Callable[[str], None] = print) -> int:
    """Copy a checkpoint's ``encoder.*`` weights (a method whose :class:`~viewseg.model.encoder.SegmentationEncoder`
    is named ``encoder``: ViewSeg, the seg2d network) into ``encoder``; returns the number of tensors loaded. For
    the methods' :meth:`~viewseg.model.method.Method.init_encoder_from` (``init_encoder_from``).

    Raises :class:`CheckpointError` naming the file when the checkpoint has no encoder or one of another
    architecture (backbone, feature_dim).
    """
    theirs = {k[len("encoder."):]: v for k, v in ckpt.model.items() if k.startswith("encoder.")}
    if not theirs:
        raise CheckpointError(f"{ckpt.path}: has no encoder.* weights (method {ckpt.config.get('method')!r})")
    own = encoder.state_dict()
    m = ckpt.config.get("model", {})
    arch = f"backbone {m.get('backbone')!r}, feature_dim {m.get('feature_dim')}"
    missing, unexpected = sorted(set(own) - set(theirs)), sorted(set(theirs) - set(own))
    bad = [k for k in set(own) & set(theirs) if own[k].shape != theirs[k].shape]
    if missing or unexpected or bad:
        raise CheckpointError(f"{ckpt.path}: its encoder ({arch}) does not fit this model's: missing {missing[:4]}, "
                              f"unexpected {unexpected[:4]}, other shapes {sorted(bad)[:4]}")
    encoder.load_state_dict(theirs)
    log(f"init-encoder-from {ckpt.path}: {len(theirs)} encoder tensors ({arch}, step {ckpt.step})")
    return len(theirs)
