"""benchmarks/view_weights.py: the learned pool's weights of the source views, exact and with view 0 perturbed."""

from __future__ import annotations

import re

import pytest
import torch

from viewseg.train.cli import main as train_main
from conftest import import_benchmark


@pytest.fixture
def vw(monkeypatch):
    return import_benchmark(monkeypatch, "view_weights")


@pytest.fixture(scope="module")
def gated_run(tiny_dataset_dir, tmp_path_factory):
    """cpu-tiny with the contrast pool, three steps at 100 x the rate for the gates, so that they leave
    zero (the skip's classifier starts at zero too: the gates get a gradient from the second step)."""
    out = tmp_path_factory.mktemp("vw") / "gated"
    assert train_main(["--data", str(tiny_dataset_dir), "--out", str(out), "--preset", "cpu-tiny", "--no-progress",
                       "--steps", "3", "--set", "cpu_threads=1", "--set", "optim.preview_every=0",
                       "--set", "model.semantic_skip=true", "--set", "model.semantic_skip_pool=contrast",
                       "--set", "optim.zero_start_lr_scale=100"]) == 0
    return out


def _sample(run, data):
    from viewseg.eval.evaluate import eval_dataset, load_model

    model, cfg = load_model(run, "cpu", inference="exact")
    ds = eval_dataset(data, cfg, None, None, (16, 12), 2)
    return model, ds, ds.sample(0, epoch=0, include_full_target=True)


def test_zero_gates_weigh_the_views_equally_and_trained_ones_do_not(vw, gated_run, tiny_dataset_dir):
    model, ds, s = _sample(gated_run, tiny_dataset_dir)
    [trained] = vw.pool_weights(model, s, [s.src_c2w], ds.height, ds.width, chunk=50)
    views = s.src_c2w.shape[0]
    assert 0 < trained.share0 < 1 and trained.spread > 1e-4
    assert "view_weights" not in model.mlp(fine=True).__dict__  # the recorder is gone after the pair
    moved = s.src_c2w.clone()
    moved[0, :3, 3] += 0.2
    both = vw.pool_weights(model, s, [s.src_c2w, moved], ds.height, ds.width, chunk=50)  # sources encoded once
    assert both == [trained, vw.pool_weights(model, s, [moved], ds.height, ds.width, chunk=50)[0]]
    assert both[1] != trained
    with torch.no_grad():
        for mlp in (model.mlp_coarse, model.mlp_fine):
            for layer in (mlp.skip_gate, mlp.skip_contrast):
                layer.weight.zero_(), layer.bias.zero_()
    [equal] = vw.pool_weights(model, s, [s.src_c2w], ds.height, ds.width, chunk=50)
    assert equal.share0 == pytest.approx(1 / views, abs=1e-6) and equal.spread == pytest.approx(0, abs=1e-6)


def test_the_table_compares_exact_and_perturbed_view_0(vw, gated_run, tiny_dataset_dir, capsys):
    assert vw.main([str(tiny_dataset_dir), "--runs", str(gated_run), "--pairs", "3", "--size", "16x12"]) == 0
    row = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| gated |")]
    assert len(row) == 1, row
    cells = row[0].strip("|").split("|")
    assert cells[1].strip() == "6"  # the first 3 pairs of each of the 2 scenes
    exact, perturbed, diff = (float(re.match(r"\s*(-?[\d.]+)", c).group(1)) for c in cells[2:5])
    assert diff == pytest.approx(perturbed - exact, abs=2e-3) and perturbed != exact


def test_a_model_without_gates_is_refused(vw, tiny_run, tiny_dataset_dir):
    model, ds, s = _sample(tiny_run, tiny_dataset_dir)
    with pytest.raises(SystemExit, match="no learned view gates"):
        vw.pool_weights(model, s, [s.src_c2w], ds.height, ds.width)
