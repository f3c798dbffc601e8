"""The method interface: what training and evaluation need from a novel-view method, and nothing more.

A method is an ``nn.Module`` that

* is built from its config dataclass (``config_cls``; ``from_config``), which a checkpoint stores with the name
  the method was trained under (:mod:`viewseg.model.checkpoint`, :mod:`viewseg.model.registry`);
* names its training data (``trains_on``): ``"pairs"`` (:class:`viewseg.data.pairs.PairSample` batches: source
  views + sampled target and source rays) or ``"views"`` (:class:`viewseg.data.views.ViewBatch`: single views);
* gives its loss on one such batch (:meth:`loss` -> an object with ``total``, a 0-dim tensor to back-propagate,
  and ``as_dict()``, every term as a float for logging, ``"total"`` included);
* predicts a target view of a pair (:meth:`predict` -> :class:`TargetPrediction`) from the pair's sources, with
  the source cameras it is given (exact or noisy); what else of the sample it may look at is the method's rule
  (the oracle sees the target image, by definition; ViewSeg never does).

The rest has defaults that a method overrides where it has something to say: the trainer's compiled path
(:meth:`compile_for_training`), what DistributedDataParallel must know (:attr:`ddp_find_unused_parameters`), the
evaluation's inference setting (:meth:`set_inference`), reseeding per process, retired config keys, and what
fine-tuning needs: the class dimension ``--init-from`` may change (:attr:`num_classes`), the layers that start at
zero and the encoder ``init_encoder_from`` copies (:meth:`init_encoder_from`). The trainer optimises
``parameters()`` with one Adam group.

One trainer (:mod:`viewseg.train.trainer`) and one evaluation loop (:mod:`viewseg.eval.evaluate`) serve every
method, and ask a method for nothing else. ARCHITECTURE.md shows a complete toy method.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

#: The kinds of training data a method can ask for.
TRAINS_ON = ("pairs", "views")

#: The inference settings of :meth:`Method.set_inference`: ``fast`` (the method's default), ``compiled`` (that,
#: through ``torch.compile``) and ``exact`` (every computation in full, float32: the reference).
INFERENCE_MODES = ("fast", "compiled", "exact")


@dataclass
class TargetPrediction:
    """A method's prediction of one whole target view at H x W (numpy, on the CPU)."""

    semantic: np.ndarray
    """(H, W) int64 class ids of the label set; :data:`viewseg.labelmaps.NO_PREDICTION` where the method has none."""
    depth: np.ndarray
    """(H, W) float32 planar depth in metres; 0 where the method has none."""
    rgb: np.ndarray | None = None
    """(H, W, 3) float32 colour in [0, 1], or None for methods that do not predict colour."""


@dataclass
class MethodLoss:
    """A loss for methods without a typed loss of their own: the total and its named terms."""

    total: Any
    """0-dim tensor with the graph."""
    terms: dict[str, float]
    """Every term as a float, for logging."""

    def as_dict(self) -> dict[str, float]:
        return {"total": float(self.total.detach()), **self.terms}


class Method:
    """Mixin of every method (with ``torch.nn.Module``); see the module docstring."""

    config_cls: ClassVar[type]
    """The config dataclass the method is built from."""
    trains_on: ClassVar[str]
    """``"pairs"`` or ``"views"`` (:data:`TRAINS_ON`)."""
    retired_options: ClassVar[tuple] = ()
    """Settings of ``config_cls`` that were removed (:class:`viewseg.core.retired.Retired`, keys of the method's
    config): a saved config with one at its ``off`` value loads without it, one switched on is refused."""
    zero_start_layers: ClassVar[tuple[str, ...]] = ()
    """Layers (by attribute name, e.g. ``skip_gate``) at whose zero the method computes what it does without them:
    ``--init-from`` a checkpoint that lacks them starts them at zero
    (:func:`viewseg.model.checkpoint.load_for_finetune`)."""
    reseed_per_rank: ClassVar[bool] = True
    """The trainer reseeds torch with ``seed + 1 + rank`` after building the model, so that every process draws
    its own training randomness. The 2D network keeps False: its runs then reproduce earlier versions bit for bit."""

    @classmethod
    def from_config(cls, cfg: Any) -> "Method":
        """The method with fresh weights."""
        return cls(cfg)

    def loss(self, batch: Any):
        """The training loss of one batch of ``trains_on`` data (module docstring)."""
        raise NotImplementedError

    def predict(self, sample: Any, src_c2w, height: int, width: int) -> TargetPrediction:
        """The whole target view of ``sample`` (an unbatched PairSample with its full target) at ``height`` x
        ``width``, with ``src_c2w`` (V, 4, 4) as the source cameras; eval mode, no gradients."""
        raise NotImplementedError

    def parameter_groups(self) -> list[dict]:
        """The optimiser's parameter groups (``torch.optim`` form: dicts with ``params`` and optional per-group
        settings). The default: one group of every parameter, in ``parameters()`` order; a method that wants
        other settings for some layers returns more groups."""
        return [{"params": list(self.parameters())}]

    def compile_for_training(self) -> bool:
        """Make the training computation go through ``torch.compile`` from now on (``TrainConfig.compile``);
        False when the method has no compiled path (the default: the trainer trains eagerly and says so)."""
        return False

    @property
    def ddp_find_unused_parameters(self) -> bool:
        """Whether some parameters may get no gradient in a training step (DistributedDataParallel's
        ``find_unused_parameters``, which costs a graph traversal per step); default False."""
        return False

    @property
    def num_classes(self) -> int:
        """Logits per pixel of the method's semantic head, -1 for none (the default). ``--init-from`` a checkpoint
        with another ``model.num_classes`` re-initialises the parameters that differ only in this dimension
        (:func:`viewseg.model.checkpoint.load_for_finetune`)."""
        return -1

    def init_encoder_from(self, ckpt, log=print) -> int:
        """Initialise the method's image encoder from checkpoint ``ckpt`` (a
        :class:`viewseg.model.checkpoint.Checkpoint`; ``init_encoder_from``), saying what it loaded through
        ``log``; returns the number of tensors loaded. The default: a CheckpointError, the method has no encoder."""
        from viewseg.model.checkpoint import CheckpointError

        raise CheckpointError(f"the model ({type(self).__name__}) has no encoder to initialise from {ckpt.path}")

    def set_inference(self, mode: str) -> None:
        """How :meth:`predict` computes from now on, one of :data:`INFERENCE_MODES`; a method with one way to
        predict ignores it (the default)."""
