"""The training recipe's levers: learning-rate schedule, softplus density, depth loss, frozen encoder batch norm and
the encoder initialised from a 2D segmentation run."""

import dataclasses
import json

import pytest
import torch

from viewseg.core.config import ConfigError
from viewseg.model import ModelConfig, RayOutputs, RenderResult, ViewSeg
from viewseg.model.checkpoint import CheckpointError
from viewseg.model.losses import viewseg_loss
from viewseg.model.mlp import ResnetFC
from viewseg.train.config import OptimConfig, learning_rate, preset, validate
from viewseg.train.trainer import train


def test_learning_rate_warmup_then_cosine_by_hand():
    o = OptimConfig(lr=1.0, steps=12, warmup_steps=4, lr_schedule="cosine", final_lr_ratio=0.2)
    assert [learning_rate(o, s) for s in range(4)] == [0.25, 0.5, 0.75, 1.0]
    assert learning_rate(o, 4) == pytest.approx(1.0)  # start of the cosine: p = 0
    assert learning_rate(o, 8) == pytest.approx(0.2 + 0.8 * 0.5)  # half way: cos(pi / 2) = 0
    assert learning_rate(o, 12) == pytest.approx(0.2) and learning_rate(o, 50) == pytest.approx(0.2)
    lrs = [learning_rate(o, s) for s in range(4, 13)]
    assert all(a >= b for a, b in zip(lrs, lrs[1:]))  # decreasing
    const = OptimConfig(lr=0.5, steps=10)
    assert {learning_rate(const, s) for s in range(10)} == {0.5}


def test_schedule_settings_are_validated():
    cfg = preset("cpu-tiny")
    for bad in ({"warmup_steps": -1}, {"final_lr_ratio": 1.5}, {"lr_schedule": "linear"}):
        c = dataclasses.replace(cfg, optim=dataclasses.replace(cfg.optim, **bad))
        with pytest.raises(ConfigError, match="optim"):
            validate(c)


def test_training_applies_the_schedule(tiny_dataset_dir, tmp_path):
    cfg = preset("cpu-tiny")
    cfg.data.root, cfg.out_dir, cfg.cpu_threads = str(tiny_dataset_dir), str(tmp_path / "run"), 1
    cfg.optim = dataclasses.replace(cfg.optim, steps=3, lr=1e-3, warmup_steps=2, lr_schedule="cosine",
                                    final_lr_ratio=0.5, log_every=1, preview_every=0)
    result = train(cfg, progress=False, log=lambda m: None)
    # logged: the rate each step used; step 2 is the cosine's start (p = 0)
    assert [r["lr"] for r in result.history] == pytest.approx([5e-4, 1e-3, 1e-3])
    cfg.out_dir, cfg.optim.lr_schedule = str(tmp_path / "run2"), "constant"
    cfg.optim.steps, cfg.optim.warmup_steps = 2, 0
    assert [r["lr"] for r in train(cfg, progress=False, log=lambda m: None).history] == [1e-3, 1e-3]


def test_softplus_density_is_positive_where_relu_is_zero():
    torch.manual_seed(0)
    kw = dict(d_in=6, d_latent=4, hidden=8, num_classes=3, trunk_blocks=2, combine_layer=1, n_head_blocks=1)
    relu, soft = ResnetFC(**kw), ResnetFC(**kw, density_activation="softplus")
    soft.load_state_dict(relu.state_dict())
    x, z = torch.randn(1, 2, 50, 6), torch.randn(1, 2, 50, relu.latent_dim)
    _, s_relu, _ = relu(x, z)
    _, s_soft, _ = soft(x, z)
    assert (s_relu == 0).any() and (s_soft > 0).all()
    raw = torch.log(torch.expm1(s_soft))  # softplus^-1
    torch.testing.assert_close(torch.relu(raw), s_relu, atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match="density_activation"):
        ModelConfig(density_activation="exp")


def _ray_outputs(depth: torch.Tensor, num_classes: int = 3) -> RayOutputs:
    b, r = depth.shape
    return RayOutputs(rgb=torch.zeros(b, r, 3), semantic_logits=torch.zeros(b, r, num_classes), depth=depth,
                      weights=torch.zeros(b, r, 2), t_vals=torch.zeros(b, r, 2), acc=torch.zeros(b, r))


