"""benchmarks/finetune_variants.py at smoke size: the preset's and a variant's fine-tunings, rows and differences."""

import json
import shlex
import shutil
from pathlib import Path

import pytest
import yaml

from conftest import import_benchmark


@pytest.fixture
def variants(monkeypatch):
    return import_benchmark(monkeypatch, "finetune_variants", ("quality",))


def _cfg(run: Path) -> dict:
    return yaml.safe_load((run / "config.yaml").read_text())


def _variants_in_copy(variants, smoke: Path, tmp_path: Path, *extra: str) -> Path:
    """Run the command with the smoke benchmark's arguments and ``extra`` in a copy of its folder (its data, runs and
    rows reused); returns the copy."""
    from conftest import QUALITY_SMOKE_ARGS

    out = tmp_path / "q"
    shutil.copytree(smoke, out)
    assert variants.main([*QUALITY_SMOKE_ARGS, "--out", str(out), *extra]) == 0
    return out


def test_variants_smoke(variants, quality_smoke_dir, tmp_path):
    """Two training seeds of the preset and a variant in one invocation (each fine-tuning a subprocess), in a copy
    of the smoke benchmark's folder (its data, runs and rows reused) whose preset row ``finetuned`` was deleted, as
    if the variants had run first: they must evaluate it again and save its predictions for the figures."""
    from conftest import QUALITY_SMOKE_ARGS
    from viewseg.eval.bootstrap import load_pairs, run_bootstrap

    out = tmp_path / "q"
    shutil.copytree(quality_smoke_dir, out)
    for gone in (out / "eval" / "finetuned.npz", out / "eval" / "finetuned.json"):
        gone.unlink()
    shutil.rmtree(out / "predictions" / "finetuned")
    argv = [*QUALITY_SMOKE_ARGS, "--out", str(out), "--variant", "View spread!", "model.view_spread=true",
            "--train-seeds", "2"]
    assert variants.main(argv) == 0
    runs = out / "runs"
    for k, suffix in ((0, ""), (1, "-seed1")):  # the preset's seed-1 runs carry the benchmark's names
        for run, spread, noise in (("finetune", False, 0.0), ("finetune-noise10", False, 10.0),
                                   ("variant-view-spread", True, 0.0), ("variant-view-spread-noise10", True, 10.0)):
            cfg = _cfg(runs / f"{run}{suffix}")
            assert cfg["model"]["view_spread"] is spread and cfg["data"]["camera_noise_deg"] == noise, run
            assert cfg["optim"]["steps"] == 2 and cfg["preset"] == "cpu-tiny" and cfg["optim"]["seed"] == k, run
    assert any((out / "predictions" / "finetuned").iterdir())  # as the benchmark saves them, for its figures
    assert not (out / "predictions" / "variant-view-spread").exists()
    doc = json.loads((out / "variants.json").read_text())
    preset_entry, spread_entry = doc["recipes"]
    assert preset_entry["recipe"] == "preset" and preset_entry["clean_vs_preset"] is None
    assert spread_entry["sets"] == ["model.view_spread=true"]
    assert list(spread_entry["rows"]) == ["variant-view-spread", "variant-view-spread@10",
                                          "variant-view-spread-noise10@10"]

    def pairs(row):
        meta = json.loads((out / "eval" / f"{row}.json").read_text())
        assert meta["key"]["noise_deg"] == (10.0 if "@10" in row else 0.0)
        return meta["stuff_ids"], load_pairs(out / "eval" / f"{row}.npz", stuff_ids=meta["stuff_ids"])

    def both(row):  # the row's pairs of training seeds 0 and 1 (the benchmark's row names)
        return [pairs(row)[1], pairs(f"{row}-seed1")[1]]

    stuff = pairs("finetuned")[0]
    want = run_bootstrap(both("variant-view-spread-noise10@10"), both("variant-view-spread@10"),
                         lambda s, d: s.compute(stuff).miou, "mIoU", 50, seed=3)
    assert spread_entry["noise_vs_clean"]["miou"] == want.to_dict() and want.runs_a == want.runs_b == 2
    want = run_bootstrap(both("variant-view-spread"), both("finetuned"), lambda s, d: d.compute().l1, "L1", 50,
                         seed=3)
    assert spread_entry["clean_vs_preset"]["l1"]["difference"] == want.estimate
    row = spread_entry["rows"]["variant-view-spread-noise10@10"]
    assert row["runs_miou"] == [meta_miou(out, "variant-view-spread-noise10@10"),
                                meta_miou(out, "variant-view-spread-noise10@10-seed1")]
    assert row["miou"] == pytest.approx(sum(row["runs_miou"]) / 2)
    assert (out / "eval" / "finetuned@10-seed1.npz").is_file() and (out / "eval" / "noise10@10-seed1.npz").is_file()
    md = (out / "variants.md").read_text()
    assert "| View spread! | model.view_spread=true |" in md and "| preset | (the preset) |" in md
    assert "means of 2 training runs" in md
    assert doc["settings"]["num_pairs"] == 3 and doc["settings"]["pretrain_run"] == "runs/pretrain"
    assert doc["settings"]["train_seeds"] == 2
    # the recorded command is one a shell runs as given: a variant's name with spaces keeps its quotes
    assert shlex.split(doc["settings"]["command"])[2:] == argv and "'View spread!'" in md


