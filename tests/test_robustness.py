"""viewseg-robustness: every model at every noise level, the same draws for every model, tables and a plot."""

import csv
import json
import os
from pathlib import Path

import pytest
from PIL import Image

from viewseg.eval.robustness import parse_levels, parse_models
from viewseg.eval.robustness_cli import main as robustness_main


def test_parse_levels_and_models():
    assert parse_levels("5, 0,2.5,5") == [0.0, 2.5, 5.0]
    with pytest.raises(ValueError, match="'x' is not a number"):
        parse_levels("0,x")
    for bad in ("-1", "180.5", "nan"):  # the range of CameraNoise.problem
        with pytest.raises(ValueError, match=r"noise level must be a number of degrees in \[0, 180\], got"):
            parse_levels(bad)
    assert parse_models(["runs/ft", "noisy=runs/ft2", "a/checkpoints/last.ckpt"]) == {
        "ft": "runs/ft", "noisy": "runs/ft2", "a": "a/checkpoints/last.ckpt"}
    with pytest.raises(ValueError, match="twice"):
        parse_models(["x/ft", "y/ft"])


def test_study_writes_tables_plot_and_reuses_results(tiny_run, tiny_dataset_dir, tmp_path, capsys):
    out = tmp_path / "study"
    args = [f"a={tiny_run}", f"b={tiny_run}", "--dataset", str(tiny_dataset_dir), "--noise", "0,10",
            "--max-pairs", "2", "--out", str(out), "--no-progress", "--device", "cpu"]
    assert robustness_main(args) == 0
    rows = list(csv.DictReader((out / "robustness.csv").open()))
    assert [(r["model"], float(r["noise_deg"])) for r in rows] == [("a", 0.0), ("a", 10.0), ("b", 0.0), ("b", 10.0)]
    assert all(int(r["num_pairs"]) == 2 and 0 <= float(r["miou"]) <= 100 for r in rows)
    by = {(r["model"], float(r["noise_deg"])): r for r in rows}
    assert by[("a", 10.0)] == {**by[("b", 10.0)], "model": "a"}  # one checkpoint twice: the same noise draws
    assert by[("a", 10.0)]["depth_l1"] != by[("a", 0.0)]["depth_l1"]  # noise reached the model
    md = (out / "robustness.md").read_text()
    assert "| a |" in md and "10 deg" in md and "swap" in md
    doc = json.loads((out / "robustness.json").read_text())
    assert doc["levels"] == [0.0, 10.0] and len(doc["rows"]) == 4
    with Image.open(out / "robustness.png") as im:
        assert im.size[0] > 500 and im.size[1] > 200
    level = out / "runs" / "a" / "noise10" / "metrics.json"
    assert json.loads(level.read_text())["camera_noise_deg"] == 10.0
    capsys.readouterr()
    assert robustness_main(args) == 0  # again: every evaluation reused
    assert capsys.readouterr().out.count("reusing") == 4
    assert robustness_main([*args, "--max-pairs", "1"]) == 0  # other settings: evaluated again
    assert "reusing" not in capsys.readouterr().out
    ckpt = next(Path(tiny_run).glob("checkpoints/last.ckpt"))
    os.utime(ckpt, ns=(ckpt.stat().st_atime_ns, ckpt.stat().st_mtime_ns + 1))  # as if trained again
    assert robustness_main([*args, "--max-pairs", "1"]) == 0
    assert "reusing" not in capsys.readouterr().out


def test_bad_inputs_are_clear_errors(tiny_dataset_dir, tmp_path, capsys):
    assert robustness_main([str(tmp_path / "nope"), "--dataset", str(tiny_dataset_dir)]) == 1
    assert "no checkpoint" in capsys.readouterr().err
    assert robustness_main(["x", "--dataset", str(tiny_dataset_dir), "--noise", "0,ten"]) == 2
    assert "not a number" in capsys.readouterr().err
