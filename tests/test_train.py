"""viewseg-train: dataset items, loss, config, checkpoints (resume, no pickle, fine-tuning), every preset, learning.

Runs use one CPU thread (``cpu_threads=1``): on 2 shared cores OpenMP's spin-waiting makes 2-thread steps up to
30x slower whenever another process runs, and one thread keeps the timings steady.
"""

import dataclasses
import importlib.util
import json
import pickle
import re
import shutil
import time

import numpy as np
import pytest
import torch

if importlib.util.find_spec("triton"):
    # Load triton's LLVM before any test renders with EGL: Mesa's llvmpipe loads its own LLVM, and importing triton
    # after it (torchvision -> torch._dynamo -> triton, when the model is built) segfaults the process.
    import triton  # noqa: F401

from viewseg.labelmaps import IGNORE_INDEX, get_label_set, nyu40_to
from viewseg.model import RayOutputs, RenderResult, ViewSeg
from viewseg.data import images
from viewseg.model.checkpoint import load_checkpoint, load_for_finetune
from viewseg.model.losses import make_rays, masked_cross_entropy, viewseg_loss
from viewseg.train import PRESETS, preset, train
from viewseg.data.layout import DatasetFolderError
from viewseg.data.pairs import PairDataset, collate_pairs
from viewseg.model.checkpoint import CheckpointError, save_checkpoint
from viewseg.train.cli import build_parser
from viewseg.train.cli import main as train_main
from viewseg.core.config import (ConfigError, apply_overrides, config_from_yaml, config_keys, config_to_yaml,
                                 field_docs)
from viewseg.train.config import ViewSegRun, run_config_from_yaml, validate
from viewseg.train.batches import ResumableSampler
from viewseg.train.noise import camera_noise, noisy_sources, noisy_step
from viewseg.train.trainer import RunFolderError, _changed_settings, make_optimizer
from viewseg.trajectories.noise import CameraNoise, max_rotation_deg, perturb_sources
from viewseg.core.camera import Intrinsics, project_points
from viewseg.core.rotations import rotation_angle_deg

ONE_THREAD = ["--set", "cpu_threads=1"]


def tiny_cfg(data, out, **optim):
    cfg = preset("cpu-tiny")
    cfg.data.root, cfg.out_dir, cfg.cpu_threads = str(data), str(out), 1
    cfg.optim = dataclasses.replace(cfg.optim, **optim)
    return cfg


# ---------------------------------------------------------------------------------------------- dataset


def test_item_shapes_and_ground_truth(tiny_dataset_dir):
    ds = PairDataset(tiny_dataset_dir, image_size=(32, 24), rays_per_image=50, source_rays_per_image=7,
                        seed=3, include_full_target=True)
    assert len(ds) == sum(len(json.loads((s / "pairs.json").read_text())["pairs"])
                          for s in tiny_dataset_dir.iterdir())
    it = ds[1]
    V = 4
    assert it.src_rgb.shape == (V, 3, 24, 32) and it.src_rgb.dtype == torch.float32
    assert 0 <= float(it.src_rgb.min()) and float(it.src_rgb.max()) <= 1
    assert it.src_K.shape == (V, 3, 3) and it.src_c2w.shape == (V, 4, 4)
    assert it.tgt_K.shape == (3, 3) and it.tgt_c2w.shape == (4, 4)
    assert it.tgt_uv.shape == (50, 2) and it.tgt_rgb.shape == (50, 3)
    assert it.tgt_sem.shape == (50,) and it.tgt_sem.dtype == torch.int64 and it.tgt_depth.shape == (50,)
    assert it.src_uv.shape == (V * 7, 2) and it.src_view.tolist() == [v for v in range(V) for _ in range(7)]
    assert it.src_ray_rgb.shape == (V * 7, 3) and it.src_ray_sem.shape == (V * 7,)
    assert it.tgt_rgb_full.shape == (3, 24, 32) and it.tgt_sem_full.shape == (24, 32)
    assert it.tgt_depth_full.shape == (24, 32) and len(it.sources) == V
    # pixel centres, and the ground truth is read at them
    assert torch.all((it.tgt_uv - 0.5) == (it.tgt_uv - 0.5).round())
    j, i = (it.tgt_uv - 0.5).long().unbind(-1)
    assert torch.equal(it.tgt_rgb, it.tgt_rgb_full[:, i, j].T)
    assert torch.equal(it.tgt_sem, it.tgt_sem_full[i, j]) and torch.equal(it.tgt_depth, it.tgt_depth_full[i, j])
    j, i = (it.src_uv - 0.5).long().unbind(-1)
    assert torch.equal(it.src_ray_rgb, it.src_rgb[it.src_view, :, i, j])
    valid = set(get_label_set("nyu40").valid_ids) | {IGNORE_INDEX}
    assert set(it.tgt_sem_full.unique().tolist()) <= valid
    # seeded by (seed, epoch, index): reproducible, and new pixels every epoch
    assert torch.equal(ds.sample(1).tgt_uv, it.tgt_uv) and torch.equal(ds.sample(1).src_uv, it.src_uv)
    assert not torch.equal(ds.sample(1, epoch=1).tgt_uv, it.tgt_uv)
    assert PairDataset(tiny_dataset_dir, image_size=(32, 24), rays_per_image=50)[1].tgt_rgb_full is None
    b = collate_pairs([ds[0], ds[1], ds[2]])
    assert b.src_rgb.shape == (3, V, 3, 24, 32) and b.tgt_sem.shape == (3, 50) and b.src_uv.shape == (3, 28, 2)
    assert len(b.scene) == 3 and b.tgt_sem_full.shape == (3, 24, 32)


