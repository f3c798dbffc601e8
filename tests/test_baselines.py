"""CloudSeg-style lifting and z-buffering, the baselines' 2D network, viewseg-baselines and viewseg-compare."""

import json

import numpy as np
import pytest
import torch

from viewseg.eval.baselines_cli import main as baselines_main
from viewseg.model.cloudseg import cloudseg_predict, lift_points, splat
from viewseg.eval.compare import main as compare_main
from viewseg.labelmaps import IGNORE_INDEX, NO_PREDICTION
from viewseg.model.checkpoint import load_checkpoint
from viewseg.data.pairs import PairDataset
from viewseg.model.registry import load_method
from viewseg.train.cli import main_2d as train2d_main
from viewseg.core.camera import Intrinsics, look_at_opencv

from tests.reference.cloudseg import splat_reference

K = Intrinsics.from_hfov(32, 24, 60.0).K


def _cam(eye, target):
    return look_at_opencv(np.array(eye, float), np.array(target, float), up=np.array([0.0, 0.0, 1.0]))


def test_fast_splat_equals_the_reference_loop():
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2, -2, -1], [2, 2, 1], size=(400, 3))
    pts[200:260] = pts[100:160]  # exact duplicates: ties in z go to the first point
    labels = rng.integers(0, 5, 400)
    c2w = _cam([0, -4, 0.3], [0, 0, 0])
    for r in (0, 1, 2):
        a, b = splat(pts, labels, K, c2w, 24, 32, r), splat_reference(pts, labels, K, c2w, 24, 32, r)
        np.testing.assert_array_equal(a.semantic, b.semantic)
        np.testing.assert_allclose(a.depth, b.depth, rtol=1e-6)
        assert a.hole.any() and (~a.hole).any()
        assert (a.depth[a.hole] == 0).all() and (a.depth[~a.hole] > 0).all()


def test_nearest_point_wins_and_points_behind_are_dropped():
    c2w = _cam([0, -4, 0], [0, 0, 0])  # looks along +y
    pts = np.array([[0, 0, 0], [0, -2, 0], [0, -6, 0]], float)  # far, near, behind the camera; one pixel ray
    out = splat(pts, np.array([1, 2, 3]), K, c2w, 24, 32, radius=0)
    assert set(np.unique(out.semantic)) == {NO_PREDICTION, 2}
    assert out.depth.max() == pytest.approx(2.0)


def test_lifting_a_view_into_itself_reproduces_it(tiny_dataset_dir):
    ds = PairDataset(tiny_dataset_dir, image_size=(64, 48), rays_per_image=1, source_rays_per_image=0)
    scene = ds.scenes[0]
    _, sem, depth, intr = ds.load_view(scene, 3)
    pts, labs = lift_points(sem[None], depth[None], intr.K[None], scene.c2w[3][None])
    assert len(pts) == int((depth > 0).sum())
    out = splat(pts, labs, intr.K, scene.c2w[3], 48, 64, radius=0)
    hit = depth > 0
    np.testing.assert_array_equal(out.semantic[hit], sem[hit])
    np.testing.assert_allclose(out.depth[hit], depth[hit], rtol=1e-5)


def test_true_labels_reproject_onto_the_target(tiny_dataset_dir):
    ds = PairDataset(tiny_dataset_dir, image_size=(64, 48), rays_per_image=1, source_rays_per_image=0)
    agree, rel = [], []
    for i in range(4):
        s = ds.sample(i, include_full_target=True)
        scene = ds.scenes[ds.items[i][0]]
        views = [ds.load_view(scene, v) for v in s.sources]
        sem = np.stack([v[1] for v in views])
        depth = np.where(sem == IGNORE_INDEX, 0.0, np.stack([v[2] for v in views]))
        args = (sem, depth, s.src_K.double().numpy(), s.src_c2w.double().numpy(), s.tgt_K.double().numpy(),
                s.tgt_c2w.double().numpy(), 48, 64)
        gt = s.tgt_sem_full.numpy()
        out = cloudseg_predict(*args, radius=1)
        ok = ~out.hole & (gt != IGNORE_INDEX)
        agree.append((out.semantic[ok] == gt[ok]).mean())
        exact = cloudseg_predict(*args, radius=0)  # one pixel per point: depth of the point itself
        hit = ~exact.hole & (gt != IGNORE_INDEX)
        g = s.tgt_depth_full.numpy()[hit]
        rel.append(np.median(np.abs(exact.depth[hit] - g) / g))  # a point's depth vs its pixel centre's surface
        assert exact.hole.sum() >= out.hole.sum()
    assert min(agree) > 0.85, agree
    assert max(rel) < 0.05, rel  # geometry right: labels land on their own surfaces (edges differ)


