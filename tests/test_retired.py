"""Retired experiments (viewseg.core.retired): a config or checkpoint saved with one off still loads (the model's
keys, viewseg.model.config.RETIRED; the trainer's, viewseg.train.config.RETIRED: a run resumes bit for bit and
initialises a fine-tuning), one with it switched on is refused (by loading, training and evaluation) with one line
naming the option and the tag that holds its code."""

import dataclasses
import json

import pytest
import torch

from viewseg.core.config import config_to_yaml
from viewseg.core.retired import EXPERIMENTS_TAG, RetiredOptionError, drop_retired
from viewseg.model.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from viewseg.model.config import RETIRED as MODEL_RETIRED, ModelConfig
from viewseg.model.registry import load_method
from viewseg.model.viewseg import ViewSeg
from viewseg.train.cli import main as train_main
from viewseg.train.config import PRESETS, RETIRED as TRAIN_RETIRED, DataConfig, OptimConfig, run_config_from_yaml

from tests.test_model import tiny_config

# ---------------------------------------------------------------------------------------------- the model's

#: Per retired model key: a value it had when off (as an old config.yaml holds it) and one that switches it on.
OFF_AND_ON = {"view_spread": (False, True), "semantic_skip_pool": ("mean", "contrast"),
              "gate_target_weight": (0.0, 1.0), "gate_target_px": (4.0, None), "feature_blur": (0, 5),
              "gravity_cues": (False, True)}


def test_the_table_names_every_retired_model_key_and_none_is_a_field():
    assert sorted(r.key for r in MODEL_RETIRED) == sorted(OFF_AND_ON)
    fields = {f.name for f in dataclasses.fields(ModelConfig)}
    assert fields.isdisjoint(r.key for r in MODEL_RETIRED if not r.values) and "semantic_skip_pool" in fields
    assert ViewSeg.retired_options is MODEL_RETIRED and EXPERIMENTS_TAG == "experiments-2026-12"


def test_an_old_model_config_with_every_option_off_loads_as_the_default():
    saved = {**dataclasses.asdict(ModelConfig()), **{k: off for k, (off, _) in OFF_AND_ON.items()}}
    assert ModelConfig(**drop_retired(saved, MODEL_RETIRED)) == ModelConfig()
    kept = drop_retired({"semantic_skip": True, "semantic_skip_pool": "learned"}, MODEL_RETIRED)
    assert kept == {"semantic_skip": True, "semantic_skip_pool": "learned"}  # learned stays, with its gates
    assert "gate_target_px" not in drop_retired({"gate_target_px": 1.0}, MODEL_RETIRED)  # only acted with the weight


@pytest.mark.parametrize("key", sorted(k for k, (_, on) in OFF_AND_ON.items() if on is not None))
def test_an_option_switched_on_is_refused_naming_it_and_the_tag(key):
    on = OFF_AND_ON[key][1]
    with pytest.raises(RetiredOptionError) as e:
        drop_retired({key: on}, MODEL_RETIRED, "run/config.yaml")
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


# ---------------------------------------------------------------------------------------------- the trainer's

#: The trainer's retired keys at the values every run had before their removal (as old config.yaml files hold them).
TRAIN_OFF = {"data": {"camera_noise_ramp_steps": 0, "camera_noise_source_rays": "noisy", "hflip": False},
             "optim": {"zero_start_lr_scale": 1.0}}
#: The model's retired keys at their off values (ViewSeg's config before the removal).
MODEL_OFF = {"view_spread": False, "gate_target_weight": 0.0, "gate_target_px": 4.0, "feature_blur": 0,
             "gravity_cues": False}


def _old(d: dict, extra: dict | None = None) -> dict:
    """Run config mapping ``d`` as it was saved before the removal (every retired key off), plus ``extra``."""
    d = json.loads(json.dumps(d))
    for section, values in TRAIN_OFF.items():
        d[section].update(values)
    if d.get("method", "viewseg") == "viewseg":
        d["model"].update(MODEL_OFF)
    for key, value in (extra or {}).items():
        section, name = key.split(".")
        d[section][name] = value
    return d