def test_resize_keeps_geometry_and_nearest_labels(tiny_dataset_dir):
    native = PairDataset(tiny_dataset_dir, rays_per_image=8, include_full_target=True)
    half = PairDataset(tiny_dataset_dir, image_size=(32, 24), rays_per_image=8, include_full_target=True)
    a, b = native.sample(0), half.sample(0)
    assert (native.width, native.height) == (64, 48)
    # a 3D point on the target's surface lands on the same relative pixel position at both resolutions
    i, j = 30, 17
    d = float(a.tgt_depth_full[i, j])
    assert d > 0
    intr = Intrinsics(64, 48, *(float(a.tgt_K[0, 0]), float(a.tgt_K[1, 1]), float(a.tgt_K[0, 2]), float(a.tgt_K[1, 2])))
    c2w = a.tgt_c2w.double().numpy()
    p_cam = np.array([(j + 0.5 - intr.cx) / intr.fx * d, (i + 0.5 - intr.cy) / intr.fy * d, d])
    p_world = c2w[:3, :3] @ p_cam + c2w[:3, 3]
    K2 = b.tgt_K.double().numpy()
    intr2 = Intrinsics(32, 24, K2[0, 0], K2[1, 1], K2[0, 2], K2[1, 2])
    uv2, z2 = project_points(p_world, intr2, b.tgt_c2w.double().numpy())
    np.testing.assert_allclose(uv2 / [32, 24], np.array([j + 0.5, i + 0.5]) / [64, 48], atol=1e-5)
    assert z2 == pytest.approx(d, rel=1e-5)
    np.testing.assert_allclose(b.src_K[:, :2].numpy(), a.src_K[:, :2].numpy() * 0.5, rtol=1e-6)
    # labels and depth: nearest at pixel centres (resized pixel (i, j) covers native (2i+1, 2j+1)), never blended
    assert torch.equal(b.tgt_sem_full, a.tgt_sem_full[1::2, 1::2])
    assert torch.equal(b.tgt_depth_full, a.tgt_depth_full[1::2, 1::2])
    # RGB: area average of each 2x2 block
    blocks = a.tgt_rgb_full.reshape(3, 24, 2, 32, 2).mean(dim=(2, 4))
    assert float((b.tgt_rgb_full - blocks).abs().max()) < 1.5 / 255


def test_label_set_chosen_at_load(tiny_dataset_dir):
    n40 = PairDataset(tiny_dataset_dir, label_set="nyu40", rays_per_image=8, include_full_target=True)
    n13 = PairDataset(tiny_dataset_dir, label_set="nyu13", rays_per_image=8, include_full_target=True)
    assert (n40.num_classes, n13.num_classes) == (41, 14)
    sem40 = np.concatenate([n40.sample(k).tgt_sem_full.numpy().ravel() for k in range(4)])
    sem13 = np.concatenate([n13.sample(k).tgt_sem_full.numpy().ravel() for k in range(4)])
    table = nyu40_to("nyu13")
    expect = np.where(sem40 == IGNORE_INDEX, IGNORE_INDEX, table[np.minimum(sem40, 40)])
    np.testing.assert_array_equal(sem13, expect)
    assert len(set(sem13.tolist()) - {IGNORE_INDEX}) >= 2 and not np.array_equal(sem13, sem40)
    # the stored semantic/ PNGs hold nyu40; the nyu40 items equal them
    stored = images.read_label8(n40.scenes[0].folder / "semantic" / f"{n40.items[0][1]:06d}.png")
    np.testing.assert_array_equal(n40.sample(0).tgt_sem_full.numpy(), stored)