def test_depth_loss_by_hand():
    """2 target rays + 1 source ray; the second target ray has no true depth. L1 = (|1-2| + |4-3|) / 2 = 1 per
    pass; with weight 0.5 and two passes the total grows by 1.0 over the depth-free loss."""
    depth = torch.tensor([[1.0, 9.0, 4.0]])
    res = RenderResult(coarse=_ray_outputs(depth), fine=_ray_outputs(depth))
    args = (torch.zeros(1, 2, 3), torch.zeros(1, 2, dtype=torch.long), torch.zeros(1, 1, 3),
            torch.zeros(1, 1, dtype=torch.long))
    plain = viewseg_loss(res, *args)
    with_depth = viewseg_loss(res, *args, depth_weight=0.5, tgt_depth=torch.tensor([[2.0, 0.0]]),
                              src_depth=torch.tensor([[3.0]]))
    assert plain.coarse_depth is None and with_depth.coarse_depth == pytest.approx(1.0)
    assert with_depth.fine_depth == pytest.approx(1.0)
    assert float(with_depth.total - plain.total) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="true depth"):
        viewseg_loss(res, *args, depth_weight=0.5)


def test_frozen_encoder_batch_norm_keeps_its_statistics():
    cfg = ModelConfig(backbone="resnet18", num_classes=5, n_coarse=4, n_fine=0, freeze_encoder_bn=True)
    model = ViewSeg(cfg).train()
    bns = model._encoder_batch_norms()
    assert bns and all(not bn.training for bn in bns) and model.mlp_coarse.training
    assert all(not p.requires_grad for bn in bns for p in bn.parameters())
    before = [bn.running_mean.clone() for bn in bns]
    model.encode(torch.rand(1, 2, 3, 48, 64))
    assert all(torch.equal(a, bn.running_mean) for a, bn in zip(before, bns))
    free = ViewSeg(dataclasses.replace(cfg, freeze_encoder_bn=False)).train()
    free.encode(torch.rand(1, 2, 3, 48, 64))
    assert not all(torch.equal(torch.zeros_like(bn.running_mean), bn.running_mean)
                   for bn in free._encoder_batch_norms())


def test_encoder_initialised_from_a_2d_segmentation_run(tiny_dataset_dir, tmp_path):
    from viewseg.train.cli import main_2d

    seg = tmp_path / "seg2d"
    assert main_2d(["--data", str(tiny_dataset_dir), "--out", str(seg), "--backbone", "resnet18", "--width", "64",
                    "--height", "48", "--batch-size", "2", "--steps", "1", "--no-progress", "--device", "cpu",
                    "--threads", "1"]) == 0
    from viewseg.model.checkpoint import load_checkpoint

    seg_enc = {k[len("encoder."):]: v for k, v in load_checkpoint(seg).model.items() if k.startswith("encoder.")}
    cfg = preset("cpu-tiny")
    cfg.data.root, cfg.out_dir, cfg.cpu_threads = str(tiny_dataset_dir), str(tmp_path / "vs"), 1
    cfg.optim = dataclasses.replace(cfg.optim, steps=0, preview_every=0)
    cfg.init_encoder_from = str(seg)
    logs = []
    result = train(cfg, progress=False, log=logs.append)
    own = result.model.encoder.state_dict()
    assert own.keys() == seg_enc.keys() and all(torch.equal(own[k], seg_enc[k]) for k in own)
    assert any("init-encoder-from" in m for m in logs)
    # another architecture: a clear error naming the checkpoint
    cfg.out_dir = str(tmp_path / "vs34")
    cfg.model = dataclasses.replace(cfg.model, backbone="resnet34")
    with pytest.raises(CheckpointError, match=r"last\.ckpt.*does not fit"):
        train(cfg, progress=False, log=lambda m: None)