@pytest.fixture(scope="module")
def seg2d_run(tiny_dataset_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("seg2d") / "run"
    args = ["--data", str(tiny_dataset_dir), "--out", str(out), "--backbone", "resnet18", "--width", "64",
            "--height", "48", "--batch-size", "4", "--no-progress", "--device", "cpu", "--threads", "1"]
    assert train2d_main([*args, "--steps", "40", "--checkpoint-every", "20"]) == 0
    return out, args


def test_seg2d_training_learns_and_resumes_exactly(seg2d_run, tmp_path):
    out, args = seg2d_run
    recs = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in recs] == [10, 20, 30, 40]
    assert recs[-1]["loss"] < 0.6 * recs[0]["loss"], recs
    net, cfg = load_method(out)
    assert cfg["method"] == "seg2d" and net.cfg.num_classes == 41
    y = net.segment(torch.rand(2, 3, 48, 64))
    assert y.logits.shape == (2, 41, 48, 64) and y.depth.shape == (2, 48, 64) and (y.depth > 0).all()
    split = tmp_path / "split"
    short = [a if a != str(out) else str(split) for a in args]
    assert train2d_main([*short, "--steps", "3"]) == 0
    assert train2d_main([*short, "--steps", "5", "--resume"]) == 0
    assert train2d_main([*short, "--steps", "5"]) == 2  # no --resume on a used run folder
    straight = tmp_path / "straight"
    assert train2d_main([*[a if a != str(out) else str(straight) for a in args], "--steps", "5"]) == 0
    a, b = load_checkpoint(split), load_checkpoint(straight)
    for k in a.model:
        assert torch.equal(a.model[k], b.model[k]), k


def test_baselines_and_compare_cli(seg2d_run, tiny_run, tiny_dataset_dir, tmp_path, capsys):
    from viewseg.eval.cli import main as eval_main

    out = tmp_path / "base"
    assert baselines_main([str(seg2d_run[0]), str(tiny_dataset_dir), "--max-pairs", "3", "--out", str(out),
                           "--no-progress", "--device", "cpu"]) == 0
    docs = {v: json.loads((out / v / "metrics.json").read_text())
            for v in ("cloudseg", "cloudseg-true-depth", "cloudseg-true-labels", "oracle")}
    assert all(d["num_pairs"] == 3 and 0 <= d["semantic"]["pacc"] <= 100 for d in docs.values())
    assert docs["cloudseg-true-labels"]["semantic"]["pacc"] > docs["cloudseg"]["semantic"]["pacc"]
    assert "oracle" in (out / "baselines.md").read_text()
    assert eval_main([tiny_run, str(tiny_dataset_dir), "--max-pairs", "3", "--width", "64", "--height", "48",
                      "--out", str(tmp_path / "vs"), "--no-progress", "--device", "cpu"]) == 0
    capsys.readouterr()
    table = tmp_path / "table.md"
    assert compare_main([f"ViewSeg={tmp_path / 'vs'}", str(out / "cloudseg"), str(out / "oracle"),
                         "--out", str(table)]) == 0
    md = table.read_text()
    assert "| ViewSeg |" in md and "| cloudseg |" in md and "| oracle |" in md
    assert len(table.with_suffix(".csv").read_text().splitlines()) == 4
    assert eval_main([tiny_run, str(tiny_dataset_dir), "--max-pairs", "2", "--width", "64", "--height", "48",
                      "--out", str(tmp_path / "vs2"), "--no-progress", "--device", "cpu"]) == 0
    capsys.readouterr()
    assert compare_main([str(tmp_path / "vs"), f"b={tmp_path / 'vs2'}"]) == 1  # other pairs: not comparable
    assert "not comparable" in capsys.readouterr().err
    assert baselines_main([tiny_run, str(tiny_dataset_dir)]) == 1  # a ViewSeg checkpoint is not a 2D network
    assert "holds a 'viewseg' model, which cannot be evaluated as 'cloudseg'" in capsys.readouterr().err
