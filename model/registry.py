"""The registry of methods: name -> the class that implements :class:`viewseg.model.method.Method`.

Adding a method is one file plus one line in :data:`METHODS` (``"name": "module:Class"``; imported only when used,
so a method's dependencies cost nothing to the others). Tests and plug-ins may call :func:`register_method`.
A checkpoint records the name its method was trained under; a method that shares another's weights (the CloudSeg
lifting and the oracle use the 2D network) can be built from that method's checkpoint.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

METHODS: dict[str, str | type] = {
    "viewseg": "viewseg.model.viewseg:ViewSeg",
    "seg2d": "viewseg.model.seg2d:Seg2DNet",
    "oracle": "viewseg.model.seg2d:Seg2DNet",
    "cloudseg": "viewseg.model.cloudseg:CloudSeg",
}
"""Every method by name. ``seg2d`` and ``oracle`` are one class: the 2D network, which as a target-view method
segments the target image itself (the paper's oracle)."""


class UnknownMethodError(ValueError):
    """A method name that is not registered (the message lists the registered ones)."""


def register_method(name: str, cls: type) -> None:
    """Add (or replace) a method under ``name``."""
    METHODS[name] = cls


def method_class(name: str) -> type:
    """The class registered under ``name``."""
    if name not in METHODS:
        raise UnknownMethodError(f"unknown method {name!r}; methods: {', '.join(METHODS)}")
    entry = METHODS[name]
    if isinstance(entry, str):
        module, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(module), attr)
    return entry


def method_config(name: str, values: dict[str, Any] | None = None):
    """The config of method ``name`` from a mapping (unknown keys are an error naming them)."""
    cls = method_class(name).config_cls
    values = dict(values or {})
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"method {name!r}: unknown config key(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
    return cls(**values)


def build_method(name: str, cfg=None):
    """A fresh method ``name`` from its config object (or a mapping; None = defaults)."""
    cls = method_class(name)
    if cfg is None or isinstance(cfg, dict):
        cfg = method_config(name, cfg)
    return cls.from_config(cfg)


def trained_method(config: dict) -> str:
    """The method a checkpoint's config was trained as (checkpoints before the registry: ViewSeg, or the 2D
    network when ``kind`` says ``seg2d``)."""
    return config.get("method") or ("seg2d" if config.get("kind") == "seg2d" else "viewseg")


def load_method(checkpoint, method: str | None = None, overrides: dict[str, Any] | None = None,
                device="cpu"):
    """The method of a checkpoint (file or run folder), in eval mode on ``device``, and the run's config dict.

    ``method`` evaluates the weights as another method that shares them (e.g. ``cloudseg`` or ``oracle`` from a
    ``seg2d`` run); ``overrides`` set fields of that method's config (e.g. ``{"depth_source": "true"}``).
    The encoder is built without pretrained weights (they come from the checkpoint). The method's retired
    settings (``retired_options``) are dropped from the saved config where off; a checkpoint with one switched on
    is a CheckpointError naming the option and the tag of its code (:mod:`viewseg.core.retired`).
    """
    from viewseg.core.retired import RetiredOptionError, drop_retired, under
    from viewseg.model.checkpoint import CheckpointError, load_checkpoint

    ckpt = load_checkpoint(checkpoint)
    trained = trained_method(ckpt.config)
    name = method or trained
    cls, base = method_class(name), method_class(trained)
    if not issubclass(cls, base):
        raise CheckpointError(f"{ckpt.path}: holds a {trained!r} model, which cannot be evaluated as {name!r}")
    try:
        saved = drop_retired(ckpt.config, under("model", cls.retired_options), str(ckpt.path))
    except RetiredOptionError as e:
        raise CheckpointError(str(e)) from None
    values = dict(saved.get("model", {}), **(overrides or {}))
    if "encoder_weights" in values:
        values["encoder_weights"] = None  # the weights come from the checkpoint: no download
    try:
        model = build_method(name, values)
        model.load_state_dict(ckpt.model)
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{ckpt.path}: weights do not fit the {name!r} method: {e}") from e
    return model.to(device).eval(), ckpt.config