def test_scene_folder_errors(tiny_dataset_dir, tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(tiny_dataset_dir, root)
    scene = sorted(p for p in root.iterdir())[0]
    with pytest.raises(DatasetFolderError, match="no_such_scene"):
        PairDataset(root, scenes=["no_such_scene"])
    manifest = json.loads((scene / "manifest.json").read_text())
    (scene / "manifest.json").write_text(json.dumps({**manifest, "state": "rendering"}))
    with pytest.raises(DatasetFolderError, match=re.escape(str(scene)) + ".*not complete"):
        PairDataset(root)
    (scene / "manifest.json").write_text(json.dumps(manifest))
    (scene / "pairs.json").unlink()
    with pytest.raises(DatasetFolderError, match=re.escape(f"{scene}: no pairs.json")):
        PairDataset(root, scenes=[scene.name])
    with pytest.raises(DatasetFolderError, match="no scene folder"):
        PairDataset(tmp_path / "ds" / scene.name / "rgb")
    assert len(PairDataset(root, scenes=[sorted(root.iterdir())[1].name])) > 0  # the other scene still loads


def test_sampler_shards_and_resumes():
    data = list(range(10))
    s0, s1 = ResumableSampler(data, 2, 2, 0, seed=5), ResumableSampler(data, 2, 2, 1, seed=5)
    a, b = list(s0), list(s1)
    assert len(a) == len(b) == 5 and not set(a) & set(b)
    s0.start_batch = 1
    assert list(s0) == a[2:] and len(s0) == 3
    s0.set_epoch(1)
    s0.start_batch = 0
    assert list(s0) != a


# ---------------------------------------------------------------------------------------------- loss


def _result(rgb, logits, fine=True):
    def outs(r, lg):
        B, R = r.shape[:2]
        return RayOutputs(rgb=r, semantic_logits=lg, depth=torch.zeros(B, R), weights=torch.zeros(B, R, 1),
                          t_vals=torch.zeros(B, R, 1), acc=torch.zeros(B, R))

    return RenderResult(coarse=outs(rgb, logits), fine=outs(rgb * 0.5, logits) if fine else None)


def test_loss_terms_and_weighting():
    torch.manual_seed(0)
    B, Rt, Rs, K = 2, 5, 3, 4
    rgb = torch.rand(B, Rt + Rs, 3)
    logits = torch.randn(B, Rt + Rs, K)
    true_t, true_s = torch.rand(B, Rt, 3), torch.rand(B, Rs, 3)
    sem_t = torch.randint(0, K, (B, Rt))
    sem_s = torch.tensor([[0, IGNORE_INDEX, 2], [IGNORE_INDEX, IGNORE_INDEX, 1]])
    terms = viewseg_loss(_result(rgb, logits), true_t, sem_t, true_s, sem_s, semantic_weight=0.04)
    mse_t = ((rgb[:, :Rt] - true_t) ** 2).mean()
    ce_t = torch.nn.functional.cross_entropy(logits[:, :Rt].reshape(-1, K), sem_t.reshape(-1))
    keep = sem_s.reshape(-1) != IGNORE_INDEX
    ce_s = torch.nn.functional.cross_entropy(logits[:, Rt:].reshape(-1, K)[keep], sem_s.reshape(-1)[keep])
    assert terms.coarse_rgb_target == pytest.approx(float(mse_t), rel=1e-6)
    assert terms.coarse_sem_target == pytest.approx(float(ce_t), rel=1e-6)
    assert terms.coarse_sem_source == pytest.approx(float(ce_s), rel=1e-6)  # ignored rays are dropped
    assert terms.fine_rgb_source == pytest.approx(float(((rgb[:, Rt:] * 0.5 - true_s) ** 2).mean()), rel=1e-6)
    d = terms.as_dict()
    expect = sum(d[f"{p}_rgb_target"] + d[f"{p}_rgb_source"] + 0.04 * (d[f"{p}_sem_target"] + d[f"{p}_sem_source"])
                 for p in ("coarse", "fine"))
    assert d["total"] == pytest.approx(expect, rel=1e-6)
    heavier = viewseg_loss(_result(rgb, logits), true_t, sem_t, true_s, sem_s, semantic_weight=1.0)
    sem_sum = sum(d[f"{p}_sem_{w}"] for p in ("coarse", "fine") for w in ("target", "source"))
    assert float(heavier.total - terms.total) == pytest.approx(0.96 * sem_sum, rel=1e-5)
    # uniform logits: CE = log K; perfect colours: MSE = 0; no fine pass: no fine terms
    flat = viewseg_loss(_result(torch.cat([true_t, true_s], 1), torch.zeros(B, Rt + Rs, K), fine=False),
                        true_t, sem_t, true_s, sem_s)
    assert flat.coarse_rgb_target == 0 and flat.coarse_sem_target == pytest.approx(np.log(K), rel=1e-6)
    assert flat.fine_rgb_target is None and "fine_sem_target" not in flat.as_dict()


def test_all_ignored_batch_gives_zero_cross_entropy():
    logits = torch.randn(2, 6, 5, requires_grad=True)
    labels = torch.full((2, 6), IGNORE_INDEX)
    ce = masked_cross_entropy(logits, labels)
    assert float(ce.detach()) == 0.0 and torch.isfinite(ce)
    ce.backward()
    assert torch.isfinite(logits.grad).all() and float(logits.grad.abs().sum()) == 0.0
    plain = torch.nn.functional.cross_entropy(logits.reshape(-1, 5), labels.reshape(-1), ignore_index=IGNORE_INDEX)
    assert torch.isnan(plain)  # the trap the masked mean avoids
    rgb = torch.rand(2, 6, 3, requires_grad=True)
    t = viewseg_loss(_result(rgb, logits), torch.rand(2, 4, 3), labels[:, :4], torch.rand(2, 2, 3), labels[:, 4:])
    assert np.isfinite(t.as_dict()["total"]) and t.coarse_sem_target == 0 and t.fine_sem_source == 0
    t.total.backward()
    assert torch.isfinite(rgb.grad).all()


# ---------------------------------------------------------------------------------------------- config


def test_config_yaml_round_trip_and_overrides():
    for name in PRESETS:
        cfg = preset(name)
        validate(cfg)
        assert run_config_from_yaml(config_to_yaml(cfg)) == cfg
    cfg = apply_overrides(preset("cpu-small"), ["optim.lr=1e-4", "model.n_fine=0", "model.encoder_weights=null",
                                                "data.scenes=[a, b]", "amp=false", "data.root=/x/1e5"])
    assert cfg.optim.lr == 1e-4 and isinstance(cfg.optim.lr, float) and cfg.model.n_fine == 0
    assert cfg.model.encoder_weights is None and cfg.data.scenes == ["a", "b"] and cfg.amp is False
    assert cfg.data.root == "/x/1e5" and preset("cpu-small").optim.lr == 5e-4  # presets stay untouched
    assert apply_overrides(cfg, ["model.encoder_weights=/w/r50.pth"]).model.encoder_weights == "/w/r50.pth"
    with pytest.raises(ConfigError, match=r"unknown config key 'optim.lrr'.*valid keys: .*model\.n_fine.*optim\.lr"):
        apply_overrides(cfg, ["optim.lrr=1"])
    with pytest.raises(ConfigError, match="optim.steps: expected an integer"):
        apply_overrides(cfg, ["optim.steps=1.5"])
    with pytest.raises(ConfigError, match="amp: expected true or false"):
        apply_overrides(cfg, ["amp=3"])
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        apply_overrides(cfg, ["optim.lr"])
    with pytest.raises(ConfigError, match="model: backbone must be one of"):
        apply_overrides(cfg, ["model.backbone=vgg"])  # ModelConfig's own check, named
    with pytest.raises(ConfigError, match="unknown config key.*optim.bogus"):
        run_config_from_yaml(config_to_yaml(cfg).replace("  lr:", "  bogus: 1\n  lr:"))
    with pytest.raises(ConfigError, match="model.num_classes=14"):
        validate(apply_overrides(cfg, ["data.label_set=nyu13"]))
    with pytest.raises(ConfigError, match="multiples of 16"):
        validate(apply_overrides(cfg, ["data.width=100"]))


def test_each_method_runs_with_its_own_config_class():
    import typing

    from viewseg.model.registry import method_class
    from viewseg.train.config import TrainConfig, run_config_class

    for cfg in PRESETS.values():  # model typed as (and defaulting to) the method's own config
        cls = run_config_class(cfg.method)
        assert type(cfg) is cls and issubclass(cls, TrainConfig) and cls().method == cfg.method
        assert typing.get_type_hints(cls)["model"] is method_class(cfg.method).config_cls is type(cls().model)
    with pytest.raises(ConfigError, match=r"model: method 'seg2d' takes a Seg2DConfig, got ModelConfig .*--preset"):
        validate(dataclasses.replace(preset("cpu-tiny"), method="seg2d"))


def test_cli_help_and_print_config(capsys, tmp_path):
    help_text = build_parser().format_help()
    for opt in ("--data", "--scenes", "--out", "--preset", "--steps", "--resume", "--init-from", "--set"):
        assert opt in help_text
    assert all(name in help_text for name in PRESETS) and "optim.lr" in help_text
    docs = field_docs(ViewSegRun)  # --help-config: every config key has the docstring under its field
    assert set(docs) == set(config_keys(ViewSegRun)) and all(docs.values())
    assert train_main(["--help-config"]) == 0  # alone, as --help
    assert "optim.lr = 0.0005  (float)" in capsys.readouterr().out
    assert train_main(["--data", "D", "--out", str(tmp_path), "--preset", "paper", "--steps", "7",
                       "--set", "optim.lr=1e-4", "--print-config"]) == 0
    cfg = run_config_from_yaml(capsys.readouterr().out)
    assert cfg.optim.steps == 7 and cfg.optim.lr == 1e-4 and cfg.model.backbone == "resnet50"
    assert cfg.data.root == "D" and cfg.out_dir == str(tmp_path)
    assert train_main(["--data", "D", "--out", str(tmp_path), "--set", "optim.nope=1"]) == 2
    assert "valid keys" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # anything but --help / --help-config needs the run folder
        train_main(["--data", "D"])
    assert e.value.code == 2 and "required: --out" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- runs


def _smoke_overrides(name):
    if name == "paper":
        # Shrunk to fit 2 CPU cores by overriding ONLY image size, rays and samples; resnet50 and the rest stay.
        return ["data.width=64", "data.height=48", "data.rays_per_image=64", "data.source_rays_per_image=16",
                "model.n_coarse=8", "model.n_fine=8"]
    return []


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_trains_two_steps(name, tiny_dataset_dir, tmp_path):
    out = tmp_path / "run"
    preview = name == "cpu-tiny"  # a full-image preview costs ~24 steps' forward passes: one preset checks it
    sets = [x for kv in _smoke_overrides(name) + [f"optim.preview_every={2 if preview else 0}"] for x in ("--set", kv)]
    t0 = time.perf_counter()
    rc = train_main(["--data", str(tiny_dataset_dir), "--out", str(out), "--preset", name, "--steps", "2",
                     "--no-progress", "--set", "optim.log_every=1", *ONE_THREAD, *sets])
    print(f"preset {name}: 2 steps in {time.perf_counter() - t0:.1f} s")
    assert rc == 0
    cfg = run_config_from_yaml((out / "config.yaml").read_text())
    assert cfg.preset == name and cfg.optim.steps == 2
    if name == "paper":
        assert cfg.model.backbone == "resnet50" and cfg.model == dataclasses.replace(
            PRESETS["paper"].model, n_coarse=8, n_fine=8)
    else:
        assert cfg.model == PRESETS[name].model and cfg.data.width == PRESETS[name].data.width
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in records] == [1, 2]
    if cfg.method == "viewseg":
        assert all(np.isfinite(r["loss"]) and r["rays_per_s"] > 0 and "coarse_sem_source" in r for r in records)
    else:  # the 2D network: single views, its own loss terms
        assert all(np.isfinite(r["loss"]) and {"ce", "depth_l1"} <= set(r) for r in records)
    ck = load_checkpoint(out / "checkpoints" / "last.ckpt")
    assert ck.step == 2 and ck.config == dataclasses.asdict(cfg)
    assert list((out / "logs").glob("events.out.tfevents.*"))
    if preview:
        prev = images.read_rgb(out / "previews" / "step_000002.png")
        assert prev.shape == (2 * cfg.data.height, 3 * cfg.data.width, 3)
    assert train_main(["--data", str(tiny_dataset_dir), "--out", str(out), "--preset", name]) == 2  # no --resume


