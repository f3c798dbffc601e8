"""Where the trainer's batches come from: one source per kind of training data a method asks for.

Both are resumable exactly: a checkpoint saves :meth:`state`, and a resumed run draws the same batches as an
uninterrupted one.

* :class:`PairBatches` (``trains_on = "pairs"``): seeded-shuffled epochs over the pairs, sharded over processes
  (DistributedSampler), the ray pixels drawn per (seed, epoch, item) by :class:`viewseg.data.pairs.PairDataset`;
  state = epoch and batch within it.
* :class:`ViewBatches` (``trains_on = "views"``): the views of step ``s`` drawn with
  ``numpy.random.default_rng([seed, s])`` (with replacement only when a batch is larger than the dataset); no
  state.

A bad dataset file met while loading a batch raises its own error (:class:`viewseg.data.images.ImageFileError`,
:class:`viewseg.data.layout.DatasetFolderError`, naming the file) in the training process, also when the batch was
loaded by a DataLoader worker (which would otherwise turn it into a RuntimeError holding the worker's traceback).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from viewseg.data.images import ImageFileError
from viewseg.data.layout import DatasetFolderError
from viewseg.data.pairs import PairDataset, collate_pairs
from viewseg.data.release import ReleaseOptions
from viewseg.data.views import ViewDataset


def release_options(d) -> ReleaseOptions:
    """How to read ``d.root`` (a :class:`viewseg.train.config.DataConfig`) if it is release data."""
    return ReleaseOptions(d.split, d.release_image_root, d.release_depth_units)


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


@dataclass
class LoadFailure:
    """What a (worker's) item or batch is when reading it failed on a bad dataset file: the error, raised again by
    the training process (:meth:`PairBatches.next`)."""

    error: Exception


class _Guarded(Dataset):
    """The dataset's items, or a :class:`LoadFailure` for an item whose files are bad."""

    def __init__(self, dataset: Dataset):
        self.dataset = dataset

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, index: int):
        try:
            return self.dataset[index]
        except (ImageFileError, DatasetFolderError) as e:
            return LoadFailure(e)


def _collate(items):
    """:func:`collate_pairs`, or the first :class:`LoadFailure` among the items."""
    failed = [it for it in items if isinstance(it, LoadFailure)]
    return failed[0] if failed else collate_pairs(items)


class PairBatches:
    """Batches of :class:`viewseg.data.pairs.PairSample` for the training run ``cfg`` on process ``rank``."""

    def __init__(self, cfg, rank: int, world_size: int, pin_memory: bool):
        d, o = cfg.data, cfg.optim
        self.dataset = PairDataset(d.root, d.scenes, d.label_set, (d.width, d.height), d.rays_per_image,
                                   d.source_rays_per_image, o.seed, include_full_target=False, max_pairs=d.max_pairs,
                                   release=release_options(d))
        self.sampler = ResumableSampler(self.dataset, o.batch_size, world_size, rank, o.seed)
        if self.sampler.batches_per_epoch < 1:
            raise DatasetFolderError(f"{d.root}: {len(self.dataset)} pairs cannot fill one batch of {o.batch_size} "
                                     f"on each of {world_size} processes")
        self.batch_size, self.num_workers, self.pin_memory = o.batch_size, d.num_workers, pin_memory
        self.rays_per_step = o.batch_size * (d.rays_per_image + self.dataset.num_sources * d.source_rays_per_image)
        self.epoch, self.batch_in_epoch = 0, 0
        self._it = None

    def describe(self) -> str:
        return f"{len(self.dataset)} pairs from {len(self.dataset.scenes)} scene(s)"

    def state(self) -> dict:
        return {"epoch": self.epoch, "batch_in_epoch": self.batch_in_epoch}

    def restore(self, state: dict) -> None:
        self.epoch, self.batch_in_epoch = int(state["epoch"]), int(state["batch_in_epoch"])

    def _loader(self, epoch: int, start: int):
        self.dataset.set_epoch(epoch)
        self.sampler.set_epoch(epoch)
        self.sampler.start_batch = start
        return iter(DataLoader(_Guarded(self.dataset), batch_size=self.batch_size, sampler=self.sampler,
                               collate_fn=_collate, num_workers=self.num_workers, drop_last=True,
                               pin_memory=self.pin_memory,
                               generator=torch.Generator()))  # own generator: the global RNG stays untouched

    def next(self, step: int):
        """The batch of optimiser step ``step`` (0-based; called once per step, in order)."""
        if self._it is None:
            self._it = self._loader(self.epoch, self.batch_in_epoch)
        try:
            batch = next(self._it)
        except StopIteration:
            self.epoch, self.batch_in_epoch = self.epoch + 1, 0
            self._it = self._loader(self.epoch, 0)
            batch = next(self._it)
        if isinstance(batch, LoadFailure):
            raise batch.error
        self.batch_in_epoch += 1
        return batch

    def log_fields(self) -> dict:
        return {"epoch": self.epoch}

    def preview_sample(self):
        """An unbatched pair with its whole target, for previews."""
        return self.dataset.sample(0, epoch=0, include_full_target=True)


class ViewBatches:
    """Batches of :class:`viewseg.data.views.ViewBatch` for the training run ``cfg``."""

    rays_per_step = None

    def __init__(self, cfg, rank: int, world_size: int, pin_memory: bool):
        d, o = cfg.data, cfg.optim
        self.dataset = ViewDataset(d.root, d.scenes, d.label_set, d.width, d.height, release_options(d))
        self.seed, self.batch_size, self.rank = o.seed, o.batch_size, rank

    def describe(self) -> str:
        return f"{len(self.dataset)} views of {len(self.dataset.scenes)} scene(s)"

    def state(self) -> dict:
        return {}

    def restore(self, state: dict) -> None:
        pass

    def next(self, step: int):
        key = [self.seed, step] if self.rank == 0 else [self.seed, step, self.rank]
        rng = np.random.default_rng(key)
        ids = rng.choice(len(self.dataset), self.batch_size, replace=self.batch_size > len(self.dataset))
        return self.dataset.batch(ids)

    def log_fields(self) -> dict:
        return {}

    def preview_sample(self):
        return None


#: The batch source of each kind of training data (:data:`viewseg.model.method.TRAINS_ON`).
BATCH_SOURCES = {"pairs": PairBatches, "views": ViewBatches}
