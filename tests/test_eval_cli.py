"""viewseg-eval on a checkpoint trained for 2 steps: reports, saved predictions, camera noise."""

import json

import numpy as np
import pytest

from viewseg.eval.cli import main as eval_main
from viewseg.data import images


def test_eval_writes_reports_and_predictions(tiny_run, tiny_dataset_dir, tmp_path, capsys):
    args = [str(tiny_run), str(tiny_dataset_dir), "--max-pairs", "2", "--out", str(tmp_path / "rep"),
            "--save-predictions", str(tmp_path / "pred"), "--no-progress", "--device", "cpu"]
    assert eval_main(args) == 0
    printed = capsys.readouterr().out
    assert "mIoU" in printed and "pACC" in printed
    rep = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert rep["num_pairs"] == 2 and rep["camera_noise_deg"] == 0.0
    assert 0.0 <= rep["semantic"]["miou"] <= 100.0 and rep["depth"]["l1"] >= 0.0
    md = (tmp_path / "rep" / "metrics.md").read_text()
    assert "swap" in md and "| class | IoU |" in md
    preds = json.loads((tmp_path / "pred" / "predictions.json").read_text())
    assert len(preds["predictions"]) == 2 and preds["depth_scale"] == 0.001
    p = preds["predictions"][0]
    assert len(p["sources"]) == 4
    sem = images.read_label8(tmp_path / "pred" / p["semantic"], (preds["height"], preds["width"]))
    assert sem.max() < 41  # nyu40: 41 logits, ids 0..40, never the ignore value
    depth = images.read_depth(tmp_path / "pred" / p["depth"])
    assert np.isfinite(depth).all() and (depth >= 0).all()


def test_camera_noise_changes_predictions_reproducibly(tiny_run, tiny_dataset_dir, tmp_path):
    def run(name, *extra):
        assert eval_main([str(tiny_run), str(tiny_dataset_dir), "--max-pairs", "1", "--out", str(tmp_path / name),
                          "--no-progress", "--device", "cpu", *extra]) == 0
        return json.loads((tmp_path / name / "metrics.json").read_text())

    clean, noisy_a, noisy_b = run("c"), run("a", "--camera-noise-deg", "10"), run("b", "--camera-noise-deg", "10")
    assert noisy_a["camera_noise_deg"] == 10.0
    assert noisy_a["depth"] == noisy_b["depth"]  # same seed, same pair -> same noise
    assert noisy_a["depth"]["l1"] != clean["depth"]["l1"]


def test_bad_checkpoint_is_a_clear_error(tmp_path, tiny_dataset_dir, capsys):
    assert eval_main([str(tmp_path / "nope"), str(tiny_dataset_dir)]) == 1
    assert "no checkpoint" in capsys.readouterr().err


def test_missing_dataset_is_a_clear_error(tiny_run, tmp_path, capsys):
    assert eval_main([str(tiny_run), str(tmp_path / "no_dataset"), "--device", "cpu"]) == 1
    assert "dataset folder not found" in capsys.readouterr().err


def test_inference_mode_and_method_options(tiny_run, tiny_dataset_dir, tmp_path, capsys):
    """--inference exact renders every sample in float32 (recorded in the report); --method names a registered
    method, an unknown one is a clear error."""
    def run(name, *extra):
        return eval_main([str(tiny_run), str(tiny_dataset_dir), "--max-pairs", "1", "--out", str(tmp_path / name),
                          "--no-progress", "--device", "cpu", *extra])

    assert run("exact", "--inference", "exact") == 0 and run("fast") == 0
    exact = json.loads((tmp_path / "exact" / "metrics.json").read_text())
    fast = json.loads((tmp_path / "fast" / "metrics.json").read_text())
    assert (exact["inference"], fast["inference"], exact["method"]) == ("exact", "fast", "viewseg")
    assert abs(exact["depth"]["l1"] - fast["depth"]["l1"]) < 0.5  # a 2-step model: close, not equal
    assert run("other", "--method", "viewseg") == 0
    assert run("bad", "--method", "no-such-method") == 2
    assert "unknown method 'no-such-method'" in capsys.readouterr().err
