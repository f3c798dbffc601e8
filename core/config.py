"""Typed configuration dataclasses: field docs, checked values, YAML, ``--set`` overrides and generated CLI options.

A config is a dataclass whose fields are plain values (``bool``, ``int``, ``float``, ``str``, ``X | None``,
``list[X]``, ``typing.Literal[...]``) or nested config dataclasses, with a docstring under every field (the
docstring is the field's documentation everywhere: ``--help``, ``--help-config``). A field with a fixed set of
values names it once: a ``Literal`` annotation or ``field(default=..., metadata={"choices": NAMES})`` pointing at
the list's single definition. ``metadata={"metavar": "NAME"}`` sets the placeholder of a generated option.

Dotted keys name fields from the root class: ``optim.lr``, ``circle.num_views``.

- Introspection: :func:`config_keys`, :func:`field_docs`, :func:`describe_config` (``--help-config``).
- Checked construction: :func:`coerce`, :func:`build_dataclass`, :func:`config_from_dict`,
  :func:`config_from_yaml`, :func:`config_to_yaml` (``yaml.safe_dump(dataclasses.asdict(cfg))``).
- Overrides: :func:`parse_override`, :func:`apply_overrides` (``KEY=VALUE``, VALUE read as YAML).
- Command lines: :func:`add_config_arguments` creates argparse options from fields (type, help, default and
  choices from the dataclass), :func:`add_set_arguments` adds ``--set`` and ``--help-config``, and
  :func:`config_from_args` applies the options given, then every ``--set``, onto a config (``--set`` wins).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import functools
import inspect
import re
import textwrap
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any

import yaml

_GIVEN = "_config_options_given"
"""Namespace attribute where generated options record ``{dest: keys}`` when given on the command line."""
_SET_KEYS = "_config_set_keys"
"""Namespace attribute (a parser default) holding the keys ``--set`` may name, when :func:`add_set_arguments` was
given some."""


class ConfigError(ValueError):
    """A config key, value or combination that cannot be used (the message names it)."""


# ---------------------------------------------------------------------------------------------- introspection


@functools.cache
def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_union(tp) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType)


def _type_name(tp) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def config_keys(cls, prefix: str = "") -> list[str]:
    """Every settable dotted key of a config dataclass, e.g. ``optim.lr``, ``model.n_fine``."""
    out = []
    for name, tp in _hints(cls).items():
        if dataclasses.is_dataclass(tp):
            out.extend(config_keys(tp, f"{prefix}{name}."))
        else:
            out.append(f"{prefix}{name}")
    return out


@functools.cache
def _own_docs(cls) -> dict[str, str]:
    """``{field: docstring under it}`` read from the source of ``cls`` and its dataclass bases ({} without source)."""
    own: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            body = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0].body
        except (OSError, TypeError, SyntaxError):
            continue
        for node, nxt in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                    and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
                own[node.target.id] = " ".join(nxt.value.value.split())
    return own


def field_docs(cls, prefix: str = "") -> dict[str, str]:
    """``{dotted key: the docstring under the field}`` of a config dataclass and its nested ones."""
    out = {}
    for name, tp in _hints(cls).items():
        if dataclasses.is_dataclass(tp):
            out.update(field_docs(tp, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = _own_docs(cls).get(name, "")
    return out


def _resolve(cls, key: str) -> tuple[type, str]:
    """(the dataclass that declares the last part of ``key``, that field's name); ConfigError for unknown keys."""
    parts = key.split(".")
    owner = cls
    for p in parts[:-1]:
        tp = _hints(owner).get(p)
        if not dataclasses.is_dataclass(tp):
            break
        owner = tp
    else:
        if parts[-1] in _hints(owner) and not dataclasses.is_dataclass(_hints(owner)[parts[-1]]):
            return owner, parts[-1]
    raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(config_keys(cls))}")


def _choices(owner, name: str) -> tuple | None:
    """The allowed values of a field: ``metadata["choices"]`` or the values of a ``Literal`` annotation."""
    f = {f.name: f for f in dataclasses.fields(owner)}[name]
    if "choices" in f.metadata:
        return tuple(f.metadata["choices"])
    tp = _hints(owner)[name]
    for t in (typing.get_args(tp) if _is_union(tp) else (tp,)):
        if typing.get_origin(t) is typing.Literal:
            return typing.get_args(t)
    return None