def test_rays_concatenate_target_then_source(tiny_dataset_dir):
    ds = PairDataset(tiny_dataset_dir, image_size=(64, 48), rays_per_image=6, source_rays_per_image=3)
    b = collate_pairs([ds[0], ds[1]])
    rays = make_rays(b)
    assert rays.origins.shape == (2, 6 + 12, 3)
    assert torch.allclose(rays.origins[1, :6], b.tgt_c2w[1, :3, 3].expand(6, 3))
    for k in range(12):  # each source ray starts at its own view's centre and goes through its pixel
        v = int(b.src_view[1, k])
        assert torch.allclose(rays.origins[1, 6 + k], b.src_c2w[1, v, :3, 3])
        d_cam = b.src_c2w[1, v, :3, :3].T @ rays.dirs[1, 6 + k]
        uv = (b.src_K[1, v] @ d_cam)[:2] / d_cam[2]
        assert torch.allclose(uv, b.src_uv[1, k], atol=1e-4)


@pytest.fixture(scope="module")
def resumed_runs(tiny_dataset_dir, tmp_path_factory):
    """cpu-tiny for 4 steps straight, and for 2 steps then --resume to 4 (checkpoint every 2 steps)."""
    root = tmp_path_factory.mktemp("resume")
    common = ["--data", str(tiny_dataset_dir), "--preset", "cpu-tiny", "--no-progress", *ONE_THREAD,
              "--set", "optim.preview_every=0", "--camera-noise-deg", "10"]  # resuming must redraw the same noise
    assert train_main([*common, "--out", str(root / "straight"), "--steps", "4", "--set", "optim.keep_every=2"]) == 0
    assert train_main([*common, "--out", str(root / "split"), "--steps", "2"]) == 0
    assert train_main([*common, "--out", str(root / "split"), "--steps", "4", "--resume"]) == 0
    return root / "straight", root / "split"