def test_semantic_skip_adds_the_views_mean_2d_logits():
    """The fast path (lin_sem stacked into the projected maps) against the per-view reference, and the skip's part of
    the logits against mean_j lin_sem(phi_j) computed directly from the reference's sampled features."""
    from tests.reference.projection import sample_features_reference
    from tests.reference.viewseg_query import query_points_reference
    from tests.test_model import randomise_blocks, source_rig, tiny_config

    torch.manual_seed(0)
    model = ViewSeg(tiny_config(semantic_skip=True)).double().eval()
    randomise_blocks(model)
    for mlp in (model.mlp_coarse, model.mlp_fine):
        assert mlp.latent_dim == 3 * 128 + 5
        torch.nn.init.normal_(mlp.lin_sem.weight, std=0.1)
        torch.nn.init.normal_(mlp.lin_sem.bias, std=0.1)
    K, c2w = source_rig(3, torch.float64)
    feats = model.encode(torch.rand(1, 3, 3, 48, 64, dtype=torch.float64))
    pts = torch.rand(1, 9, 5, 3, dtype=torch.float64) * torch.tensor([4.0, 6.0, 2.5]) - torch.tensor([2.0, -0.5, 0.0])
    vd = torch.nn.functional.normalize(torch.randn(1, 9, 3, dtype=torch.float64), dim=-1)
    z = sample_features_reference(feats.features, pts.reshape(1, 45, 3), K[None], c2w[None], feats.image_size)
    for fine in (False, True):
        mlp = model.mlp(fine)
        fast = model.query_points(feats, K[None], c2w[None], pts, vd, fine=fine)
        ref = query_points_reference(model, feats, K[None], c2w[None], pts, vd, fine=fine)
        for name in ("rgb", "sigma", "semantic_logits"):
            torch.testing.assert_close(getattr(fast, name), getattr(ref, name), atol=1e-9, rtol=1e-9)
        skip = (z @ mlp.lin_sem.weight.t() + mlp.lin_sem.bias).mean(dim=1).reshape(1, 9, 5, 5)  # (B, R, S, K)
        w, b = mlp.lin_sem.weight.clone(), mlp.lin_sem.bias.clone()
        with torch.no_grad():
            mlp.lin_sem.weight.zero_(), mlp.lin_sem.bias.zero_()
        plain = model.query_points(feats, K[None], c2w[None], pts, vd, fine=fine)
        with torch.no_grad():
            mlp.lin_sem.weight.copy_(w), mlp.lin_sem.bias.copy_(b)
        assert skip.abs().max() > 0.05
        torch.testing.assert_close(fast.semantic_logits - plain.semantic_logits, skip, atol=1e-9, rtol=1e-9)
        torch.testing.assert_close(fast.sigma, plain.sigma)  # the skip touches the semantics only
    with pytest.raises(ValueError, match="semantic_skip"):
        ModelConfig(semantic_skip=True, released_quirk=True)


def test_learned_skip_pool_weights_each_view_by_its_gate():
    """semantic_skip_pool=learned: the skip is sum_j softmax_j(skip_gate(h_j)) lin_sem(phi_j), with h_j view j's own
    state after the per-view blocks, computed here block by block; a zero gate is the mean; ViewSeg's fast path
    agrees with the per-view reference; the gate gets a gradient."""
    from tests.reference.projection import sample_features_reference
    from tests.reference.viewseg_query import query_points_reference
    from tests.test_model import randomise_blocks, source_rig, tiny_config

    torch.manual_seed(0)
    f = ResnetFC(d_in=7, d_latent=6, hidden=16, num_classes=5, trunk_blocks=3, combine_layer=2, n_head_blocks=1,
                 semantic_skip=True, semantic_skip_pool="learned").double()
    with torch.no_grad():
        for block in (*f.trunk, *f.sem_head):
            block.fc_1.weight.normal_(std=0.1)  # fc_1 starts at zero: make every block matter
        for p in (f.lin_sem.weight, f.lin_sem.bias, f.skip_gate.weight, f.skip_gate.bias):
            p.normal_(std=0.5)
    x, z = torch.randn(2, 3, 11, 7, dtype=torch.float64), torch.randn(2, 3, 11, 6, dtype=torch.float64)  # (B, V, N, .)
    h = f.lin_in(x)
    for i in range(f.combine_layer):
        h = f.trunk[i](h + f.lin_z[i](z))  # (B, V, N, hidden): each view on its own
    w = torch.softmax(h @ f.skip_gate.weight[0] + f.skip_gate.bias[0], dim=1)  # (B, V, N)
    want = (w[..., None] * (z @ f.lin_sem.weight.t() + f.lin_sem.bias)).sum(dim=1)  # (B, N, K)
    assert (w - 1 / 3).abs().max() > 0.05  # the gate really weighs the views unequally here
    _, sigma, logits = f(x, f.latent_terms(z))
    saved = f.lin_sem.weight.clone(), f.lin_sem.bias.clone()
    with torch.no_grad():
        f.lin_sem.weight.zero_(), f.lin_sem.bias.zero_()
    _, sigma0, plain = f(x, f.latent_terms(z))
    torch.testing.assert_close(logits - plain, want, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(sigma, sigma0)  # the skip and its gate touch the semantics only
    with torch.no_grad():
        f.lin_sem.weight.copy_(saved[0]), f.lin_sem.bias.copy_(saved[1])
        f.skip_gate.weight.zero_(), f.skip_gate.bias.zero_()
    _, _, mean_pooled = f(x, f.latent_terms(z))
    mean = (z @ f.lin_sem.weight.t() + f.lin_sem.bias).mean(dim=1)
    torch.testing.assert_close(mean_pooled - plain, mean, atol=1e-10, rtol=1e-10)

    model = ViewSeg(tiny_config(semantic_skip=True, semantic_skip_pool="learned")).double().eval()
    randomise_blocks(model)
    with torch.no_grad():
        for mlp in (model.mlp_coarse, model.mlp_fine):
            for p in (mlp.lin_sem.weight, mlp.skip_gate.weight):
                p.normal_(std=0.1)
    K, c2w = source_rig(3, torch.float64)
    feats = model.encode(torch.rand(1, 3, 3, 48, 64, dtype=torch.float64))
    pts = torch.rand(1, 9, 5, 3, dtype=torch.float64) * torch.tensor([4.0, 6.0, 2.5]) - torch.tensor([2.0, -0.5, 0.0])
    vd = torch.nn.functional.normalize(torch.randn(1, 9, 3, dtype=torch.float64), dim=-1)
    fast = model.query_points(feats, K[None], c2w[None], pts, vd, fine=True)
    ref = query_points_reference(model, feats, K[None], c2w[None], pts, vd, fine=True)
    torch.testing.assert_close(fast.semantic_logits, ref.semantic_logits, atol=1e-9, rtol=1e-9)
    fast.semantic_logits.square().sum().backward()
    assert model.mlp_fine.skip_gate.weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="semantic_skip_pool"):
        ModelConfig(semantic_skip_pool="learned")  # needs the skip
    with pytest.raises(ValueError, match="semantic_skip_pool"):
        ModelConfig(semantic_skip=True, semantic_skip_pool="max")