def _get(cfg, key: str):
    for p in key.split("."):
        cfg = getattr(cfg, p)
    return cfg


def describe_config(cfg, keys: Sequence[str] | None = None) -> str:
    """One paragraph per config key (``keys``, default all): ``key = value  (type)`` (plus the choices) and its
    docstring."""
    docs = field_docs(type(cfg))
    out = []
    for key in config_keys(type(cfg)) if keys is None else keys:
        owner, name = _resolve(type(cfg), key)
        tp = str(_hints(owner)[name]).replace("typing.", "").replace("<class '", "").replace("'>", "")
        if (choices := _choices(owner, name)) is not None:
            tp += "; one of " + ", ".join(map(str, choices))
        out.append(f"{key} = {_get(cfg, key)!r}  ({tp})\n"
                   + textwrap.fill(docs[key], 100, initial_indent="    ", subsequent_indent="    "))
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------- typed values


def coerce(value: Any, tp, key: str) -> Any:
    """``value`` checked against the annotation ``tp`` (bool, int, float, str, Literal, None-unions, list[...],
    nested dataclasses from dicts); ints are accepted for floats, numeric strings for numbers. ConfigError
    otherwise."""
    origin = typing.get_origin(tp)
    if _is_union(tp):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return coerce(value, a, key)
            except ConfigError:
                pass
        raise ConfigError(f"{key}: {value!r} is not a {_type_name(tp)}")
    if origin is typing.Literal:
        if value in typing.get_args(tp) and type(value) in {type(a) for a in typing.get_args(tp)}:
            return value
        raise ConfigError(f"{key}: {value!r} is not one of {', '.join(map(str, typing.get_args(tp)))}")
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        (elem,) = typing.get_args(tp)[:1] or (Any,)
        return [coerce(v, elem, f"{key}[{i}]") for i, v in enumerate(value)]
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping of {tp.__name__} fields, got {value!r}")
        return build_dataclass(tp, value, key)
    if tp is Any:
        return value
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{key}: expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{key}: expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)  # YAML 1.1 reads "1e-4" as a string
            except ValueError:
                pass
        raise ConfigError(f"{key}: expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{key}: expected a string, got {value!r}")
    raise ConfigError(f"{key}: unsupported field type {_type_name(tp)}")


def build_dataclass(cls, values: dict, prefix: str = ""):
    """``cls(**values)`` with every value type-checked (and checked against the field's choices); unknown keys
    raise ConfigError listing the valid ones."""
    hints = _hints(cls)
    unknown = sorted(set(values) - set(hints))
    where = f"{prefix}." if prefix else ""
    if unknown:
        raise ConfigError(f"unknown config key(s) {', '.join(where + k for k in unknown)}; valid keys: "
                          f"{', '.join(where + k for k in hints)}")
    kwargs = {k: coerce(v, hints[k], where + k) for k, v in values.items()}
    for k, v in kwargs.items():
        choices = None if dataclasses.is_dataclass(hints[k]) else _choices(cls, k)
        if choices is None or v is None:
            continue
        for x in v if isinstance(v, list) else [v]:  # a list field: each element
            if x not in choices:
                raise ConfigError(f"{where + k}: {x!r} is not one of {', '.join(map(str, choices))}")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{prefix or cls.__name__}: {e}") from e


def config_to_yaml(cfg) -> str:
    """The config as YAML text (``yaml.safe_dump(dataclasses.asdict(cfg))``, field order kept)."""
    return yaml.safe_dump(dataclasses.asdict(cfg), sort_keys=False)


def config_from_dict(cls, d: dict):
    """Inverse of ``dataclasses.asdict`` with type checks (missing keys keep their defaults)."""
    if not isinstance(d, dict):
        raise ConfigError(f"a config must be a mapping, got {type(d).__name__}")
    return build_dataclass(cls, d)


def config_from_yaml(cls, text: str):
    """Inverse of :func:`config_to_yaml`."""
    return config_from_dict(cls, yaml.safe_load(text))


# ---------------------------------------------------------------------------------------------- overrides