def test_resume_names_the_settings_that_changed():
    saved = {"data": {"width": 64, "camera_noise_deg": 0.0}, "optim": {"steps": 2, "lr": 1e-3}}
    now = {"data": {"width": 64, "camera_noise_deg": 10.0}, "optim": {"steps": 4, "lr": 1e-3}, "model": {"x": 1}}
    assert _changed_settings(saved, now) == ["data.camera_noise_deg 0.0 -> 10.0", "optim.steps 2 -> 4"]
    assert _changed_settings(saved, saved) == []
    # model settings must match exactly: a field only one side has is listed too
    old_model, new_model = {"model": {"a": 1, "gone": 2}}, {"model": {"a": 3, "new": 4}}
    assert _changed_settings(old_model, new_model, ("model",)) == ["model.a 1 -> 3"]
    assert _changed_settings(old_model, new_model, ("model",), absent_differs=True) == [
        "model.a 1 -> 3", "model.new <absent> -> 4", "model.gone 2 -> <absent>"]
    # a field the checkpoint predates counts as its default: listed only when set to something else
    assert _changed_settings(old_model, new_model, ("model",), absent_differs=True, defaults={"model": {"new": 4}}) \
        == ["model.a 1 -> 3", "model.gone 2 -> <absent>"]
    assert _changed_settings(old_model, new_model, ("model",), absent_differs=True, defaults={"model": {"new": 0}}) \
        == ["model.a 1 -> 3", "model.new 0 -> 4", "model.gone 2 -> <absent>"]


def test_resume_compares_a_field_the_checkpoint_predates_with_its_default(resumed_runs, tiny_dataset_dir, tmp_path):
    # a run from before data.camera_noise_fraction existed perturbed every step (the field's default, 1.0); resumed
    # with a quarter, the log must say so rather than skip the field the checkpoint lacks
    run = tmp_path / "old"
    shutil.copytree(resumed_runs[1], run)
    last = run / "checkpoints" / "last.ckpt"
    old = load_checkpoint(last)
    config = json.loads(json.dumps(old.config))
    del config["data"]["camera_noise_fraction"], config["optim"]["warmup_steps"]
    save_checkpoint(last, model_state=old.model, optimizer_state=old.optimizer, step=old.step, config=config,
                    sampler_state=old.sampler, rng_states=[old.rng[r] for r in sorted(old.rng)],
                    scaler_state=old.scaler)
    cfg = preset("cpu-tiny")
    cfg.data.root, cfg.out_dir, cfg.optim.steps, cfg.cpu_threads = str(tiny_dataset_dir), str(run), old.step, 1
    cfg.optim.preview_every, cfg.data.camera_noise_deg, cfg.data.camera_noise_fraction = 0, 10.0, 0.25
    logs: list[str] = []
    train(cfg, resume=True, progress=False, log=logs.append)
    changed = [m for m in logs if m.startswith("resume: settings differ")]
    assert len(changed) == 1 and "data.camera_noise_fraction 1.0 -> 0.25" in changed[0], logs
    assert "warmup_steps" not in changed[0]  # absent, and run with its default: nothing changed