def _resave(run, extra: dict | None = None) -> None:
    """Rewrite ``run``'s config.yaml and last.ckpt as before the removal (see :func:`_old`)."""
    import yaml

    (run / "config.yaml").write_text(yaml.safe_dump(_old(yaml.safe_load((run / "config.yaml").read_text()), extra),
                                                    sort_keys=False))
    last = run / "checkpoints" / "last.ckpt"
    ck = load_checkpoint(last)
    save_checkpoint(last, model_state=ck.model, optimizer_state=ck.optimizer, step=ck.step,
                    config=_old(ck.config, extra), sampler_state=ck.sampler,
                    rng_states=[ck.rng[r] for r in sorted(ck.rng)], scaler_state=ck.scaler)


def test_the_table_is_the_models_under_model_and_the_trainers_own():
    assert [r.key for r in TRAIN_RETIRED[:len(MODEL_RETIRED)]] == [f"model.{r.key}" for r in MODEL_RETIRED]
    trainer = {r.key: r.off for r in TRAIN_RETIRED[len(MODEL_RETIRED):]}
    assert trainer == {f"{s}.{k}": v for s, values in TRAIN_OFF.items() for k, v in values.items()}
    fields = {f"data.{f.name}" for f in dataclasses.fields(DataConfig)} | {
        f"optim.{f.name}" for f in dataclasses.fields(OptimConfig)}
    assert fields.isdisjoint(trainer)


@pytest.mark.parametrize("name", list(PRESETS))
def test_an_old_config_yaml_with_the_options_off_reads_as_today(name):
    import yaml

    text = yaml.safe_dump(_old(yaml.safe_load(config_to_yaml(PRESETS[name]))), sort_keys=False)
    assert "zero_start_lr_scale" in text and run_config_from_yaml(text) == PRESETS[name]


@pytest.fixture(scope="module")
def runs(tiny_dataset_dir, tmp_path_factory):
    """cpu-tiny for 2 steps straight, and for 1 step saved as before the removal (to be resumed to 2)."""
    root = tmp_path_factory.mktemp("retired")
    common = ["--data", str(tiny_dataset_dir), "--preset", "cpu-tiny", "--no-progress", "--set", "cpu_threads=1",
              "--set", "optim.preview_every=0", "--set", "optim.checkpoint_every=1"]
    assert train_main([*common, "--out", str(root / "straight"), "--steps", "2"]) == 0
    assert train_main([*common, "--out", str(root / "old"), "--steps", "1"]) == 0
    _resave(root / "old")
    return root, common


def test_a_run_saved_with_the_options_off_resumes_bit_for_bit(runs, capsys):
    root, common = runs
    import shutil

    run = root / "old-resumed"
    shutil.copytree(root / "old", run)
    assert train_main([*common, "--out", str(run), "--steps", "2", "--resume"]) == 0
    out = capsys.readouterr().out  # only the step count differs: the retired keys are not settings any more
    assert "settings differ from the checkpoint's (optim.steps 1 -> 2)" in out, out
    straight, resumed = load_checkpoint(root / "straight"), load_checkpoint(run)
    assert straight.step == resumed.step == 2
    assert all(torch.equal(v, resumed.model[k]) for k, v in straight.model.items())
    assert "zero_start_lr_scale" not in (run / "config.yaml").read_text()  # written back without them
    losses = [[json.loads(x)["loss"] for x in (r / "metrics.jsonl").read_text().splitlines()]
              for r in (root / "straight", run)]
    assert losses[0] == losses[1]


@pytest.mark.parametrize("key, on", [("optim.zero_start_lr_scale", 10.0), ("data.camera_noise_ramp_steps", 3),
                                     ("data.camera_noise_source_rays", "exact"), ("model.view_spread", True)])