def test_a_noisy_variant_trains_only_its_noise_run(variants, quality_smoke_dir, tmp_path):
    """--noisy-variant: one fine-tuning (the base recipe's overrides and its own, with noise); its clean-trained
    rows are the base's, and its finding 2 compares its noise-trained model with the base's clean-trained one."""
    out = _variants_in_copy(variants, quality_smoke_dir, tmp_path, "--variant", "spread", "model.view_spread=true",
                            "--noisy-variant", "half noise", "spread", "data.camera_noise_fraction=0.5")
    runs = out / "runs"
    cfg = _cfg(runs / "variant-half-noise-noise10")
    assert cfg["data"]["camera_noise_fraction"] == 0.5 and cfg["model"]["view_spread"] is True
    assert cfg["data"]["camera_noise_deg"] == 10.0 and not (runs / "variant-half-noise").exists()
    doc = json.loads((out / "variants.json").read_text())
    spread, half = doc["recipes"][1:]
    assert half["clean_from"] == "spread" and half["sets"] == ["model.view_spread=true", "data.camera_noise_fraction=0.5"]
    assert list(half["rows"]) == ["variant-spread", "variant-spread@10", "variant-half-noise-noise10@10"]
    assert half["rows"]["variant-spread@10"] == spread["rows"]["variant-spread@10"]
    assert half["noise_vs_clean"]["miou"]["difference"] == pytest.approx(
        half["rows"]["variant-half-noise-noise10@10"]["miou"] - spread["rows"]["variant-spread@10"]["miou"])
    assert "(noise-trained only; clean-trained: spread's)" in (out / "variants.md").read_text()


def test_a_pretrain_variant_has_its_own_pretraining(variants, quality_smoke_dir, tmp_path, capsys):
    """--pretrain-variant: the benchmark's pre-training with the overrides into runs/pretrain-<slug>, both of its
    fine-tunings (and those of a --noisy-variant of it) from there; the preset's still from runs/pretrain."""
    out = _variants_in_copy(variants, quality_smoke_dir, tmp_path, "--pretrain-variant", "Gravity pre",
                            "model.gravity_cues=true", "--noisy-variant", "half", "Gravity pre",
                            "data.camera_noise_fraction=0.5")
    runs = out / "runs"
    own, benchmark = _cfg(runs / "pretrain-gravity-pre"), _cfg(runs / "pretrain")
    assert own["model"]["gravity_cues"] is True and benchmark["model"]["gravity_cues"] is False
    assert own["optim"]["steps"] == benchmark["optim"]["steps"] and own["preset"] == benchmark["preset"]
    assert own["init_encoder_from"] == benchmark["init_encoder_from"]
    for run in ("variant-gravity-pre", "variant-gravity-pre-noise10", "variant-half-noise10"):
        assert _cfg(runs / run)["model"]["gravity_cues"] is True, run
    inits, own_pretrainings = {}, 0  # fine-tuning run -> the --init-from of its command, as the log shows it
    for line in capsys.readouterr().out.splitlines():
        own_pretrainings += line.startswith("[variants") and f"--out {runs / 'pretrain-gravity-pre'} " in line
        if "--init-from" in line:
            words = line.split()
            inits[Path(words[words.index("--out") + 1]).name] = Path(words[words.index("--init-from") + 1]).name
    assert inits == {"finetune": "pretrain", "finetune-noise10": "pretrain",  # the preset's (resumed, done)
                     "variant-gravity-pre": "pretrain-gravity-pre", "variant-gravity-pre-noise10":
                     "pretrain-gravity-pre", "variant-half-noise10": "pretrain-gravity-pre"}
    assert own_pretrainings == 1  # run (or resumed) once, though the noisy variant starts from it too
    doc = json.loads((out / "variants.json").read_text())
    preset_entry, pre, half = doc["recipes"]
    assert preset_entry["pretrain_run"] == doc["settings"]["pretrain_run"] == "runs/pretrain"
    assert pre["pretrain_run"] == half["pretrain_run"] == "runs/pretrain-gravity-pre"
    assert half["sets"] == ["model.gravity_cues=true", "data.camera_noise_fraction=0.5"]
    assert half["clean_from"] == "Gravity pre"
    md = (out / "variants.md").read_text()
    assert md.count("(from its own pre-training, `runs/pretrain-gravity-pre`)") == 2


def meta_miou(out: Path, row: str) -> float:
    return json.loads((out / "eval" / f"{row}.json").read_text())["semantic"]["miou"]


@pytest.mark.parametrize("extra, message", [
    ([], "give at least one --variant"),
    (["--variant", "a"], "at least one KEY=VALUE"),
    (["--variant", "a", "model.view_spread=true", "--variant", "A", "model.n_fine=0"], "a name of its own"),
    (["--variant", "a", "model.nope=1"], "--variant 'a': "),
    (["--variant", "a", "data.camera_noise_fraction=2"], "--variant 'a': need 0 <= data.camera_noise_fraction"),
    (["--variant", "a", "model.view_spread=true", "--finetune-steps", "0"], "--finetune-steps must be >= 1"),
    (["--variant", "a", "model.view_spread=true", "--train-seeds", "0"], "--train-seeds must be >= 1"),
    (["--noisy-variant", "b", "nope", "data.camera_noise_fraction=0.5"], "the recipe it changes"),
    (["--noisy-variant", "b", "preset"], "at least one KEY=VALUE"),
    (["--noisy-variant", "b", "preset", "model.view_spread=true"], "would change the clean-trained model too"),
    (["--noisy-variant", "b", "preset", "data.camera_noise_fraction=2"], "--noisy-variant 'b': "),
    (["--pretrain-variant", "a"], "at least one KEY=VALUE"),
    (["--variant", "a", "model.view_spread=true", "--pretrain-variant", "A", "model.gravity_cues=true"],
     "a name of its own"),
    (["--pretrain-variant", "a", "model.nope=1"], "--pretrain-variant 'a': "),
])
def test_variants_reject_bad_arguments(variants, capsys, extra, message):
    with pytest.raises(SystemExit) as e:
        variants.main(["--budget", "smoke", *extra])
    assert e.value.code == 2 and message in capsys.readouterr().err