def test_resume_refuses_other_model_settings(resumed_runs, tiny_dataset_dir, capsys):
    split = resumed_runs[1]
    before = (split / "checkpoints" / "last.ckpt").stat().st_mtime_ns
    rc = train_main(["--data", str(tiny_dataset_dir), "--out", str(split), "--preset", "cpu-tiny", "--no-progress",
                     *ONE_THREAD, "--steps", "6", "--resume", "--set", "model.density_activation=softplus"])
    err = capsys.readouterr().err
    assert rc == 2 and "other model settings (model.density_activation 'relu' -> 'softplus')" in err, err
    assert (split / "checkpoints" / "last.ckpt").stat().st_mtime_ns == before  # nothing written


def test_resume_with_another_method_names_the_method(resumed_runs, tiny_dataset_dir):
    # the Python API (the CLI takes a resumed run's method from its config.yaml): a seg2d config on a viewseg run
    split = resumed_runs[1]
    before = (split / "checkpoints" / "last.ckpt").stat().st_mtime_ns
    cfg = preset("seg2d")
    cfg.data.root, cfg.out_dir, cfg.optim.steps = str(tiny_dataset_dir), str(split), 6
    with pytest.raises(RunFolderError) as e:
        train(cfg, resume=True, progress=False, log=lambda m: None)
    # the method, not a list of every model field that differs between the two methods
    assert "is a 'viewseg' run, not 'seg2d'" in str(e.value) and "model settings" not in str(e.value), str(e.value)
    assert (split / "checkpoints" / "last.ckpt").stat().st_mtime_ns == before