def test_a_run_saved_with_an_option_on_is_refused_naming_it_and_the_tag(runs, tmp_path, capsys, key, on):
    root, common = runs
    import shutil

    run = tmp_path / "on"
    shutil.copytree(root / "old", run)
    _resave(run, {key: on})
    before = (run / "checkpoints" / "last.ckpt").stat().st_mtime_ns
    assert train_main([*common, "--out", str(run), "--steps", "2", "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"config.yaml: {key}={on!r} is a retired experiment" in err, err
    assert EXPERIMENTS_TAG in err
    (run / "config.yaml").unlink()  # the checkpoint alone (the command line's preset): refused the same way
    assert train_main([*common, "--out", str(run), "--steps", "2", "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"last.ckpt: {key}={on!r}" in err and EXPERIMENTS_TAG in err, err
    assert (run / "checkpoints" / "last.ckpt").stat().st_mtime_ns == before  # nothing written


def test_init_from_an_old_checkpoint_with_the_options_off_and_refused_with_one_on(runs, tmp_path, capsys):
    root, common = runs
    assert train_main([*common, "--out", str(tmp_path / "ft"), "--steps", "1", "--init-from", str(root / "old")]) == 0
    import shutil

    on = tmp_path / "on"
    shutil.copytree(root / "old", on)
    _resave(on, {"optim.zero_start_lr_scale": 10.0})
    capsys.readouterr()
    assert train_main([*common, "--out", str(tmp_path / "ft2"), "--steps", "1", "--init-from", str(on)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "optim.zero_start_lr_scale=10.0 is a retired experiment" in err, err
    assert EXPERIMENTS_TAG in err and not (tmp_path / "ft2" / "checkpoints").exists()


# ---------------------------------------------------------------------------------------------- evaluation


def test_viewseg_eval_evaluates_a_run_saved_with_the_options_off_and_refuses_one_with_an_option_on(
        runs, tiny_dataset_dir, tmp_path, capsys):
    from viewseg.eval.cli import main as eval_main

    root, _ = runs
    lead = ["--max-pairs", "1", "--device", "cpu", "--no-progress"]
    assert eval_main([str(root / "old"), str(tiny_dataset_dir), *lead, "--out", str(tmp_path / "off")]) == 0
    import shutil

    for key, on in (("data.hflip", True), ("optim.zero_start_lr_scale", 10.0)):
        run = tmp_path / key
        shutil.copytree(root / "old", run)
        _resave(run, {key: on})
        capsys.readouterr()
        assert eval_main([str(run), str(tiny_dataset_dir), *lead, "--out", str(tmp_path / "on")]) == 1
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith("viewseg-eval: ") and EXPERIMENTS_TAG in err, err
        assert f"last.ckpt: {key}={on!r} is a retired experiment" in err, err
        assert not (tmp_path / "on").exists()


def test_load_model_refuses_a_2d_network_trained_with_a_retired_option_on(tmp_path):
    """The baselines (viewseg-baselines) load the 2D network through eval.evaluate.load_model too."""
    from viewseg.eval.evaluate import load_model
    from viewseg.model.seg2d import Seg2DConfig, Seg2DNet

    cfg = Seg2DConfig(backbone="resnet18", num_classes=5, feature_dim=16)
    config = {"method": "seg2d", "model": dataclasses.asdict(cfg), "data": {"hflip": False},
              "optim": {"zero_start_lr_scale": 1.0}}
    path = save_checkpoint(tmp_path / "seg" / "last.ckpt", model_state=Seg2DNet(cfg).state_dict(),
                           optimizer_state=None, step=1, config=config, sampler_state={}, rng_states=[])
    _, run_cfg = load_model(path)
    assert run_cfg == {"method": "seg2d", "model": dataclasses.asdict(cfg), "data": {}, "optim": {}}
    config["optim"]["zero_start_lr_scale"] = 10.0
    path = save_checkpoint(path, model_state=Seg2DNet(cfg).state_dict(), optimizer_state=None, step=1,
                           config=config, sampler_state={}, rng_states=[])
    with pytest.raises(CheckpointError, match=rf"last\.ckpt: optim\.zero_start_lr_scale=10\.0 is a retired "
                                              rf"experiment.*{EXPERIMENTS_TAG}") as e:
        load_model(path)
    assert "\n" not in str(e.value)
