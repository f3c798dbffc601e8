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

    clean, noisy_a, noisy_b = run("c"), run("a", "--camera-noise-deg", "10"), run("b", "--set", "camera_noise_deg=10")
    assert noisy_a["camera_noise_deg"] == noisy_b["camera_noise_deg"] == 10.0
    assert noisy_a["depth"] == noisy_b["depth"]  # same seed, same pair -> same noise (--set: the same option)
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


@pytest.mark.parametrize("command", ["eval", "baselines", "robustness", "figures", "video", "pointcloud"])
def test_every_evaluation_command_has_set_over_its_options(command, tmp_path, capsys):
    """--set reaches the command's own fields only (after the options, so it wins), --help-config lists them, and a
    value out of range is one line naming the option, or the --set key that set it (before any file is read)."""
    from viewseg.eval import baselines_cli, cli, robustness_cli, visualize_cli

    main, lead = {"eval": (cli.main, ["ckpt", "data"]), "baselines": (baselines_cli.main, ["seg2d", "data"]),
                  "robustness": (robustness_cli.main, ["ckpt", "--dataset", "data"]),
                  "figures": (visualize_cli.figures_main, ["preds", "data", "--out", str(tmp_path / "f")]),
                  "video": (visualize_cli.video_main, ["ckpt", "data", "--scene", "s", "--out", "v.gif"]),
                  "pointcloud": (visualize_cli.pointcloud_main, ["ckpt", "data", "--scene", "s", "--out", "p.ply"])
                  }[command]
    with pytest.raises(SystemExit) as e:
        main(["--help-config"])
    listed = capsys.readouterr().out
    assert e.value.code == 0 and "no_progress = False" in listed and "dataset =" not in listed
    assert ("method = None" in listed) == (command == "eval")
    capsys.readouterr()
    assert main([*lead, "--set", "bogus=1"]) == 2
    assert f"viewseg-{command}: --set: unknown config key 'bogus'; valid keys: " in capsys.readouterr().err
    if command != "figures":  # its only numeric options: --max and --scale
        key = "width" if command in ("video", "pointcloud") else "max_pairs"
        assert main([*lead, "--" + key.replace("_", "-"), "16", "--set", f"{key}=0"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"viewseg-{command}: --set {key} must be an integer >= 1, got 0"], err
    else:
        assert main([*lead, "--scale", "0"]) == 2
        assert capsys.readouterr().err.strip() == "viewseg-figures: --scale must be an integer >= 1, got 0"
    if command in ("eval", "baselines", "video"):
        assert main([*lead, "--camera-noise-deg", "181"]) == 2
        assert capsys.readouterr().err.strip() == (f"viewseg-{command}: --camera-noise-deg must be a number of "
                                                   "degrees in [0, 180], got 181.0")
