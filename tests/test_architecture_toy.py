"""The toy method of ARCHITECTURE.md, exactly as printed there: registered, trained 2 steps, evaluated."""

import re
import types
from pathlib import Path

import numpy as np
import torch

from viewseg.model.checkpoint import load_checkpoint
from viewseg.model.registry import METHODS, load_method, register_method


def toy_code() -> str:
    text = (Path(__file__).resolve().parents[1] / "ARCHITECTURE.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    return code


def toy_module():
    mod = types.ModuleType("toy_constant_method")
    exec(compile(toy_code(), "ARCHITECTURE.md", "exec"), mod.__dict__)
    return mod


def test_toy_method_trains_and_evaluates(tiny_dataset_dir, tmp_path):
    from viewseg.eval.evaluate import eval_dataset, evaluate
    from viewseg.train.config import DataConfig, OptimConfig, run_config_class
    from viewseg.train.trainer import train

    toy = toy_module()
    assert len([ln for ln in toy_code().splitlines() if ln.strip()]) <= 24  # imports included
    register_method("constant", toy.Constant)
    try:
        cfg = run_config_class("constant")(
            method="constant", model=toy.ConstantConfig(41), data=DataConfig(root=str(tiny_dataset_dir), width=64,
                                                                             height=48),
            optim=OptimConfig(steps=2, batch_size=2, lr=0.1, log_every=1, checkpoint_every=1, preview_every=0),
            out_dir=str(tmp_path / "run"), cpu_threads=1)
        result = train(cfg, progress=False, log=lambda m: None)
        assert result.step == 2 and [r["step"] for r in result.history] == [1, 2]
        assert result.history[1]["loss"] < result.history[0]["loss"]
        ckpt = load_checkpoint(tmp_path / "run")
        assert ckpt.config["method"] == "constant" and ckpt.step == 2
        model, run_cfg = load_method(tmp_path / "run")
        assert isinstance(model, toy.Constant) and torch.equal(model.depth, result.model.depth.cpu())
        ds = eval_dataset(tiny_dataset_dir, run_cfg, max_pairs=2)
        res = evaluate(model, ds, progress=False)
        assert res.num_pairs == 2 and np.isfinite(res.depth.l1)
        # the per-pair counts (for the bootstrap) add up to the pooled metrics
        assert len(res.per_pair) == 2
        pooled = res.per_pair[0].semantic + res.per_pair[1].semantic
        depth = res.per_pair[0].depth + res.per_pair[1].depth
        assert pooled.num_pixels == res.semantic.num_pixels > 0
        assert depth.compute().l1 == res.depth.l1
    finally:
        METHODS.pop("constant")


def test_the_method_interface_defaults_and_viewseg_overrides():
    """What the trainer and the evaluation ask of a method beyond its four musts (ARCHITECTURE.md's table)."""
    from viewseg.model.config import ModelConfig
    from viewseg.model.inference import EXACT, InferenceConfig
    from viewseg.model.method import INFERENCE_MODES
    from viewseg.model.viewseg import ViewSeg

    toy = toy_module().Constant(toy_module().ConstantConfig(3))
    assert toy.compile_for_training() is False and toy.ddp_find_unused_parameters is False
    toy.set_inference("exact")  # one way to predict: ignored
    (group,) = toy.parameter_groups()  # one group of every parameter, in parameters() order
    assert set(group) == {"params"} and [id(p) for p in group["params"]] == [id(p) for p in toy.parameters()]
    small = dict(backbone="resnet18", encoder_weights=None, n_coarse=4, n_fine=0, hidden=16, feature_dim=16)
    model = ViewSeg(ModelConfig(**small))
    assert model.ddp_find_unused_parameters is False
    assert ViewSeg(ModelConfig(**small, released_quirk=True)).ddp_find_unused_parameters is True
    modes = {}
    for mode in INFERENCE_MODES:
        model.set_inference(mode)
        modes[mode] = model.inference
    assert modes == {"fast": InferenceConfig(), "compiled": InferenceConfig(compile=True), "exact": EXACT}