def test_resume_is_bitwise_identical(resumed_runs):
    straight, split = (load_checkpoint(p) for p in resumed_runs)
    assert straight.step == split.step == 4
    kept = sorted(p.name for p in (resumed_runs[0] / "checkpoints").iterdir())
    assert kept == ["last.ckpt", "step_000002.ckpt", "step_000004.ckpt"]
    assert load_checkpoint(resumed_runs[0] / "checkpoints" / "step_000002.ckpt").step == 2
    assert straight.model.keys() == split.model.keys()
    for k in straight.model:
        assert torch.equal(straight.model[k], split.model[k]), k
    for pid, st in straight.optimizer["state"].items():
        for name, v in st.items():
            assert torch.equal(v, split.optimizer["state"][pid][name]), (pid, name)
    assert straight.sampler == split.sampler
    assert torch.equal(straight.rng[0][0]["torch_cpu"], split.rng[0][0]["torch_cpu"])
    a = [json.loads(x) for x in (resumed_runs[0] / "metrics.jsonl").read_text().splitlines()]
    b = [json.loads(x) for x in (resumed_runs[1] / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in b] == [1, 2, 3, 4]
    assert [r["loss"] for r in a] == [r["loss"] for r in b]


def test_noisy_sources_perturb_only_source_rotations(tiny_dataset_dir):
    ds = PairDataset(tiny_dataset_dir, image_size=(64, 48), rays_per_image=6, source_rays_per_image=3)
    b = collate_pairs([ds[0], ds[1]])
    noise = CameraNoise(10.0, 0.0, seed=3)
    n1, n2 = noisy_sources(b, noise, step=5), noisy_sources(b, noise, step=5)
    assert torch.equal(n1.src_c2w, n2.src_c2w)  # a resumed run redraws the same noise
    assert not torch.equal(noisy_sources(b, noise, step=6).src_c2w, n1.src_c2w)  # fresh noise every step
    assert not torch.equal(noisy_sources(b, noise, step=5, rank=1).src_c2w, n1.src_c2w)
    assert torch.equal(n1.tgt_c2w, b.tgt_c2w) and torch.equal(n1.src_rgb, b.src_rgb) and torch.equal(n1.tgt_K, b.tgt_K)
    assert torch.allclose(n1.src_c2w[..., :3, 3], b.src_c2w[..., :3, 3])  # rotation only: centres unchanged
    for i in range(2):  # item b's noise does not depend on the batch
        assert torch.allclose(n1.src_c2w[i], perturb_sources(b.src_c2w[i], noise, ("train", 5, 0, i)))
        for v in range(b.src_c2w.shape[1]):
            ang = rotation_angle_deg(b.src_c2w[i, v, :3, :3].double().numpy(), n1.src_c2w[i, v, :3, :3].double().numpy())
            assert 0.0 < ang <= max_rotation_deg(10.0) + 1e-3
    assert camera_noise(PRESETS["cpu-tiny"]) is None


def test_camera_noise_fraction_picks_steps_reproducibly():
    base = PRESETS["cpu-tiny"]

    def cfg(fraction, seed=0):
        return dataclasses.replace(base, data=dataclasses.replace(base.data, camera_noise_deg=10.0,
                                                                  camera_noise_fraction=fraction),
                                   optim=dataclasses.replace(base.optim, seed=seed))
    half = [noisy_step(cfg(0.5), s) for s in range(400)]
    assert half == [noisy_step(cfg(0.5), s) for s in range(400)]  # a resumed run picks the same steps
    assert 160 < sum(half) < 240 and half != [noisy_step(cfg(0.5, seed=1), s) for s in range(400)]
    assert all(noisy_step(cfg(1.0), s) for s in range(50)) and not any(noisy_step(cfg(0.0), s) for s in range(50))
    for s in range(20):  # the left-out steps are exact; the others get the full noise
        assert camera_noise(cfg(0.5), s) == (CameraNoise(10.0, 0.0, 0) if half[s] else None)
    assert camera_noise(cfg(0.5)) == CameraNoise(10.0, 0.0, 0)  # at full strength: the run is noise-aware
    assert PRESETS["paper"].data.camera_noise_fraction == 1.0  # the paper perturbs every step
    for bad in (-0.1, 1.5):
        with pytest.raises(ConfigError, match="camera_noise_fraction"):
            validate(cfg(bad))


def test_camera_noise_reaches_training(tiny_dataset_dir, tmp_path):
    common = ["--data", str(tiny_dataset_dir), "--preset", "cpu-tiny", "--no-progress", "--steps", "1", *ONE_THREAD,
              "--set", "optim.preview_every=0", "--set", "optim.log_every=1"]
    assert train_main([*common, "--out", str(tmp_path / "clean")]) == 0
    assert train_main([*common, "--out", str(tmp_path / "noisy"), "--camera-noise-deg", "10"]) == 0
    cfg = run_config_from_yaml((tmp_path / "noisy" / "config.yaml").read_text())
    assert cfg.data.camera_noise_deg == 10.0 and camera_noise(cfg) == CameraNoise(10.0, 0.0, cfg.optim.seed)
    loss = {r: json.loads((tmp_path / r / "metrics.jsonl").read_text().splitlines()[0])["loss"] for r in ("clean", "noisy")}
    assert loss["clean"] != loss["noisy"]  # same data, pixels and init: only the source poses differ
    assert train_main([*common, "--out", str(tmp_path / "bad"), "--camera-noise-deg", "-1"]) == 2


def test_checkpoint_loads_without_pickle(resumed_runs, monkeypatch):
    path = resumed_runs[0] / "checkpoints" / "last.ckpt"

    def refuse(*a, **k):
        raise AssertionError("checkpoint loading used pickle")

    for name in ("load", "loads", "Unpickler"):
        monkeypatch.setattr(pickle, name, refuse)
    monkeypatch.setattr(torch, "load", refuse)
    ck = load_checkpoint(path)
    assert ck.step == 4 and ck.optimizer["param_groups"][0]["lr"] == 5e-4 and ck.rng[0][1]["numpy"]["kind"]
    header_len = int.from_bytes(path.read_bytes()[:8], "little")  # safetensors: u64 header length + JSON
    assert json.loads(path.read_bytes()[8:8 + header_len])["__metadata__"]["viewseg"]
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(path.parent / "missing.ckpt")


def test_init_from_other_class_count_reinitialises_semantic_head(resumed_runs, tiny_dataset_dir, tmp_path, capsys):
    src = load_checkpoint(resumed_runs[0])
    cfg = tiny_cfg(tiny_dataset_dir, tmp_path / "ft", steps=0)
    cfg = apply_overrides(cfg, ["data.label_set=nyu13", "model.num_classes=14"])
    torch.manual_seed(0)
    fresh = ViewSeg(cfg.model).state_dict()  # what train() builds with the same seed
    model = train(cfg, init_from=resumed_runs[0], progress=False).model
    msg = capsys.readouterr().out
    changed = sorted(k for k, v in model.state_dict().items() if v.shape != src.model[k].shape)
    assert changed == ["mlp_coarse.sem_out.bias", "mlp_coarse.sem_out.weight",
                       "mlp_fine.sem_out.bias", "mlp_fine.sem_out.weight"]
    assert "41 -> 14 classes" in msg and all(k in msg for k in changed)
    for k, v in model.state_dict().items():
        assert torch.equal(v, fresh[k] if k in changed else src.model[k]), k
    # any other mismatch is an error naming the parameter
    other = ViewSeg(dataclasses.replace(cfg.model, num_classes=41, hidden=64))
    with pytest.raises(CheckpointError, match=r"parameter mlp_coarse\.\S+ has shape"):
        load_for_finetune(other, src, log=lambda m: None)


def test_checkpoint_round_trip_keeps_everything(tmp_path):
    m = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.BatchNorm1d(4))
    opt = torch.optim.Adam(m.parameters(), lr=1e-3)
    sum(p.sum() for p in m.parameters()).backward()
    opt.step()
    from viewseg.model.checkpoint import capture_rng, restore_rng

    rng = capture_rng()
    path = save_checkpoint(tmp_path / "c.ckpt", model_state=m.state_dict(), optimizer_state=opt.state_dict(),
                           step=3, config={"model": {}}, sampler_state={"epoch": 1, "batch_in_epoch": 2},
                           rng_states=[rng])
    expected = (torch.rand(3), np.random.rand(), __import__("random").random())
    ck = load_checkpoint(path)
    opt2 = torch.optim.Adam(m.parameters(), lr=1e-3)
    opt2.load_state_dict(ck.optimizer)
    assert opt2.state_dict()["param_groups"] == opt.state_dict()["param_groups"]
    restore_rng(*ck.rng[0])
    assert torch.equal(torch.rand(3), expected[0]) and np.random.rand() == expected[1]
    assert __import__("random").random() == expected[2] and ck.sampler == {"epoch": 1, "batch_in_epoch": 2}
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temporary file