def test_init_from_a_mean_pool_run_starts_the_view_gates_at_zero():
    """--init-from a checkpoint without skip gates into a learned-pool model: every tensor loaded, the gates zero (so
    the model computes what the checkpoint did), a message names them; any other missing tensor is still an error."""
    from tests.test_model import checkpoint_of, finetune_into, tiny_config
    from viewseg.model.checkpoint import load_for_finetune

    torch.manual_seed(0)
    src = ViewSeg(tiny_config(semantic_skip=True))
    model = ViewSeg(tiny_config(semantic_skip=True, semantic_skip_pool="learned"))
    gates, logs = finetune_into(src, model, "mlp_fine.skip_gate.weight")
    assert gates == ["mlp_coarse.skip_gate.bias", "mlp_coarse.skip_gate.weight", "mlp_fine.skip_gate.bias",
                     "mlp_fine.skip_gate.weight"]
    assert len(logs) == 1 and "run/last.ckpt" in logs[0] and "mlp_fine.skip_gate.weight" in logs[0]
    partial = {k: v for k, v in src.state_dict().items() if k != "mlp_fine.lin_sem.bias"}
    with pytest.raises(CheckpointError, match=r"missing \['mlp_fine\.lin_sem\.bias'\]"):
        load_for_finetune(model, dataclasses.replace(checkpoint_of(src), model=partial), logs.append)


