"""benchmarks/quality.py end to end at smoke size: data from a seed, every training, every row, the findings."""

import importlib.util
import json
import os
import shutil
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import yaml


ROOT = Path(__file__).resolve().parents[1]


def load_quality():
    spec = importlib.util.spec_from_file_location("quality_bench", ROOT / "benchmarks" / "quality.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_quality_benchmark_smoke(quality_smoke_dir, tmp_path, capsys):
    """The smoke benchmark (conftest.QUALITY_SMOKE_ARGS, made once), then three reruns on a copy of its folder: the
    copy's rows are reused (the keys name checkpoints inside the folder by their relative paths)."""
    quality = load_quality()
    out = tmp_path / "q"
    shutil.copytree(quality_smoke_dir, out)
    doc = json.loads((out / "results.json").read_text())
    # --device reaches every trainer and every evaluation row
    assert doc["settings"]["device"] == "cpu"
    for run in ("seg2d", "pretrain", "finetune", "finetune-noise10"):
        assert "\ndevice: cpu\n" in (out / "runs" / run / "config.yaml").read_text(), run
    assert json.loads((out / "eval" / "cloudseg.json").read_text())["key"]["device"] == "cpu"
    # every stage's time, in order, and their sum as the benchmark's time
    times = json.loads((out / "timings.json").read_text())
    stages = ["rooms", "rendering", "2D network", "pre-training", "fine-tuning finetune",
              "fine-tuning finetune-noise10"]
    assert list(times)[:6] == stages and "figures" in times and "evaluation oracle" in times
    assert len([k for k in times if k.startswith("evaluation ")]) == 15 and min(times.values()) > 0
    assert abs(doc["settings"]["total_time_min"] - sum(times.values()) / 60) < 1e-9
    assert "| evaluations (15 rows) |" in (out / "results.md").read_text()
    # seed 3 cycles the room types from kitchen: rooms 0-2 are the target domain's (test rooms first), room 3 a
    # bedroom; room 2 is generated but not rendered (unused)
    settings = doc["settings"]
    assert settings["seed"] == 3 and settings["test_rooms"] == ["synth_000"]
    assert settings["finetune_rooms"] == ["synth_001"] and settings["pretrain_rooms"] == ["synth_003"]
    assert (out / "scenes" / "synth_002").is_dir() and not (out / "dataset" / "synth_002").exists()
    rows = doc["rows"]
    for name in ("pretrained", "pretrained@10", "finetuned", "finetuned-1view", "cloudseg", "oracle", "noise10@10",
                 "finetuned@10"):
        assert rows[name]["num_pairs"] == 3, name
    # the paper's findings; noise- vs clean-trained at 10 deg is reported the same way, not as a finding
    assert [f["finding"] for f in doc["findings"]] == ["finetune", "noise-paper", "cloudseg", "views"]
    assert all("paper_direction" in f for f in doc["findings"])
    (reported,) = doc["comparisons"]
    assert (reported["finding"], reported["a"], reported["b"]) == ("noise", "noise10@10", "finetuned@10")
    assert "paper_direction" not in reported
    for f in [*doc["findings"], reported]:
        m = f["miou"]
        assert m["low"] <= m["difference"] <= m["high"] or m["low"] == m["high"]
        assert m["num_pairs"] == 3 and m["num_resamples"] == 50
    text = (out / "results.md").read_text()
    assert "4 source views vs 1" in text and "min wall time" in text and "paper's noisy-camera table" in text
    assert "| reported: noise-trained vs clean-trained, at 10 deg noise | noise10@10 | finetuned@10 |" in text
    assert "| no claim |" in text
    # no cpu-tiny-finetune preset: the fine-tunings use --preset's
    assert "ViewSeg 2 pre-training (cpu-tiny) + 2 fine-tuning steps (cpu-tiny)" in text
    assert settings["finetune_preset"] == "cpu-tiny" and settings["runs"]["finetune"] == "runs/finetune"
    noise_paper = doc["findings"][1]
    assert (noise_paper["a"], noise_paper["b"]) == ("noise10@10", "pretrained@10")
    assert (out / "robustness.png").stat().st_size > 1000
    assert list((out / "figures").glob("*.png"))
    # rerun with two of the ablations: the benchmark's rows are reused (same findings), except those of a checkpoint
    # file that changed since (here: touched), the ablation rows added
    ckpt = out / "runs" / "pretrain" / "checkpoints" / "last.ckpt"
    os.utime(ckpt, ns=(ckpt.stat().st_atime_ns, ckpt.stat().st_mtime_ns + 10**9))
    capsys.readouterr()
    quality.ABLATIONS = (quality.ABLATIONS[0], ("relu density", ["model.density_activation=relu"], True))
    assert quality.main(["--seed", "3", "--out", str(out), "--budget", "smoke", "--preset", "cpu-tiny",
                         "--resamples", "50", "--ablations", "--ablation-steps", "3"]) == 0
    again_doc = json.loads((out / "results.json").read_text())
    assert (again_doc["findings"], again_doc["comparisons"]) == (doc["findings"], doc["comparisons"])
    again = capsys.readouterr().out
    times2 = json.loads((out / "timings.json").read_text())  # the rerun's time is added to what it redid
    assert times2["pre-training"] > times["pre-training"] and times2["evaluation pretrained"] > times[
        "evaluation pretrained"]
    assert times2["evaluation finetuned"] == times["evaluation finetuned"]  # reused, not redone
    assert "ablation ablation3-relu-density" in times2 and "evaluation ablation3-preset" in times2
    assert "pretrained: the saved evaluation is of another checkpoint" in again
    assert "pretrained@10: the saved evaluation is of another" in again and "finetuned: the saved" not in again
    abl = (out / "ablations.md").read_text()
    assert "| preset |" in abl and "| relu density |" in abl
    assert "relu" in (out / "runs" / "ablation3-relu-density" / "config.yaml").read_text()
    assert "3 steps each" in abl and "steps: 3\n" in (out / "runs" / "ablation3-preset" / "config.yaml").read_text()
    # another fine-tuning length in the same folder: its own runs, rows and outputs beside the default ones, which
    # stay; the pre-trained model's and the baselines' rows are reused
    before = {f: (out / f).read_bytes() for f in ("results.md", "results.json", "eval/finetuned.json",
                                                  "eval/noise10@10.npz")}
    capsys.readouterr()
    assert quality.main(["--seed", "3", "--out", str(out), "--budget", "smoke", "--preset", "cpu-tiny",
                         "--resamples", "50", "--finetune-steps", "3"]) == 0
    assert {f: (out / f).read_bytes() for f in before} == before
    longer = json.loads((out / "results-p2-f3.json").read_text())
    assert longer["settings"]["runs"]["finetune-noise10"] == "runs/finetune-noise10-p2-f3"
    assert "steps: 3\n" in (out / "runs" / "finetune-p2-f3" / "config.yaml").read_text()
    assert "2 pre-training (cpu-tiny) + 3 fine-tuning steps (cpu-tiny)" in (out / "results-p2-f3.md").read_text()
    assert longer["rows"]["pretrained"] == json.loads((out / "results.json").read_text())["rows"]["pretrained"]
    saved = json.loads((out / "eval" / "finetuned-p2-f3.json").read_text())
    assert saved.pop("key")["checkpoint"] == "runs/finetune-p2-f3/checkpoints/last.ckpt"  # relative: the folder moves
    saved.pop("stuff_ids")
    assert longer["rows"]["finetuned"] == saved
    times3 = json.loads((out / "timings.json").read_text())
    assert "fine-tuning finetune-noise10-p2-f3" in times3 and "evaluation noise10@7.5-p2-f3" in times3
    assert times3["evaluation pretrained"] == times2["evaluation pretrained"]  # reused
    assert times3["evaluation cloudseg"] == times2["evaluation cloudseg"]
    assert (out / "robustness-p2-f3.png").stat().st_size > 1000 and list((out / "figures-p2-f3").glob("*.png"))
    # a second training seed: both fine-tunings again with optim.seed 1 from the same pre-trained run, 4 more rows;
    # seed 0's runs and rows are reused, and the findings compare the runs' means with intervals over the runs
    assert quality.main(["--seed", "3", "--out", str(out), "--budget", "smoke", "--preset", "cpu-tiny",
                         "--resamples", "50", "--train-seeds", "2"]) == 0
    two = json.loads((out / "results.json").read_text())
    assert two["settings"]["train_seeds"] == 2
    assert two["settings"]["runs"]["finetune-noise10-seed1"] == "runs/finetune-noise10-seed1"
    for run, noise in (("finetune-seed1", 0), ("finetune-noise10-seed1", 10)):
        cfg = yaml.safe_load((out / "runs" / run / "config.yaml").read_text())
        assert cfg["optim"]["seed"] == 1 and cfg["data"]["camera_noise_deg"] == noise, run
        assert cfg["optim"]["steps"] == 2, run
    assert yaml.safe_load((out / "runs" / "finetune" / "config.yaml").read_text())["optim"]["seed"] == 0
    times4 = json.loads((out / "timings.json").read_text())
    assert times4["evaluation finetuned"] == times3["evaluation finetuned"]  # reused
    assert "fine-tuning finetune-noise10-seed1" in times4
    assert {k for k in times4 if k.endswith("-seed1") and k.startswith("evaluation ")} == {
        "evaluation finetuned-seed1", "evaluation finetuned-1view-seed1", "evaluation finetuned@10-seed1",
        "evaluation noise10@10-seed1"}
    rows2 = two["rows"]
    assert rows2["finetuned"] == doc["rows"]["finetuned"] and rows2["finetuned-1view-seed1"]["num_pairs"] == 3
    by = {f["finding"]: f for f in two["findings"]}
    mean = (rows2["finetuned"]["semantic"]["miou"] + rows2["finetuned-seed1"]["semantic"]["miou"]) / 2
    assert by["finetune"]["miou"]["a"] == pytest.approx(mean)
    assert by["finetune"]["miou"]["b"] == pytest.approx(rows2["pretrained"]["semantic"]["miou"])
    assert [(by[k]["miou"]["runs_a"], by[k]["miou"]["runs_b"]) for k in by] == [(2, 1), (2, 1), (2, 1), (2, 2)]
    assert [(c["miou"]["runs_a"], c["miou"]["runs_b"]) for c in two["comparisons"]] == [(2, 2)]
    text2 = (out / "results.md").read_text()
    assert "## Training runs (2 fine-tunings of each kind" in text2 and "| max - min |" in text2
    assert "mean of its 2 training runs" in text2 and "(mean of 2 runs) / oracle" in text2


def test_time_by_stage_and_timed(tmp_path):
    quality = load_quality()
    times = {"rooms": 60.0, "evaluation a": 30.0, "training": 120.0, "evaluation b": 90.0}
    assert quality.time_by_stage(times) == ["| stage | min |", "|---|---|", "| rooms | 1.0 |",
                                            "| evaluations (2 rows) | 2.0 |", "| training | 2.0 |",
                                            "| total | 5.0 |"]
    # a failing stage's time is kept too, and a second run of a stage adds to it
    with pytest.raises(RuntimeError):
        with quality.timed(tmp_path, "x"):
            raise RuntimeError("stop")
    first = json.loads((tmp_path / "timings.json").read_text())["x"]
    with quality.timed(tmp_path, "x"):
        pass
    with quality.timed(tmp_path, "y"):
        pass
    saved = json.loads((tmp_path / "timings.json").read_text())
    assert list(saved) == ["x", "y"] and saved["x"] > first > 0


def test_quality_rejects_unknown_device(capsys):
    quality = load_quality()
    with pytest.raises(SystemExit) as e:
        quality.main(["--device", "tpu", "--budget", "smoke"])
    assert e.value.code == 2 and "--device must be auto, cpu, cuda or cuda:N, got 'tpu'" in capsys.readouterr().err


def test_quality_ablations_only(tmp_path, monkeypatch):
    quality = load_quality()
    monkeypatch.setattr(quality, "ABLATIONS", (quality.ABLATIONS[0],
                                               ("constant lr", ["optim.lr_schedule=constant"], True)))
    out = tmp_path / "a"
    assert quality.main(["--seed", "3", "--out", str(out), "--budget", "smoke", "--preset", "cpu-tiny",
                         "--resamples", "20", "--ablations-only"]) == 0
    assert not (out / "results.json").exists() and not (out / "runs" / "pretrain").exists()
    abl = (out / "ablations.md").read_text()
    assert "| constant lr |" in abl and "data, 2D network and ablations" in abl
    assert "constant" in (out / "runs" / "ablation2-constant-lr" / "config.yaml").read_text()


def test_every_ablation_changes_the_preset():
    from viewseg.core.config import apply_overrides
    from viewseg.train.config import preset

    quality = load_quality()
    base = preset("cpu-quality")
    for name, sets, init in quality.ABLATIONS:
        cfg = apply_overrides(preset("cpu-quality"), sets)  # a key or value that is off raises ConfigError
        assert (cfg != base) == bool(sets), name
        assert init or name == "no encoder init", name


def test_step_overrides_train_runs_of_their_own(tmp_path, monkeypatch, capsys):
    quality = load_quality()
    full = quality.BUDGETS["full"]
    default = {"seg2d": "seg2d", "pretrain": "pretrain", "finetune": "finetune", "finetune-noise10": "finetune-noise10"}
    assert quality.run_names(full, full) == default
    shorter_ft = replace(full, finetune_steps=300)
    assert quality.run_names(shorter_ft, full) == {**default, "finetune": "finetune-p300-f300",
                                                   "finetune-noise10": "finetune-noise10-p300-f300"}
    shorter = replace(full, pretrain_steps=400)
    assert quality.run_names(shorter, full) == {**default, "pretrain": "pretrain-p400", "finetune": "finetune-p400",
                                                "finetune-noise10": "finetune-noise10-p400"}
    # the trainers get the counts and the folders; the fine-tunings start from the pre-training of these counts
    calls = []
    monkeypatch.setattr(quality, "_run", lambda cmd, log, out, stage: calls.append(cmd))
    monkeypatch.setattr(quality, "_rooms", lambda out, b: (["p"], ["f"], ["t"]))
    both = replace(full, pretrain_steps=400, finetune_steps=300)
    paths = quality.train_all(tmp_path, both, "cpu-quality", print, "cpu", quality.run_names(both, full))
    runs = tmp_path / "runs"
    assert paths["finetune-noise10"] == runs / "finetune-noise10-p400-f300"
    opt = [dict(zip(c[1::], c[2::])) for c in calls]  # option -> the word after it
    assert calls[0][0].endswith("viewseg-train-2d") and opt[0]["--steps"] == "1500"
    assert opt[1]["--out"] == str(runs / "pretrain-p400") and opt[1]["--steps"] == "400"
    assert opt[1]["--preset"] == "cpu-quality"  # pre-training without the depth loss, fine-tuning with it
    for o, name, noise in ((opt[2], "finetune-p400-f300", "0"), (opt[3], "finetune-noise10-p400-f300", "10")):
        assert o["--out"] == str(runs / name) and o["--steps"] == "300" and o["--camera-noise-deg"] == noise
        assert o["--init-from"] == str(runs / "pretrain-p400") and o["--preset"] == "cpu-quality-finetune"
    for bad in (["--finetune-steps", "0"], ["--pretrain-steps", "-3"]):
        with pytest.raises(SystemExit) as e:
            quality.main([*bad, "--budget", "smoke"])
        assert e.value.code == 2 and f"{bad[0]} must be >= 1, got {bad[1]}" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        quality.main(["--finetune-preset", "nope", "--budget", "smoke"])
    assert e.value.code == 2 and "unknown preset 'nope'" in capsys.readouterr().err
