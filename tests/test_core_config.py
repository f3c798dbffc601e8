"""viewseg.core.config: typed values, unknown keys, choices, generated options and their precedence."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Literal

import pytest

from viewseg.core.config import (
    ConfigError,
    add_config_arguments,
    add_set_arguments,
    apply_overrides,
    config_from_args,
    config_from_yaml,
    config_keys,
    config_to_yaml,
    describe_config,
    field_docs,
)

SHAPES = ("box", "ball")


@dataclass
class Inner:
    """A nested part."""

    count: int = 3
    """How many things, 100% of them."""
    shape: str = field(default="box", metadata={"choices": SHAPES})
    """Shape of each thing."""
    seed: int = 0
    """Seed of the inner draws."""


@dataclass
class Root:
    """The root config."""

    name: str = "a"
    """A name that may look like a number."""
    scale: float = 1.0
    """A scale factor."""
    size: int | None = None
    """Optional size; None = automatic."""
    tags: list[str] | None = None
    """Some tags."""
    mode: Literal["fast", "exact"] = "fast"
    """How to run."""
    verbose: bool = False
    """Say more."""
    quiet_off: bool = True
    """A switch that is on by default."""
    seed: int = 0
    """Seed of the outer draws."""
    inner: Inner = field(default_factory=Inner)
    """The nested part."""


FLAGS = {"--name": "name", "--scale": "scale", "--size": "size", "--tags": "tags", "--mode": "mode",
         "--verbose": "verbose", "--no-quiet-off": "quiet_off", "--count": "inner.count", "--shape": "inner.shape",
         "--seed": ("seed", "inner.seed")}


def _parser(defaults=None) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tool", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_config_arguments(p, Root, FLAGS, defaults=defaults)
    add_set_arguments(p, "inner.count=5")
    return p


def test_keys_docs_and_yaml_round_trip():
    keys = config_keys(Root)
    assert keys[-3:] == ["inner.count", "inner.shape", "inner.seed"] and "inner" not in keys
    docs = field_docs(Root)
    assert set(docs) == set(keys) and docs["inner.count"] == "How many things, 100% of them."
    cfg = Root(tags=["x"], inner=Inner(count=7))
    assert config_from_yaml(Root, config_to_yaml(cfg)) == cfg
    text = describe_config(cfg)
    assert "inner.count = 7  (int)\n    How many things" in text and "(str; one of box, ball)" in text
    assert "mode = 'fast'  (Literal['fast', 'exact']; one of fast, exact)" in text


def test_coercion_errors_name_the_key():
    cfg = Root()
    assert apply_overrides(cfg, ["scale=2", "size=null", "tags=[a, b]", "name=1e5", "inner.count=4"]) == Root(
        scale=2.0, tags=["a", "b"], name="1e5", inner=Inner(count=4))
    for text, message in [("inner.count=1.5", "inner.count: expected an integer"),
                          ("verbose=3", "verbose: expected true or false"),
                          ("scale=abc", "scale: expected a number"),
                          ("size=[1]", r"size: \[1\] is not a int \| None"),
                          ("tags=a", r"tags: 'a' is not a list\[str\] \| None"),
                          ("scale", "KEY=VALUE")]:
        with pytest.raises(ConfigError, match=message):
            apply_overrides(cfg, [text])
    with pytest.raises(ConfigError, match="unknown config key.*inner.bogus"):
        config_from_yaml(Root, config_to_yaml(cfg).replace("  count:", "  bogus: 1\n  count:"))


def test_unknown_key_lists_the_valid_ones():
    for key in ("inner.cont", "inner", "nope.count", "name.x"):
        with pytest.raises(ConfigError, match=rf"unknown config key '{key}'; valid keys: name, scale, .*inner\.seed"):
            apply_overrides(Root(), [f"{key}=1"])


def test_choices_from_metadata_and_literal():
    assert apply_overrides(Root(), ["inner.shape=ball", "mode=exact"]).mode == "exact"
    with pytest.raises(ConfigError, match="inner.shape: 'cone' is not one of box, ball"):
        apply_overrides(Root(), ["inner.shape=cone"])
    with pytest.raises(ConfigError, match="mode: 'slow' is not one of fast, exact"):
        apply_overrides(Root(), ["mode=slow"])
    p = _parser()
    with pytest.raises(SystemExit):
        p.parse_args(["--shape", "cone"])
    with pytest.raises(SystemExit):
        p.parse_args(["--mode", "slow"])
    assert "{box,ball}" in p.format_usage() and "{fast,exact}" in p.format_usage()


def test_generated_help_has_every_field_doc_and_default():
    text = " ".join(_parser(defaults=Root(scale=2.5)).format_help().split())
    docs = field_docs(Root)
    for key in ("name", "scale", "size", "tags", "mode", "verbose", "quiet_off", "inner.count", "inner.shape"):
        assert docs[key] in text, key
    assert "(default: 2.5)" in text and "(sets seed and inner.seed)" in text
    assert "--no-quiet-off" in text and "--set KEY=VALUE" in text and "--help-config" in text


def test_flags_then_set_precedence_and_untouched_defaults():
    p = _parser()
    args = p.parse_args(["--count", "5", "--scale", "3", "--tags", "x", "y", "--verbose", "--no-quiet-off",
                         "--seed", "9", "--set", "inner.count=6", "--set", "name=007"])
    assert args.count == 5 and args.tags == ["x", "y"]  # the parsed value sits at argparse's dest
    start = Root(size=4, inner=Inner(shape="ball"))
    cfg = config_from_args(start, args)
    assert cfg == Root(name="007", scale=3.0, size=4, tags=["x", "y"], verbose=True, quiet_off=False, seed=9,
                       inner=Inner(count=6, shape="ball", seed=9))
    assert start == Root(size=4, inner=Inner(shape="ball"))  # a copy: the input stays as it was
    # options not given leave the starting config as it is (e.g. a resumed run's saved values)
    assert config_from_args(start, p.parse_args([])) == start
    with pytest.raises(SystemExit):
        p.parse_args(["--count", "x"])
    with pytest.raises(ConfigError, match="unknown config key 'bogus'"):
        config_from_args(start, p.parse_args(["--set", "bogus=1"]))


def test_help_config_with_fixed_defaults_exits(capsys):
    p = argparse.ArgumentParser(prog="tool")
    p.add_argument("positional")  # required, yet --help-config works alone (as --help does)
    add_set_arguments(p, "inner.count=5", defaults=Root())
    with pytest.raises(SystemExit) as e:
        p.parse_args(["--help-config"])
    assert e.value.code == 0 and "inner.shape = 'box'" in capsys.readouterr().out


def test_switch_pair_list_choices_and_limited_set_keys(capsys):
    @dataclass
    class Opts:
        preview: bool = True
        """Draw a preview."""
        kinds: list[str] = field(default_factory=lambda: ["box"], metadata={"choices": SHAPES, "metavar": "KIND"})
        """Which kinds."""
        count: int = 1
        """How many."""

    p = argparse.ArgumentParser(prog="tool")
    add_config_arguments(p, Opts, {"--[no-]preview": "preview", "--kinds": "kinds"})
    add_set_arguments(p, "count=2", defaults=Opts(), keys=["kinds", "count"])
    assert "[--preview | --no-preview]" in p.format_usage() and "(choices: box, ball)" in p.format_help()
    assert config_from_args(Opts(), p.parse_args(["--no-preview"])).preview is False
    assert config_from_args(Opts(preview=False), p.parse_args(["--preview"])).preview is True
    assert config_from_args(Opts(), p.parse_args(["--kinds", "ball", "box", "--set", "count=3"])) == Opts(
        True, ["ball", "box"], 3)
    with pytest.raises(ConfigError, match="kinds: 'cone' is not one of box, ball"):  # each element of a list
        config_from_args(Opts(), p.parse_args(["--set", "kinds=[ball, cone]"]))
    with pytest.raises(ConfigError, match="unknown config key 'preview'; valid keys: kinds, count"):
        config_from_args(Opts(), p.parse_args(["--set", "preview=false"]))
    with pytest.raises(SystemExit) as e:
        p.parse_args(["--help-config"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and out.startswith("kinds = ['box']") and "preview" not in out
