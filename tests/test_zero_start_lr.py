"""optim.zero_start_lr_scale: the layers that start at zero (ZERO_START) train at their own learning rate."""

from __future__ import annotations

import pytest
import torch

from viewseg.model.checkpoint import ZERO_START, is_zero_start, load_checkpoint
from viewseg.train.cli import main as train_main
from viewseg.train.config import OptimConfig, learning_rate
from viewseg.train.trainer import make_optimizer, set_learning_rate

CPU = torch.device("cpu")


def gated_toy() -> torch.nn.Module:
    """A gate named as ViewSeg's (``mlp.skip_gate``) beside an ordinary layer, both with gradients everywhere."""
    torch.manual_seed(0)
    return torch.nn.ModuleDict({"mlp": torch.nn.ModuleDict({"skip_gate": torch.nn.Linear(4, 1),
                                                            "lin_sem": torch.nn.Linear(4, 1)})})


def first_step_moves(model: torch.nn.Module, opt: torch.optim.Optimizer, o: OptimConfig) -> dict[str, float]:
    """The largest change of each parameter in one Adam step (Adam's first step moves every weight by its lr)."""
    before = {n: p.detach().clone() for n, p in model.named_parameters()}
    set_learning_rate(opt, o, 0)
    x = torch.randn(8, 4)
    (model["mlp"]["skip_gate"](x) * model["mlp"]["lin_sem"](x)).sum().backward()
    opt.step()
    return {n: (p.detach() - before[n]).abs().max().item() for n, p in model.named_parameters()}


def test_names_of_zero_started_layers():
    assert all(is_zero_start(f"implicit.mlp.{layer}.weight") for layer in ZERO_START)
    assert not is_zero_start("implicit.mlp.lin_sem.weight") and not is_zero_start("skip_gate")


@pytest.mark.parametrize("scale", [1.0, 10.0])
def test_zero_started_layers_step_at_lr_times_the_scale(scale):
    model = gated_toy()
    opt = make_optimizer(model, 1e-3, CPU, scale)
    assert len(opt.param_groups) == (1 if scale == 1.0 else 2)
    moved = first_step_moves(model, opt, OptimConfig(lr=1e-3))
    for name, m in moved.items():
        want = 1e-3 * (scale if is_zero_start(name) else 1.0)
        assert m == pytest.approx(want, rel=1e-3), (name, m)


def test_the_scale_follows_the_schedule():
    opt = make_optimizer(gated_toy(), 1e-3, CPU, 4.0)
    o = OptimConfig(lr=1e-3, warmup_steps=10, lr_schedule="cosine", steps=100)
    for step in (0, 5, 60):  # in the warm-up and on the cosine
        set_learning_rate(opt, o, step)
        lr = learning_rate(o, step)
        assert [g["lr"] for g in opt.param_groups] == pytest.approx([lr, 4.0 * lr])


def test_a_run_saves_and_resumes_its_groups_and_refuses_others(tiny_dataset_dir, tmp_path, capsys):
    out = tmp_path / "gated"
    common = ["--data", str(tiny_dataset_dir), "--out", str(out), "--preset", "cpu-tiny", "--no-progress",
              "--set", "cpu_threads=1", "--set", "optim.preview_every=0", "--set", "model.semantic_skip=true",
              "--set", "model.semantic_skip_pool=contrast"]
    assert train_main([*common, "--steps", "2", "--set", "optim.zero_start_lr_scale=10"]) == 0
    ckpt = load_checkpoint(out / "checkpoints" / "last.ckpt")
    groups = ckpt.optimizer["param_groups"]
    assert [g["lr_scale"] for g in groups] == [1.0, 10.0]
    assert groups[1]["lr"] == pytest.approx(10 * groups[0]["lr"])
    gate = sum(p.abs().sum().item() for n, p in ckpt.model.items() if is_zero_start(n))
    assert 0 < gate  # they left zero
    # resuming with another multiplier keeps the groups and uses the new one
    assert train_main([*common, "--steps", "3", "--resume", "--set", "optim.zero_start_lr_scale=20"]) == 0
    log = capsys.readouterr()
    assert "optim.zero_start_lr_scale 10.0 -> 20.0" in log.out + log.err
    groups = load_checkpoint(out / "checkpoints" / "last.ckpt").optimizer["param_groups"]
    assert groups[1]["lr_scale"] == 20.0 and groups[1]["lr"] == pytest.approx(20 * groups[0]["lr"])
    # one learning rate for all would be one group: refused, nothing written (--resume keeps the run's config.yaml,
    # so the multiplier must be set)
    before = (out / "checkpoints" / "last.ckpt").stat().st_mtime_ns
    assert train_main([*common, "--steps", "4", "--resume", "--set", "optim.zero_start_lr_scale=1"]) == 2
    err = capsys.readouterr().err
    assert "has 2 parameter group(s), this run 1 (optim.zero_start_lr_scale 20.0 -> 1.0)" in err, err
    assert (out / "checkpoints" / "last.ckpt").stat().st_mtime_ns == before
