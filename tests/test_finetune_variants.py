"""benchmarks/finetune_variants.py at smoke size: the preset's and a variant's fine-tunings, rows and differences."""

import importlib
import json
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def variants(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))  # the script imports quality.py as its neighbour
    for name in ("quality", "finetune_variants"):
        sys.modules.pop(name, None)
    return importlib.import_module("finetune_variants")


def _cfg(run: Path) -> dict:
    return yaml.safe_load((run / "config.yaml").read_text())


def test_variants_smoke(variants, tmp_path, capsys):
    from viewseg.eval.bootstrap import load_pairs, paired_bootstrap

    out = tmp_path / "q"
    argv = ["--seed", "3", "--out", str(out), "--budget", "smoke", "--preset", "cpu-tiny", "--resamples", "50",
            "--device", "cpu", "--variant", "View spread!", "model.view_spread=true"]
    assert variants.main(argv) == 0
    runs = out / "runs"
    for run, spread, noise in (("finetune", False, 0.0), ("finetune-noise10", False, 10.0),
                               ("variant-view-spread", True, 0.0), ("variant-view-spread-noise10", True, 10.0)):
        cfg = _cfg(runs / run)
        assert cfg["model"]["view_spread"] is spread and cfg["data"]["camera_noise_deg"] == noise, run
        assert cfg["optim"]["steps"] == 2 and cfg["preset"] == "cpu-tiny", run
    doc = json.loads((out / "variants.json").read_text())
    preset_entry, spread_entry = doc["recipes"]
    assert preset_entry["recipe"] == "preset" and preset_entry["clean_vs_preset"] is None
    assert spread_entry["sets"] == ["model.view_spread=true"]
    assert list(spread_entry["rows"]) == ["variant-view-spread", "variant-view-spread@10",
                                          "variant-view-spread-noise10@10"]

    def pairs(row):
        meta = json.loads((out / "eval" / f"{row}.json").read_text())
        assert meta["key"]["noise_deg"] == (10.0 if row.endswith("@10") else 0.0)
        return meta, load_pairs(out / "eval" / f"{row}.npz", stuff_ids=meta["stuff_ids"])

    (meta, noise10), (_, clean10) = pairs("variant-view-spread-noise10@10"), pairs("variant-view-spread@10")
    stuff = meta["stuff_ids"]
    want = paired_bootstrap(noise10, clean10, lambda s, d: s.compute(stuff).miou, "mIoU", 50, seed=3)
    assert spread_entry["noise_vs_clean"]["miou"] == want.to_dict()
    assert spread_entry["rows"]["variant-view-spread"]["miou"] == pytest.approx(meta_miou(out, "variant-view-spread"))
    (_, mine), (_, preset_pairs) = pairs("variant-view-spread"), pairs("finetuned")
    want = paired_bootstrap(mine, preset_pairs, lambda s, d: d.compute().l1, "L1", 50, seed=3)
    assert spread_entry["clean_vs_preset"]["l1"]["difference"] == want.estimate
    md = (out / "variants.md").read_text()
    assert "| View spread! | model.view_spread=true |" in md and "| preset | (the preset) |" in md
    assert doc["settings"]["num_pairs"] == 3 and doc["settings"]["pretrain_run"] == "runs/pretrain"

    # a rerun trains and evaluates nothing again
    stamps = {p: p.stat().st_mtime_ns for p in (*runs.glob("*/checkpoints/last.ckpt"), *out.glob("eval/*.npz"))}
    capsys.readouterr()
    assert variants.main(argv) == 0
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert "evaluating again" not in capsys.readouterr().out


def meta_miou(out: Path, row: str) -> float:
    return json.loads((out / "eval" / f"{row}.json").read_text())["semantic"]["miou"]


@pytest.mark.parametrize("extra, message", [
    ([], "give at least one --variant"),
    (["--variant", "a"], "at least one KEY=VALUE"),
    (["--variant", "a", "model.view_spread=true", "--variant", "A", "model.n_fine=0"], "a name of its own"),
    (["--variant", "a", "model.nope=1"], "--variant 'a': "),
    (["--variant", "a", "model.view_spread=true", "--finetune-steps", "0"], "--finetune-steps must be >= 1"),
])
def test_variants_reject_bad_arguments(variants, capsys, extra, message):
    with pytest.raises(SystemExit) as e:
        variants.main(["--budget", "smoke", *extra])
    assert e.value.code == 2 and message in capsys.readouterr().err
