"""The training processes: one, or one per GPU under ``torchrun`` (WORLD_SIZE > 1), each training a
DistributedDataParallel replica on its shard of the data (gloo on CPU, nccl on CUDA); what they share in memory
(RNG states for the checkpoint, averaged loss terms for the log); the device each one trains on.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

from viewseg.model import checkpoint as ckpt_io


@dataclass(frozen=True)
class DistInfo:
    """This process's place among the training processes."""

    rank: int
    world_size: int
    local_rank: int
    created: bool
    """True when :func:`setup_distributed` started the process group (and tears it down)."""

    @property
    def is_main(self) -> bool:
        """Rank 0, the one process that writes to the run folder."""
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
    """The training device of ``TrainConfig.device`` (``auto``: CUDA when present); under torchrun the GPU of the
    process's LOCAL_RANK. RuntimeError when CUDA is asked for and absent."""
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


def gather_rng(info: DistInfo) -> list[tuple[dict, dict]]:
    """Every process's RNG states (:func:`viewseg.model.checkpoint.capture_rng`), in rank order, on every rank."""
    mine = ckpt_io.capture_rng()
    if info.world_size == 1:
        return [mine]
    out: list = [None] * info.world_size
    dist.all_gather_object(out, mine)  # in memory between the processes; files never hold pickles
    return out


def mean_terms(terms: dict[str, float], info: DistInfo) -> dict[str, float]:
    """The loss terms averaged over the processes (float64 all-reduce)."""
    if info.world_size == 1:
        return terms
    keys = sorted(terms)
    t = torch.tensor([terms[k] for k in keys], dtype=torch.float64)
    dist.all_reduce(t)
    return {k: float(v) / info.world_size for k, v in zip(keys, t)}