def test_training_loss_halves_on_one_scene(tiny_dataset_dir, tmp_path):
    scene = sorted(p.name for p in tiny_dataset_dir.iterdir())[0]
    cfg = tiny_cfg(tiny_dataset_dir, tmp_path / "fit", steps=60, log_every=1, checkpoint_every=1000,
                   preview_every=0)
    # a fixed small set (the first 2 pairs of one scene) and half of cpu-tiny's rays, to keep it ~20-40 s
    cfg.data.scenes, cfg.data.max_pairs = [scene], 2
    cfg.data.rays_per_image, cfg.data.source_rays_per_image = 32, 8
    t0 = time.perf_counter()
    result = train(cfg, progress=False)
    seconds = time.perf_counter() - t0
    losses = [r["loss"] for r in result.history]
    start, end = np.mean(losses[:3]), np.mean(losses[-10:])
    print(f"loss {start:.3f} (mean of steps 1-3) -> {end:.3f} (mean of steps 51-60) in {seconds:.1f} s, "
          f"median {np.median(result.step_seconds):.3f} s/step")
    assert len(losses) == 60 and end <= 0.5 * start


def test_sources_at_their_own_resolution(tiny_dataset_dir):
    same = PairDataset(tiny_dataset_dir, image_size=(32, 16), rays_per_image=4, source_rays_per_image=2)
    big = PairDataset(tiny_dataset_dir, image_size=(32, 16), rays_per_image=4, source_rays_per_image=2,
                         source_size=(64, 48), include_full_target=True)
    a, b = same.sample(0), big.sample(0)
    assert a.src_rgb.shape[-2:] == (16, 32) and b.src_rgb.shape[-2:] == (48, 64)
    assert b.tgt_sem_full.shape == (16, 32) and torch.equal(a.tgt_K, b.tgt_K)
    assert torch.allclose(b.src_K[:, 0, 0], a.src_K[:, 0, 0] * 2) and torch.allclose(b.src_K[:, 1, 1], a.src_K[:, 1, 1] * 3)
    assert (b.src_uv[:, 0] < 64).all() and (b.src_uv[:, 1] < 48).all() and (b.src_uv[:, 1] > 16).any()
    assert torch.equal(a.src_c2w, b.src_c2w)


@pytest.mark.parametrize("option", ["cpu_amp", "compile"])
def test_speed_options_train_and_report_themselves(option, tiny_dataset_dir, tmp_path, capsys):
    """CPU bf16 autocast and torch.compile of the point MLP: two steps train, and the run log says which."""
    cfg = tiny_cfg(tiny_dataset_dir, tmp_path / option, steps=2, log_every=1, checkpoint_every=1000,
                   preview_every=0)
    setattr(cfg, option, True)
    result = train(cfg, progress=False)
    assert result.step == 2 and all(np.isfinite(r["loss"]) for r in result.history)
    log = capsys.readouterr().out + capsys.readouterr().err
    if option == "cpu_amp":  # on by default where bf16 is fast; float32 elsewhere
        from viewseg.model.inference import fast_bf16

        assert ViewSegRun().cpu_amp
        assert ("bfloat16 autocast" in log) == fast_bf16(torch.device("cpu"))
    else:
        assert "_compiled_mlps" in result.model.__dict__


def test_training_optimizer_is_fused_adam_with_plain_adams_updates():
    torch.manual_seed(0)
    fused_model = torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 3))
    plain_model = torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 3))
    plain_model.load_state_dict(fused_model.state_dict())
    fused = make_optimizer(fused_model, 1e-2, torch.device("cpu"))
    assert fused.defaults["fused"]
    plain = torch.optim.Adam(plain_model.parameters(), lr=1e-2)
    x = torch.randn(16, 5)
    for _ in range(5):
        for model, opt in ((fused_model, fused), (plain_model, plain)):
            opt.zero_grad()
            model(x).square().mean().backward()
            opt.step()
    for a, b in zip(fused_model.parameters(), plain_model.parameters()):
        torch.testing.assert_close(a, b, atol=1e-6, rtol=1e-5)
    assert fused.state_dict()["state"].keys() == plain.state_dict()["state"].keys()


def test_cpu_bf16_autocast_only_where_the_cpu_runs_bf16_fast(monkeypatch):
    from viewseg.train import trainer

    cpu = torch.device("cpu")
    monkeypatch.setattr(trainer, "fast_bf16", lambda device: True)
    assert trainer.amp_dtype(ViewSegRun(), cpu) == torch.bfloat16
    assert trainer.amp_dtype(ViewSegRun(cpu_amp=False), cpu) is None
    monkeypatch.setattr(trainer, "fast_bf16", lambda device: False)
    assert trainer.amp_dtype(ViewSegRun(), cpu) is None
