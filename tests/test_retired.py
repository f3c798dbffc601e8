"""Retired experiments (viewseg.core.retired): a config or checkpoint saved with one off still loads, one with it
switched on is refused with one line naming the option and the tag that holds its code."""

import dataclasses

import pytest
import torch

from viewseg.core.retired import EXPERIMENTS_TAG, RetiredOptionError, drop_retired
from viewseg.model.checkpoint import CheckpointError, save_checkpoint
from viewseg.model.config import RETIRED, ModelConfig
from viewseg.model.registry import load_method
from viewseg.model.viewseg import ViewSeg

from tests.test_model import tiny_config

#: Per retired model key: a value it had when off (as an old config.yaml holds it) and one that switches it on.
OFF_AND_ON = {"view_spread": (False, True), "semantic_skip_pool": ("mean", "contrast"),
              "gate_target_weight": (0.0, 1.0), "gate_target_px": (4.0, None), "feature_blur": (0, 5),
              "gravity_cues": (False, True)}


def test_the_table_names_every_retired_model_key_and_none_is_a_field():
    assert sorted(r.key for r in RETIRED) == sorted(OFF_AND_ON)
    fields = {f.name for f in dataclasses.fields(ModelConfig)}
    assert fields.isdisjoint(r.key for r in RETIRED if not r.values) and "semantic_skip_pool" in fields
    assert ViewSeg.retired_options is RETIRED and EXPERIMENTS_TAG == "experiments-2026-12"


def test_an_old_model_config_with_every_option_off_loads_as_the_default():
    saved = {**dataclasses.asdict(ModelConfig()), **{k: off for k, (off, _) in OFF_AND_ON.items()}}
    assert ModelConfig(**drop_retired(saved, RETIRED)) == ModelConfig()
    kept = drop_retired({"semantic_skip": True, "semantic_skip_pool": "learned"}, RETIRED)
    assert kept == {"semantic_skip": True, "semantic_skip_pool": "learned"}  # learned stays, with its gates
    assert "gate_target_px" not in drop_retired({"gate_target_px": 1.0}, RETIRED)  # only acted with the weight


@pytest.mark.parametrize("key", sorted(k for k, (_, on) in OFF_AND_ON.items() if on is not None))
def test_an_option_switched_on_is_refused_naming_it_and_the_tag(key):
    on = OFF_AND_ON[key][1]
    with pytest.raises(RetiredOptionError) as e:
        drop_retired({key: on}, RETIRED, "run/config.yaml")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"run/config.yaml: {key}={on!r}") and EXPERIMENTS_TAG in msg


def _checkpoint(tmp_path, model, model_config: dict):
    return save_checkpoint(tmp_path / "run" / "checkpoints" / "last.ckpt", model_state=model.state_dict(),
                           optimizer_state=None, step=1, config={"method": "viewseg", "model": model_config},
                           sampler_state={}, rng_states=[])


def test_a_checkpoint_saved_with_the_options_off_evaluates_and_one_with_an_option_on_is_refused(tmp_path):
    torch.manual_seed(0)
    cfg = tiny_config(semantic_skip=True, semantic_skip_pool="learned")
    model = ViewSeg(cfg)
    old = {**dataclasses.asdict(cfg), **{k: off for k, (off, _) in OFF_AND_ON.items() if k != "semantic_skip_pool"}}
    path = _checkpoint(tmp_path, model, old)
    loaded, run_cfg = load_method(path)
    assert loaded.cfg == cfg and run_cfg["model"]["view_spread"] is False
    assert all(torch.equal(v, loaded.state_dict()[k]) for k, v in model.state_dict().items())
    path = _checkpoint(tmp_path, model, {**old, "gravity_cues": True})
    with pytest.raises(CheckpointError, match=rf"last\.ckpt: model\.gravity_cues=True is a retired experiment.*"
                                              rf"{EXPERIMENTS_TAG}") as e:
        load_method(path)
    assert "\n" not in str(e.value)
