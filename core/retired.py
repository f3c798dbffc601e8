"""Retired options: settings that were tried, did not pan out and were removed from the product.

Their code and tests live on at the git tag :data:`EXPERIMENTS_TAG`; ``docs/experiments.md`` has one row per
experiment with its numbers. A config or checkpoint saved before the removal still loads when such an option is at
the value that computes what the product does now (the key is dropped); one saved with it switched on is refused
with one line naming the option and the tag (:func:`drop_retired`).

Each stage lists its own retired keys beside its config (``viewseg.model.config.RETIRED``,
``viewseg.train.config.RETIRED``); this module holds only the mechanism.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from .config import ConfigError

#: The git tag of the last commit that held every retired experiment (commit 00bdc11).
EXPERIMENTS_TAG = "experiments-2026-12"

_ANY = object()


@dataclass(frozen=True)
class Retired:
    """One retired setting of a config mapping, by dotted key.

    A key that was removed (``values`` empty) is dropped when its value is ``off`` (the value that computes what
    the product does now), or whatever its value when ``off`` is :data:`ANY_VALUE` (a setting that only acted
    through another retired one); any other value is refused. A key that stays with some of its values retired
    (``values``) is refused at those values and kept otherwise."""

    key: str
    off: Any = None
    values: tuple = ()


#: ``Retired.off`` for a key dropped whatever its value.
ANY_VALUE = _ANY


def under(prefix: str, table: Iterable[Retired]) -> tuple[Retired, ...]:
    """``table``'s entries with their keys under ``prefix``: a stage's own table as the keys of a larger config
    (ViewSeg's ``view_spread`` as a run config's ``model.view_spread``)."""
    return tuple(dataclasses.replace(r, key=f"{prefix}.{r.key}") for r in table)


class RetiredOptionError(ConfigError):
    """A config or checkpoint that switches on a retired experiment."""


def retired_message(key: str, value: Any, source: str = "") -> str:
    """The one line that refuses ``key = value``."""
    where = f"{source}: " if source else ""
    return (f"{where}{key}={value!r} is a retired experiment, removed from viewseg; its code is at git tag "
            f"{EXPERIMENTS_TAG} (docs/experiments.md)")


def _lookup(d: Mapping, key: str):
    node: Any = d
    parts = key.split(".")
    for p in parts[:-1]:
        if not isinstance(node, Mapping) or p not in node:
            return None, None
        node = node[p]
    if not isinstance(node, Mapping) or parts[-1] not in node:
        return None, None
    return node, parts[-1]


def drop_retired(d: Mapping, table: Iterable[Retired], source: str = "") -> dict:
    """A deep copy of config mapping ``d`` without the retired keys of ``table`` that are off; RetiredOptionError
    (one line naming ``source``, the key and :data:`EXPERIMENTS_TAG`) for one that is on. ``d`` is unchanged."""
    out = copy.deepcopy(dict(d))
    for r in table:
        node, last = _lookup(out, r.key)
        if node is None:
            continue
        value = node[last]
        if r.values:
            if value in r.values:
                raise RetiredOptionError(retired_message(r.key, value, source))
            continue
        if r.off is not _ANY and value != r.off:
            raise RetiredOptionError(retired_message(r.key, value, source))
        del node[last]
    return out