def test_semantic_skip_initialised_from_the_2d_classifier(tiny_dataset_dir, tmp_path):
    """--init-encoder-from a seg2d run copies its classifier into lin_sem; with one source view the skip's part of
    the logits at points on the rays through pixel centres is then the 2D network's own logits at those pixels (its
    1x1 classifier commutes with bilinear sampling; its upsampling samples pixel centres as the projection does)."""
    from viewseg.eval.evaluate import load_model
    from viewseg.model.checkpoint import load_checkpoint
    from viewseg.train.cli import main_2d

    seg = tmp_path / "seg2d"
    assert main_2d(["--data", str(tiny_dataset_dir), "--out", str(seg), "--backbone", "resnet18", "--width", "64",
                    "--height", "48", "--batch-size", "2", "--steps", "1", "--no-progress", "--device", "cpu",
                    "--threads", "1"]) == 0
    weights = load_checkpoint(seg).model
    cfg = preset("cpu-tiny")
    cfg.data.root, cfg.out_dir, cfg.cpu_threads = str(tiny_dataset_dir), str(tmp_path / "vs"), 1
    cfg.optim = dataclasses.replace(cfg.optim, steps=0, preview_every=0)
    cfg.model = dataclasses.replace(cfg.model, semantic_skip=True)
    cfg.init_encoder_from = str(seg)
    logs = []
    model = train(cfg, progress=False, log=logs.append).model.eval()
    for mlp in (model.mlp_coarse, model.mlp_fine):
        assert torch.equal(mlp.lin_sem.weight, weights["classifier.weight"][:, :, 0, 0])
        assert torch.equal(mlp.lin_sem.bias, weights["classifier.bias"])
    assert any("semantic skip of 2 implicit function(s)" in m for m in logs)

    net, _ = load_model(seg)  # the 2D network, eval mode
    torch.manual_seed(0)
    img = torch.rand(1, 3, 48, 64)
    want = net(img).logits[0]  # (K, 48, 64)
    K = torch.tensor([[[[55.4, 0.0, 32.0], [0.0, 55.4, 24.0], [0.0, 0.0, 1.0]]]])  # (1, 1, 3, 3)
    c2w = torch.eye(4)[None, None]  # (1, 1, 4, 4)
    ij = torch.tensor([[3, 5], [24, 32], [40, 61], [11, 47]])
    u, v, z = ij[:, 1] + 0.5, ij[:, 0] + 0.5, 2.5
    pts = torch.stack([(u - 32.0) / 55.4 * z, (v - 24.0) / 55.4 * z, torch.full_like(u, z)], dim=-1)[None, :, None]
    feats = model.encode(img[None])
    vd = torch.nn.functional.normalize(pts[:, :, 0], dim=-1)
    with_skip = model.query_points(feats, K, c2w, pts, vd).semantic_logits[0, :, 0]  # (4, K)
    with torch.no_grad():
        model.mlp_coarse.lin_sem.weight.zero_(), model.mlp_coarse.lin_sem.bias.zero_()
    without = model.query_points(feats, K, c2w, pts, vd).semantic_logits[0, :, 0]
    torch.testing.assert_close(with_skip - without, want[:, ij[:, 0], ij[:, 1]].t(), atol=1e-4, rtol=1e-4)
    # a checkpoint without a classifier (a ViewSeg run) cannot initialise the skip
    cfg.out_dir, cfg.init_encoder_from = str(tmp_path / "vs2"), str(tmp_path / "vs")
    with pytest.raises(CheckpointError, match="classifier"):
        train(cfg, progress=False, log=lambda m: None)


def test_finetune_preset_is_cpu_quality_with_a_depth_loss(tiny_dataset_dir, tmp_path):
    """cpu-quality-finetune changes only the loss weights and the length, so it fine-tunes a cpu-quality run
    (``--init-from``: the same model, every weight loaded), and its steps train the depth term."""
    base, ft = dataclasses.asdict(preset("cpu-quality")), dataclasses.asdict(preset("cpu-quality-finetune"))
    changed = {(s, k) for s in base if isinstance(base[s], dict) for k in base[s] if base[s][k] != ft[s][k]}
    changed |= {s for s in base if not isinstance(base[s], dict) and base[s] != ft[s]}
    assert changed == {("model", "depth_weight"), ("model", "semantic_weight"), ("optim", "steps"), "preset"}
    assert ft["model"]["depth_weight"] == ft["model"]["semantic_weight"] == 0.3 and ft["optim"]["steps"] == 600

    def run(name, out, steps, init_from=None):
        cfg = preset(name)
        cfg.data = dataclasses.replace(cfg.data, root=str(tiny_dataset_dir), width=64, height=48, rays_per_image=32,
                                       source_rays_per_image=8)
        cfg.out_dir, cfg.cpu_threads = str(tmp_path / out), 1
        cfg.optim = dataclasses.replace(cfg.optim, steps=steps, log_every=1, preview_every=0)
        return train(cfg, init_from=init_from, progress=False, log=lambda m: None).model

    pre = run("cpu-quality", "pre", 1).state_dict()
    loaded = run("cpu-quality-finetune", "ft0", 0, tmp_path / "pre").state_dict()
    assert loaded.keys() == pre.keys() and all(torch.equal(loaded[k], pre[k]) for k in pre)
    run("cpu-quality-finetune", "ft1", 1, tmp_path / "pre")
    record = json.loads((tmp_path / "ft1" / "metrics.jsonl").read_text().splitlines()[0])
    assert record["fine_depth"] > 0 and record["coarse_depth"] > 0
    assert "coarse_depth" not in json.loads((tmp_path / "pre" / "metrics.jsonl").read_text().splitlines()[0])
