"""model.gate_target_weight: on noisy steps the view gates are told how far each source view is off."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from viewseg.core.camera import project_points
from viewseg.core.camera_torch import rays_for_pixels
from viewseg.data.pairs import PairDataset, collate_pairs
from viewseg.model import ModelConfig, ViewSeg
from viewseg.model.checkpoint import load_checkpoint
from viewseg.model.losses import gate_target_loss, gate_target_weights, pair_loss
from viewseg.train.cli import main as train_main
from viewseg.train.config import NOISY_STEP_KEYS
from viewseg.train.trainer import noisy_sources
from viewseg.trajectories.noise import CameraNoise

TAU = 4.0


def batch(tiny_dataset_dir, rays: int = 40):
    ds = PairDataset(tiny_dataset_dir, image_size=(64, 48), rays_per_image=rays, source_rays_per_image=4)
    return collate_pairs([ds[0], ds[3]])


def noisy(b, deg: float = 10.0):
    return noisy_sources(b, CameraNoise(deg, 0.0, seed=1), step=0)


def gated_model(pool: str = "contrast") -> ViewSeg:
    torch.manual_seed(0)
    m = ViewSeg(ModelConfig(backbone="resnet18", num_classes=41, n_coarse=6, n_fine=6, hidden=32,
                            semantic_skip=True, semantic_skip_pool=pool, gate_target_weight=1.0)).double()
    with torch.no_grad():  # the gates start at zero (the mean): give them something to say
        for mlp in (m.mlp(False), m.mlp(True)):
            mlp.skip_gate.weight.normal_(std=0.3)
    return m


def test_the_target_is_a_softmax_of_each_views_displacement(tiny_dataset_dir):
    """Against the numpy camera model, point by point: the ray's surface point, its projection into each view
    with the true and the perturbed camera, and softmax(-d / tau) over the views that see it both times."""
    b = noisy(batch(tiny_dataset_dir))
    t = gate_target_weights(b, TAU)
    points, target, used = t.points, t.weights, t.used  # (B, R, 3), (B, V, R), (B, R)
    B, V, R = target.shape
    H, W = b.src_rgb.shape[-2:]
    checked = 0
    for i in range(B):
        Kt = b.tgt_K[i].double().numpy()
        for r in range(R):
            depth = float(b.tgt_depth[i, r])
            u, v = b.tgt_uv[i, r].double().numpy()
            p_cam = depth * np.linalg.inv(Kt) @ np.array([u, v, 1.0])  # planar depth along the pixel's ray
            p = b.tgt_c2w[i, :3, :3].double().numpy() @ p_cam + b.tgt_c2w[i, :3, 3].double().numpy()
            if depth > 0:
                np.testing.assert_allclose(points[i, r].double().numpy(), p, atol=1e-4)
            d, seen = np.zeros(V), np.zeros(V, bool)
            for j in range(V):
                K = b.src_K[i, j].double().numpy()
                uv_t, z_t = project_points(p[None], K, b.src_true_c2w[i, j].double().numpy())
                uv_p, z_p = project_points(p[None], K, b.src_c2w[i, j].double().numpy())
                inside = [0 <= x[0, 0] <= W and 0 <= x[0, 1] <= H for x in (uv_t, uv_p)]
                seen[j] = z_t[0] > 1e-6 and z_p[0] > 1e-6 and all(inside)
                d[j] = np.linalg.norm(uv_p[0] - uv_t[0])
            assert bool(used[i, r]) == (depth > 0 and seen.sum() >= 2)
            if used[i, r]:
                want = np.where(seen, np.exp(-(d - d[seen].min()) / TAU), 0.0)
                np.testing.assert_allclose(target[i, :, r].double().numpy(), want / want.sum(), atol=1e-4)
                checked += 1
    assert checked >= 10
    assert (target[used[:, None].expand_as(target)] < 0.9).any()  # a real spread of weights, not one view


def test_exact_cameras_have_no_term_and_a_small_noise_a_flat_target(tiny_dataset_dir):
    b = batch(tiny_dataset_dir)
    assert b.src_true_c2w is None and gate_target_loss(gated_model(), None, b, TAU) is None
    t = gate_target_weights(noisy(b, deg=1e-4), TAU)  # all views (almost) exact: equal weights
    flat, used = t.weights, t.used
    assert used.any()
    for w in flat.permute(0, 2, 1)[used]:  # (V,) of a used point: 1/k for the k views that see it, 0 elsewhere
        k = int((w > 0).sum())
        assert k >= 2 and torch.allclose(w[w > 0], torch.full((k,), 1 / k), atol=1e-3)


def test_the_loss_is_the_kl_divergence_from_the_target_to_the_pools_weights(tiny_dataset_dir):
    """KL of each used point, mean over points and passes; the gates' weights are the ones the rendering uses
    (recorded inside the forward pass at the same points)."""
    m = gated_model()
    b = noisy(batch(tiny_dataset_dir))
    b = b._map(lambda t: t.double() if t.is_floating_point() else t)  # float64 end to end
    feats = m.encode(b.src_rgb)
    t = gate_target_weights(b, TAU)
    points, target, used = t.points, t.weights, t.used
    _, dirs = rays_for_pixels(b.tgt_K, b.tgt_c2w, b.tgt_uv)
    viewdirs = dirs / dirs.norm(dim=-1, keepdim=True)
    want = 0.0
    for fine in (False, True):
        mlp, seen = m.mlp(fine), []
        own = mlp.view_weights
        mlp.view_weights = lambda h, dev: seen.append(own(h, dev)) or seen[-1]  # record inside the forward pass
        m.query_points(feats, b.src_K, b.src_c2w, points[:, :, None], viewdirs, fine=fine)
        del mlp.view_weights
        w = seen[0][..., 0]  # (B, V, R)
        torch.testing.assert_close(m.gate_weights(feats, b.src_K, b.src_c2w, points, viewdirs, fine), w)
        kl = (target * (target.clamp_min(1e-30).log() - w.log())).sum(dim=1)  # (B, R)
        want += kl[used].mean().item() / 2
    got = gate_target_loss(m, feats, b, TAU)
    assert got.item() == pytest.approx(want, rel=1e-9) and got.item() > 0


def test_the_term_adds_to_the_total_and_trains_the_gates_towards_the_target(tiny_dataset_dir):
    m = gated_model().float()
    b = noisy(batch(tiny_dataset_dir))
    torch.manual_seed(1)
    base = pair_loss(m, b, depth_weight=0.0)
    torch.manual_seed(1)
    terms = pair_loss(m, b, gate_target_weight=2.0, gate_target_px=TAU)
    assert base.gate_target is None and terms.gate_target > 0 and "gate_target" in terms.as_dict()
    assert terms.total.item() == pytest.approx(base.total.item() + 2.0 * terms.gate_target, rel=1e-5)
    gates = [p for n, p in m.named_parameters() if "skip_gate" in n or "skip_contrast" in n]
    opt = torch.optim.Adam(gates, lr=0.05)
    feats = m.encode(b.src_rgb)
    first = None
    for _ in range(30):  # the gates alone, on this term alone
        opt.zero_grad()
        kl = gate_target_loss(m, feats.__class__(feats.features.detach(), feats.image_size), b, TAU)
        kl.backward()
        opt.step()
        first = first if first is not None else kl.item()
    assert kl.item() < 0.8 * first
    with pytest.raises(ValueError, match="mean pool has none"):
        ModelConfig(semantic_skip=True, semantic_skip_pool="mean", gate_target_weight=1.0)
    with pytest.raises(ValueError, match="gate_target_px > 0"):
        ModelConfig(semantic_skip=True, semantic_skip_pool="learned", gate_target_px=0.0)


#: A value other than the default for each of NOISY_STEP_KEYS.
CHANGED = {"data.camera_noise_ramp_steps": "3", "data.camera_noise_fraction": "0.5",
           "data.camera_noise_source_rays": "exact", "model.gate_target_weight": "1.0", "model.gate_target_px": "1.0"}


def test_clean_training_is_the_same_whatever_the_noisy_step_settings(tiny_dataset_dir, tmp_path):
    """NOISY_STEP_KEYS act on noisy steps alone: a clean run trains bit for bit the same with each changed, a
    noisy run does not (and logs the gates' term)."""
    assert sorted(CHANGED) == sorted(NOISY_STEP_KEYS)
    common = ["--data", str(tiny_dataset_dir), "--preset", "cpu-tiny", "--no-progress", "--steps", "2",
              "--set", "cpu_threads=1", "--set", "optim.preview_every=0", "--set", "model.semantic_skip=true",
              "--set", "model.semantic_skip_pool=contrast"]
    runs = {}
    for name, extra in (("off", []), *((k, ["--set", f"{k}={v}"]) for k, v in CHANGED.items()),
                        ("noisy", ["--set", "model.gate_target_weight=1.0", "--camera-noise-deg", "10"])):
        assert train_main([*common, "--out", str(tmp_path / name), *extra]) == 0
        runs[name] = load_checkpoint(tmp_path / name / "checkpoints" / "last.ckpt").model
    for name in CHANGED:
        for k, v in runs["off"].items():
            assert torch.equal(v, runs[name][k]), (name, k)
    assert any(not torch.equal(v, runs["noisy"][k]) for k, v in runs["off"].items())
    log = [json.loads(ln) for ln in (tmp_path / "noisy" / "metrics.jsonl").read_text().splitlines()]
    assert all(rec["gate_target"] > 0 for rec in log)
    assert all("gate_target" not in json.loads(ln)
               for ln in (tmp_path / "model.gate_target_weight" / "metrics.jsonl").read_text().splitlines())