def parse_override(text: str) -> tuple[str, str]:
    """``"optim.lr=1e-4"`` -> ``("optim.lr", "1e-4")``."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set takes KEY=VALUE (e.g. optim.lr=1e-4), got {text!r}")
    return key.strip(), value.strip()


def _parse_value(raw: str, tp, key: str) -> Any:
    """The text of a ``--set`` value read as YAML and checked against ``tp``; a string field takes the text as
    written (e.g. a path that looks like a number)."""
    try:
        value = yaml.safe_load(raw) if raw else ""
    except yaml.YAMLError:
        value = raw
    if tp is str or (_is_union(tp) and str in typing.get_args(tp) and value is not None):
        value = raw
    return coerce(value, tp, key)


def _with_values(cfg, values: Mapping[str, Any]):
    """A checked copy of ``cfg`` with ``{dotted key: value}`` set."""
    d = dataclasses.asdict(cfg)
    for key, value in values.items():
        _resolve(type(cfg), key)
        *parents, last = key.split(".")
        node = d
        for p in parents:
            node = node[p]
        node[last] = value
    return config_from_dict(type(cfg), d)


def apply_overrides(cfg, overrides: Sequence[str], keys: Sequence[str] | None = None):
    """A copy of ``cfg`` with ``KEY=VALUE`` overrides applied in order (keys dotted from ``type(cfg)``); VALUE is
    read as YAML (``null``, ``true``, ``[a, b]``) and type-checked against the field. Unknown keys (with ``keys``:
    keys not among them) raise ConfigError listing the valid keys."""
    values: dict[str, Any] = {}
    for text in overrides:
        key, raw = parse_override(text)
        if keys is not None and key not in keys:
            raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(keys)}")
        owner, name = _resolve(type(cfg), key)
        values[key] = _parse_value(raw, _hints(owner)[name], key)
    return _with_values(cfg, values)


# ---------------------------------------------------------------------------------------------- command lines


class _ConfigOption(argparse.Action):
    """Stores the value (``const`` for a switch) and records ``{dest: keys}`` for :func:`config_from_args`."""

    def __init__(self, option_strings, dest, keys=(), **kwargs):
        self.keys = keys
        super().__init__(option_strings, dest, **kwargs)

    def format_usage(self) -> str:
        return " | ".join(self.option_strings)  # one name, or a --x | --no-x pair

    def __call__(self, parser, namespace, values, option_string=None):
        if self.nargs == 0:
            values = self.const if len(self.option_strings) == 1 else not option_string.startswith("--no-")
        setattr(namespace, self.dest, values)
        given = dict(getattr(namespace, _GIVEN, {}))
        given[self.dest] = self.keys
        setattr(namespace, _GIVEN, given)


def _plain(doc: str) -> str:
    """A docstring as terminal text: ``code`` and :role:`~target` markup removed."""
    return re.sub(r":\w+:`~?([^`]*)`", r"\1", doc).replace("``", "")


def add_config_arguments(parser: argparse.ArgumentParser, cfg_cls, flags: Mapping[str, str | Sequence[str]],
                         defaults=None, required: Sequence[str] = ()) -> None:
    """Add one option per entry of ``flags`` (``{"--views": "circle.num_views", "--seed": ("circle.seed",
    "pairs.seed"), "dataset": "dataset"}``; a name without a leading ``-`` is a positional argument).

    Everything else comes from the field (the first key's): the help is its docstring, the default its value in
    ``defaults`` (an instance; default ``cfg_cls()``), the choices its ``Literal`` / ``metadata["choices"]``;
    ``int``/``float``/``str`` (also ``X | None``) take one value parsed as that type, ``list[X]`` one or more, and
    ``bool`` is a switch that sets the opposite of the default (name it ``--x`` or ``--no-x`` accordingly), or,
    named ``--[no-]x``, the pair ``--x`` (true) / ``--no-x`` (false).
    ``required`` lists options that must be given. The parsed value sits at ``args.<dest>`` (argparse's dest from
    the name); :func:`config_from_args` applies the options given onto a config.
    """
    defaults = cfg_cls() if defaults is None else defaults
    docs = field_docs(cfg_cls)
    for name, keys in flags.items():
        keys = (keys,) if isinstance(keys, str) else tuple(keys)
        owner, fname = _resolve(cfg_cls, keys[0])
        tp, meta = _hints(owner)[fname], {f.name: f for f in dataclasses.fields(owner)}[fname].metadata
        doc = docs[keys[0]] + (f" (sets {' and '.join(keys)})" if len(keys) > 1 else "")
        kwargs: dict[str, Any] = {"help": _plain(doc).replace("%", "%%"), "default": _get(defaults, keys[0]),
                                  "keys": keys}
        if (choices := _choices(owner, fname)) is not None:
            kwargs["choices"] = choices
        if "metavar" in meta:
            kwargs["metavar"] = meta["metavar"]
            if choices is not None:  # argparse shows them in place of the metavar only
                kwargs["help"] += f" (choices: {', '.join(map(str, choices))})"
        inner = [t for t in typing.get_args(tp) if t is not type(None)] if _is_union(tp) else [tp]
        if len(inner) != 1:
            raise TypeError(f"{name}: no command-line option for field {keys[0]} of type {_type_name(tp)}")
        (inner,) = inner
        if typing.get_origin(inner) is typing.Literal:
            inner = type(typing.get_args(inner)[0])
        if inner is bool:
            kwargs.update(nargs=0, const=not kwargs["default"])
        elif typing.get_origin(inner) in (list, tuple) and typing.get_args(inner)[0] in (int, float, str):
            kwargs.update(nargs="+", type=typing.get_args(inner)[0])
        elif inner in (int, float, str):
            kwargs["type"] = inner
        else:
            raise TypeError(f"{name}: no command-line option for field {keys[0]} of type {_type_name(tp)}")
        names = [name]
        if name.startswith("--[no-]"):
            if inner is not bool:
                raise TypeError(f"{name}: only a bool field has a --[no-] pair of options")
            names = ["--" + name[7:], "--no-" + name[7:]]
        if name.startswith("-"):
            kwargs["required"] = name in required
        parser.add_argument(*names, action=_ConfigOption, **kwargs)


class _DescribeConfig(argparse.Action):
    """``--help-config`` of a command with fixed defaults: print :func:`describe_config` and exit (as ``--help``)."""

    def __init__(self, option_strings, dest, defaults=None, keys=None, **kwargs):
        self.defaults, self.keys = defaults, keys
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(describe_config(self.defaults, self.keys))
        parser.exit()


def add_set_arguments(parser: argparse.ArgumentParser, example: str, defaults=None,
                      keys: Sequence[str] | None = None) -> None:
    """Add ``--set KEY=VALUE`` (repeatable, into ``args.overrides``; absent when not given) and ``--help-config``.

    With ``defaults`` (a config instance), ``--help-config`` prints :func:`describe_config` of it and exits at
    once; without, it is a switch (``args.help_config``) for a command whose defaults depend on other options
    (e.g. a preset). ``keys`` limits ``--set`` and ``--help-config`` to these keys (a command that uses only some
    fields of a shared config); :func:`config_from_args` refuses the others."""
    if keys is not None:
        keys = tuple(keys)
        parser.set_defaults(**{_SET_KEYS: keys})
    parser.add_argument("--set", dest="overrides", action="append", default=argparse.SUPPRESS, metavar="KEY=VALUE",
                        help=f"override one config value, e.g. --set {example}; VALUE is YAML (null, true, [a, b]) "
                             "and checked against the field's type; repeatable; applied after every other option")
    help_config = "explain every config key (type, default, meaning) and exit"
    if defaults is None:
        parser.add_argument("--help-config", action="store_true", help=help_config)
    else:
        parser.add_argument("--help-config", action=_DescribeConfig, defaults=defaults, keys=keys, help=help_config)


def config_from_args(cfg, args: argparse.Namespace):
    """A checked copy of ``cfg`` with the generated options given on the command line (:func:`add_config_arguments`)
    applied, then every ``--set`` (:func:`add_set_arguments`, within its ``keys``); options not given leave
    ``cfg`` as it is."""
    given = getattr(args, _GIVEN, {})
    cfg = _with_values(cfg, {key: getattr(args, dest) for dest, keys in given.items() for key in keys})
    return apply_overrides(cfg, getattr(args, "overrides", []), getattr(args, _SET_KEYS, None))
