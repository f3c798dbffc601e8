"""benchmarks/gate_probe.py: the references and a short probe of each head on the tiny dataset."""

import pytest
import torch

from viewseg.data.pairs import PairDataset, collate_pairs
from viewseg.train.cli import main as train_main
from conftest import import_benchmark


@pytest.fixture
def probe(monkeypatch):
    return import_benchmark(monkeypatch, "gate_probe")


def test_references(probe, tiny_dataset_dir):
    """Equal weights over the views that see a point are the target when no view is off (KL 0), and never
    farther from it than equal weights over all views; --one-view perturbs view 0 alone."""
    ds = PairDataset(tiny_dataset_dir, image_size=(64, 48), rays_per_image=40, source_rays_per_image=0)
    b = collate_pairs([ds[0], ds[3]])
    all_views, seeing = probe.reference_kls(probe.perturbed(b, 1e-4, 0, 0, False), 4.0)
    assert seeing == pytest.approx(0.0, abs=1e-4) and all_views > 0.01  # some points are not seen by every view
    noisy = probe.perturbed(b, 10.0, 0, 0, True)
    assert torch.equal(noisy.src_c2w[:, 1:], b.src_c2w[:, 1:]) and not torch.equal(noisy.src_c2w[:, 0], b.src_c2w[:, 0])
    all_views, seeing = probe.reference_kls(noisy, 4.0)
    assert 0 < seeing <= all_views


@pytest.mark.parametrize("head, extra", [("gates", []), ("mlp", ["--one-view"])])
def test_a_short_probe_prints_its_table(probe, tiny_dataset_dir, tmp_path, capsys, head, extra):
    run = tmp_path / "gated"
    assert train_main(["--data", str(tiny_dataset_dir), "--out", str(run), "--preset", "cpu-tiny", "--no-progress",
                       "--steps", "1", "--set", "cpu_threads=1", "--set", "optim.preview_every=0",
                       "--set", "model.semantic_skip=true", "--set", "model.semantic_skip_pool=learned"]) == 0
    capsys.readouterr()
    first, second = sorted(p.name for p in tiny_dataset_dir.iterdir() if p.is_dir())
    assert probe.main([str(tiny_dataset_dir), "--run", str(run), "--train-scenes", first, "--test-scenes", second, "--head", head, "--steps", "3", "--eval-every", "2", "--test-pairs", "2",
                       "--rays", "16", "--threads", "1", *extra]) == 0
    out = capsys.readouterr().out
    assert "references: equal weights for all views" in out and f"head {head}" in out
    rows = [ln.split("|")[1:3] for ln in out.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert [int(s) for s, _ in rows] == [0, 2, 3] and all(float(kl) >= 0 for _, kl in rows)
    assert len({kl for _, kl in rows}) > 1  # the head trained
