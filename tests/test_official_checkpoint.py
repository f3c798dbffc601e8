"""Released ViewSeg checkpoints: the key mapping, forward equality with a functional re-assembly of the official
modules, clear errors for tensors that do not fit, and viewseg-convert-official -> load / fine-tune / evaluate.

The synthetic "official" state dict below is written from the public module structure (detectron2's ResNet with
the deeplab stem and DeepLabV3PlusHead, the official SemanticRadianceFieldRenderer and PixelNeRF ResnetFC), not
from this project's modules, so a wrong rename or shape in viewseg.model.official shows up here.
"""

import argparse
import json
import pickle

import pytest
import torch
import torch.nn.functional as F

from viewseg.model.official import (OfficialCheckpointError, convert_official_state, official_state_dict,
                                    released_model_config)
from viewseg.model.registry import build_method, load_method
from viewseg.train.official_cli import main as convert_main

BB, HEAD = "scene_encoder.model.backbone.", "scene_encoder.model.sem_seg_head."
STAGES = {2: (3, 64), 3: (4, 128), 4: (6, 256), 5: (3, 512)}  # blocks, bottleneck width
CLASSES, HIDDEN, D_IN, LATENT, BLOCKS, COMBINE = 37, 128, 66, 256, 5, 3


def official_shapes() -> dict[str, tuple]:
    """Name -> shape of every tensor of the official renderer's state dict (decoder norms as FrozenBN: no
    num_batches_tracked)."""
    s: dict[str, tuple] = {}

    def conv(name, cout, cin, k, norm=True, frozen=False):
        s[f"{name}.weight"] = (cout, cin, k, k)
        if norm:
            for p in ("weight", "bias", "running_mean", "running_var"):
                s[f"{name}.norm.{p}"] = (cout,)
            if not frozen:
                s[f"{name}.norm.num_batches_tracked"] = ()

    def lin(name, cout, cin):
        s[f"{name}.weight"], s[f"{name}.bias"] = (cout, cin), (cout,)

    conv(BB + "stem.conv1", 64, 3, 3), conv(BB + "stem.conv2", 64, 64, 3), conv(BB + "stem.conv3", 128, 64, 3)
    cin = 128
    for stage, (n, width) in STAGES.items():
        for b in range(n):
            p = f"{BB}res{stage}.{b}."
            if b == 0:
                conv(p + "shortcut", 4 * width, cin, 1)
            conv(p + "conv1", width, cin if b == 0 else 4 * width, 1)
            conv(p + "conv2", width, width, 3)
            conv(p + "conv3", 4 * width, width, 1)
        cin = 4 * width
    dec = HEAD + "decoder."
    conv(dec + "res2.project_conv", 48, 256, 1, frozen=True)
    conv(dec + "res2.fuse_conv.0", 256, 48 + 256, 3, frozen=True)
    conv(dec + "res2.fuse_conv.1", 256, 256, 3, frozen=True)
    for i, k in enumerate((1, 3, 3, 3)):
        conv(f"{dec}res5.project_conv.convs.{i}", 256, 2048, k, frozen=True)
    s[dec + "res5.project_conv.convs.4.1.weight"] = (256, 2048, 1, 1)  # image pooling: conv with bias, no norm
    s[dec + "res5.project_conv.convs.4.1.bias"] = (256,)
    conv(dec + "res5.project_conv.project", 256, 5 * 256, 1, frozen=True)
    s[HEAD + "predictor.weight"], s[HEAD + "predictor.bias"] = (150, 256, 1, 1), (150,)
    for pas in ("coarse", "fine"):
        f = f"_implicit_function.{pas}."
        s[f + "harmonic_embedding_xyz._frequencies"], s[f + "harmonic_embedding_dir._frequencies"] = (10,), (4,)
        lin(f + "mlp_xyz.lin_in", HIDDEN, D_IN)
        for i in range(COMBINE):
            lin(f"{f}mlp_xyz.lin_z.{i}", HIDDEN, LATENT)
        for i in range(BLOCKS):
            for branch in ("blocks", "semantic_blocks"):
                for fc in ("fc_0", "fc_1"):
                    lin(f"{f}mlp_xyz.{branch}.{i}.{fc}", HIDDEN, HIDDEN)
        lin(f + "mlp_xyz.lin_out", 4, HIDDEN), lin(f + "mlp_xyz.lin_out_semantic", CLASSES, HIDDEN)
        lin(f + "intermediate_linear", 256, 256), lin(f + "density_layer", 1, 256)
        lin(f + "color_layer.0", 128, 256 + 27), lin(f + "color_layer.2", 3, 128)
        s[f"_renderer.{pas}.raysampler._grid_raysampler._xy_grid"] = (768, 1024, 2)
    s["harmonic_embedding_xyz._frequencies"], s["harmonic_embedding_dir._frequencies"] = (6,), (4,)
    for i in range(8):  # the renderer's own NeRF MLP (39 input channels, skip at layer 5)
        lin(f"mlp_xyz.mlp.{i}.0", 256, 39 if i == 0 else 256 + 39 if i == 5 else 256)
    lin("intermediate_linear", 256, 256), lin("density_layer", 1, 256)
    lin("color_layer.0", 128, 256 + 27), lin("color_layer.2", 3, 128)
    return s


def random_official_state(seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    out = {}
    for name, shape in official_shapes().items():
        if name.endswith("num_batches_tracked"):
            out[name] = torch.tensor(1234, dtype=torch.long)
        elif name.endswith("running_var") or name.endswith("norm.weight"):
            out[name] = 0.5 + torch.rand(shape, generator=g)
        elif len(shape) >= 2:
            out[name] = torch.randn(shape, generator=g) / (torch.tensor(shape[1:]).prod().float().sqrt())
        else:
            out[name] = 0.1 * torch.randn(shape, generator=g)
    return out


@pytest.fixture(scope="module")
def official():
    return random_official_state()


@pytest.fixture(scope="module")
def converted(official):
    return convert_official_state(official, "synthetic.pth")


@pytest.fixture(scope="module")
def model(converted):
    m = build_method("viewseg", converted.config)
    m.load_state_dict(converted.state)  # strict
    return m.eval()


# ------------------------------------------------------------------------------------------------ the mapping

SPOT = {  # official key -> project key, written by hand from the two module structures
    BB + "stem.conv2.norm.running_var": "encoder.encoder.stem.bn2.running_var",
    BB + "res5.2.conv2.weight": "encoder.encoder.res5.2.conv2.weight",
    BB + "res3.0.shortcut.norm.bias": "encoder.encoder.res3.0.downsample.1.bias",
    BB + "res2.0.shortcut.weight": "encoder.encoder.res2.0.downsample.0.weight",
    BB + "res4.5.conv3.norm.weight": "encoder.encoder.res4.5.bn3.weight",
    HEAD + "decoder.res5.project_conv.convs.4.1.bias": "encoder.decoder.res5.project_conv.convs.4.1.bias",
    HEAD + "decoder.res2.fuse_conv.1.norm.running_mean": "encoder.decoder.res2.fuse_conv.1.norm.running_mean",
    "_implicit_function.fine.mlp_xyz.blocks.4.fc_1.weight": "mlp_fine.rgb_head.1.fc_1.weight",
    "_implicit_function.coarse.mlp_xyz.semantic_blocks.4.fc_0.bias": "mlp_coarse.sem_head.1.fc_0.bias",
    "_implicit_function.coarse.mlp_xyz.semantic_blocks.3.fc_1.weight": "mlp_coarse.sem_head.0.fc_1.weight",
    "_implicit_function.coarse.mlp_xyz.blocks.1.fc_0.weight": "mlp_coarse.trunk.1.fc_0.weight",
    "_implicit_function.fine.mlp_xyz.lin_z.2.bias": "mlp_fine.lin_z.2.bias",
    "_implicit_function.coarse.mlp_xyz.lin_out.bias": "mlp_coarse.rgb_out.bias",
    "_implicit_function.fine.mlp_xyz.lin_out_semantic.weight": "mlp_fine.sem_out.weight",
}


def test_every_tensor_lands_where_the_mapping_says(official, converted, model):
    mapped = {m.official: m for m in converted.mapped}
    for off, ours in SPOT.items():
        assert mapped[off].project == ours and mapped[off].transform == ""
        torch.testing.assert_close(converted.state[ours], official[off], rtol=0, atol=0)
    for m in converted.mapped:  # every mapped tensor is the official one (lin_in: columns re-signed, below)
        if not m.transform:
            assert torch.equal(converted.state[m.project], official[m.official]), m
    # each official key is mapped or left out with a reason, never both; each project tensor comes from one
    ignored = dict(converted.ignored)
    assert set(mapped) | set(ignored) == set(official) and not set(mapped) & set(ignored)
    projects = [m.project for m in converted.mapped] + converted.filled
    assert sorted(projects) == sorted(model.state_dict())  # each project tensor exactly once
    for key in (HEAD + "predictor.weight", "_implicit_function.fine.mlp_xyz.semantic_blocks.0.fc_0.weight",
                "_renderer.coarse.raysampler._grid_raysampler._xy_grid", "mlp_xyz.mlp.5.0.weight",
                "_implicit_function.coarse.color_layer.0.bias"):
        assert key in ignored
    # FrozenBN norms have no counter: set to 0, everything else copied
    assert converted.filled and all(k.startswith("encoder.decoder.") and k.endswith("num_batches_tracked")
                                    for k in converted.filled)
    assert int(converted.state[converted.filled[0]]) == 0
    assert int(converted.state["encoder.encoder.stem.bn1.num_batches_tracked"]) == 1234


def test_lin_in_columns_change_sign_for_opencv_axes(official, converted):
    off = official["_implicit_function.coarse.mlp_xyz.lin_in.weight"]  # (128, 66)
    ours = converted.state["mlp_coarse.lin_in.weight"]
    flipped = list(range(0, 20)) + [60, 61, 63, 64]  # sin x, sin y (10 freqs each), raw x, y, direction x, y
    kept = list(range(20, 60)) + [62, 65]  # sin z, every cos, raw z, direction z
    torch.testing.assert_close(ours[:, flipped], -off[:, flipped], rtol=0, atol=0)
    torch.testing.assert_close(ours[:, kept], off[:, kept], rtol=0, atol=0)


def test_config_read_off_the_released_shapes(converted):
    c = converted.config
    assert (c.backbone, c.released_quirk, c.num_classes, c.hidden, c.feature_dim) == ("deeplab-r50", True, 37, 128, 256)
    assert (c.n_blocks, c.combine_layer, c.num_freqs, c.use_viewdirs, c.separate_fine_mlp) == (5, 3, 10, True, True)
    assert (c.n_coarse, c.n_fine, c.near, c.far, c.density_activation) == (64, 64, 0.1, 20.0, "relu")


# ----------------------------------------------------------------------------- forward = functional re-assembly


def _conv(sd, name, x, stride=1, dilation=1, relu=True):
    w = sd[name + ".weight"]
    x = F.conv2d(x, w, sd.get(name + ".bias"), stride, dilation * (w.shape[-1] // 2), dilation)
    if name + ".norm.weight" in sd:
        x = F.batch_norm(x, sd[name + ".norm.running_mean"], sd[name + ".norm.running_var"],
                         sd[name + ".norm.weight"], sd[name + ".norm.bias"], training=False, eps=1e-5)
    return F.relu(x) if relu else x


def reference_encoder(sd, images):
    """detectron2's DeepLabV3+ (deeplab stem, multi-grid res5, ASPP 6/12/18, res2 -> 48) in functional calls."""
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    x = _conv(sd, BB + "stem.conv1", (images - mean) / std, stride=2)
    x = F.max_pool2d(_conv(sd, BB + "stem.conv3", _conv(sd, BB + "stem.conv2", x)), 3, 2, 1)
    for stage, (n, _) in STAGES.items():
        for b in range(n):
            p = f"{BB}res{stage}.{b}."
            stride = 2 if b == 0 and stage in (3, 4) else 1
            dilation = (2, 4, 8)[b] if stage == 5 else 1
            y = _conv(sd, p + "conv2", _conv(sd, p + "conv1", x), stride, dilation)
            short = _conv(sd, p + "shortcut", x, stride, relu=False) if b == 0 else x
            x = F.relu(_conv(sd, p + "conv3", y, relu=False) + short)
        if stage == 2:
            res2 = x
    a = HEAD + "decoder.res5.project_conv."
    branches = [_conv(sd, a + "convs.0", x)] + [_conv(sd, f"{a}convs.{i}", x, dilation=d)
                                                for i, d in ((1, 6), (2, 12), (3, 18))]
    pooled = F.relu(F.conv2d(x.mean((2, 3), keepdim=True), sd[a + "convs.4.1.weight"], sd[a + "convs.4.1.bias"]))
    branches.append(pooled.expand_as(branches[0]))
    y = _conv(sd, a + "project", torch.cat(branches, 1))
    low = _conv(sd, HEAD + "decoder.res2.project_conv", res2)
    y = torch.cat([low, F.interpolate(y, size=low.shape[-2:], mode="bilinear", align_corners=False)], 1)
    return _conv(sd, HEAD + "decoder.res2.fuse_conv.1", _conv(sd, HEAD + "decoder.res2.fuse_conv.0", y))


def reference_field(sd, pas, enc_p3d, z):
    """The official SemanticResnetFC forward (the released indentation): lin_in + sum lin_z, mean over views,
    then blocks[-1] / semantic_blocks[-1]; inputs in PyTorch3D's view frame."""
    r = f"_implicit_function.{pas}.mlp_xyz."

    def lin(name, t):
        return F.linear(t, sd[r + name + ".weight"], sd[r + name + ".bias"])

    def block(name, t):
        return t + lin(name + ".fc_1", F.relu(lin(name + ".fc_0", F.relu(t))))

    h = lin("lin_in", enc_p3d) + sum(lin(f"lin_z.{i}", z) for i in range(COMBINE))
    h = h.mean(dim=1)  # over source views
    out = lin("lin_out", F.relu(block(f"blocks.{BLOCKS - 1}", h)))
    sem = lin("lin_out_semantic", F.relu(block(f"semantic_blocks.{BLOCKS - 1}", h)))
    return torch.sigmoid(out[..., :3]), torch.relu(out[..., 3]), sem


def harmonic(x, n=10):
    """PyTorch3D's HarmonicEmbedding + the raw input, as the official field builds it."""
    embed = (x[..., None] * 2.0 ** torch.arange(n)).flatten(-2)
    return torch.cat([embed.sin(), embed.cos(), x], dim=-1)


def test_encoder_equals_functional_reassembly(official, model):
    images = torch.rand(2, 3, 64, 96, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        ours = model.encoder(images)  # (2, 256, 16, 24)
        ref = reference_encoder(official, images)
    assert ours.shape == (2, 256, 16, 24)
    torch.testing.assert_close(ours, ref, rtol=1e-4, atol=1e-4 * float(ref.abs().max()))


@pytest.mark.parametrize("pas", ["coarse", "fine"])
def test_field_equals_official_on_the_same_points(official, model, pas):
    """The same physical points and directions, in OpenCV axes for the converted model and PyTorch3D axes for the
    official weights: same colour, density and logits."""
    g = torch.Generator().manual_seed(2)
    pts_cv = torch.randn(1, 4, 50, 3, generator=g) + torch.tensor([0.0, 0.0, 3.0])  # (B, V, N, 3)
    dirs_cv = F.normalize(torch.randn(1, 4, 50, 3, generator=g), dim=-1)
    z = torch.randn(1, 4, 50, LATENT, generator=g)
    to_p3d = torch.tensor([-1.0, -1.0, 1.0])
    mlp = model.mlp(pas == "fine")
    with torch.no_grad():
        ours = mlp(torch.cat([harmonic(pts_cv), dirs_cv], -1), mlp.latent_terms(z))
        ref = reference_field(official, pas, torch.cat([harmonic(pts_cv * to_p3d), dirs_cv * to_p3d], -1), z)
    for a, b in zip(ours, ref):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


# ------------------------------------------------------------------------------------------------ mismatches


def test_unknown_missing_and_misshapen_keys_are_listed(official):
    bad = dict(official)
    bad[BB + "res6.0.conv1.weight"] = torch.zeros(1)
    del bad[BB + "res4.5.conv3.weight"], bad["_implicit_function.fine.mlp_xyz.lin_z.1.bias"]
    bad["_implicit_function.fine.mlp_xyz.lin_out_semantic.bias"] = torch.zeros(36)
    with pytest.raises(OfficialCheckpointError) as err:
        convert_official_state(bad, "bad.pth")
    msg = str(err.value)
    assert msg.startswith("bad.pth: ") and "\n" not in msg
    assert f"unknown keys 1: {BB}res6.0.conv1.weight" in msg
    assert f"missing keys 2: _implicit_function.fine.mlp_xyz.lin_z.1.bias, {BB}res4.5.conv3.weight" in msg
    assert "wrong-shape keys 1: _implicit_function.fine.mlp_xyz.lin_out_semantic.bias (36,) (expected (37,))" in msg


def test_layout_problems_are_clear():
    with pytest.raises(OfficialCheckpointError, match=r"x.pth: expected the official training checkpoint .*"
                                                      r"got dict with keys \['epoch', 'net'\]"):
        official_state_dict({"net": [1], "epoch": 3}, "x.pth")
    with pytest.raises(OfficialCheckpointError, match="not a ViewSeg .*missing keys"):
        released_model_config({"a": torch.zeros(1)}, "x.pth")
    stripped = official_state_dict({"model": {"module.a": torch.zeros(1)}, "stats": b"..."}, "x.pth")
    assert list(stripped) == ["a"]


# ------------------------------------------------------------------------------------------------------ CLI


@pytest.fixture(scope="module")
def released_file(official, tmp_path_factory):
    """The synthetic state dict saved as the official train_viewseg.py does (DDP prefix, optimizer, pickled
    stats as bytes)."""
    path = tmp_path_factory.mktemp("official") / "checkpoint.pth"
    torch.save({"model": {f"module.{k}": v for k, v in official.items()},
                "optimizer": {"state": {}, "param_groups": [{"lr": 5e-4, "params": [0, 1]}]},
                "stats": pickle.dumps({"epoch": 12})}, path)
    return path


def test_cli_converts_and_the_project_loads_it(released_file, official, tmp_path, capsys):
    out = tmp_path / "official" / "replica.ckpt"
    assert convert_main([str(released_file), str(out), "--width", "64", "--height", "48"]) == 0
    printed = capsys.readouterr().out
    assert "--init-from" in printed and "--set model.backbone=deeplab-r50" in printed
    assert "--set model.released_quirk=true" in printed and "--set model.num_classes=37" in printed
    model, cfg = load_method(out)
    assert cfg["model"]["backbone"] == "deeplab-r50" and cfg["data"]["label_set"] == "nyu37"
    assert (cfg["data"]["width"], cfg["data"]["height"]) == (64, 48)
    torch.testing.assert_close(model.state_dict()["mlp_fine.sem_out.weight"],
                               official["_implicit_function.fine.mlp_xyz.lin_out_semantic.weight"], rtol=0, atol=0)
    assert not list(out.parent.glob(".*.tmp"))  # written through a temporary file, renamed
    assert convert_main([str(released_file), str(out)]) == 2  # exists without --force
    assert "exists; pass --force" in capsys.readouterr().err


def test_cli_fine_tunes_and_evaluates_the_converted_checkpoint(released_file, official, tiny_dataset_dir, tmp_path):
    from viewseg.eval.cli import main as eval_main
    from viewseg.model.checkpoint import load_checkpoint
    from viewseg.train.cli import main as train_main

    ckpt = tmp_path / "official.ckpt"
    assert convert_main([str(released_file), str(ckpt), "--width", "64", "--height", "48"]) == 0
    rep = tmp_path / "rep"
    assert eval_main([str(ckpt), str(tiny_dataset_dir), "--max-pairs", "1", "--width", "16", "--height", "16",
                      "--out", str(rep), "--no-progress", "--device", "cpu"]) == 0
    report = json.loads((rep / "metrics.json").read_text())
    assert report["num_pairs"] == 1 and report["label_set"] == "nyu37"
    run = tmp_path / "ft"
    assert train_main(["--data", str(tiny_dataset_dir), "--out", str(run), "--preset", "cpu-tiny", "--init-from",
                       str(ckpt), "--steps", "1", "--no-progress", "--set", "cpu_threads=1",
                       "--set", "model.backbone=deeplab-r50", "--set", "model.released_quirk=true",
                       "--set", "model.num_classes=37", "--set", "data.label_set=nyu37",
                       "--set", "model.freeze_encoder_bn=true", "--set", "optim.lr=1e-9"]) == 0
    tuned = load_checkpoint(run).model
    torch.testing.assert_close(tuned["encoder.decoder.res2.fuse_conv.0.weight"],
                               official[HEAD + "decoder.res2.fuse_conv.0.weight"], rtol=0, atol=1e-6)


def test_cli_refuses_bad_files_with_one_line(tmp_path, capsys):
    missing = tmp_path / "nope.pth"
    assert convert_main([str(missing), str(tmp_path / "o.ckpt")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"viewseg-convert-official: {missing}: no such file") and err.count("\n") == 1
    evil = tmp_path / "evil.pth"
    torch.save({"model": {}, "stats": argparse.Namespace(epoch=1)}, evil)  # a pickled object: code on load
    assert convert_main([str(evil), str(tmp_path / "o.ckpt")]) == 1
    err = capsys.readouterr().err
    assert f"{evil}: refused" in err and "argparse" in err and err.count("\n") == 1
    assert not (tmp_path / "o.ckpt").exists()
    assert convert_main([str(evil), str(tmp_path / "o.ckpt"), "--width", "50"]) == 2
    assert "multiples of 16" in capsys.readouterr().err


def test_deeplab_backbone_has_no_imagenet_download():
    from viewseg.model import ModelConfig

    from viewseg.model.encoder import SegmentationEncoder, WeightsFileError

    with pytest.raises(ValueError, match="'deeplab-r50' has not"):
        ModelConfig(backbone="deeplab-r50", encoder_weights="imagenet")
    with pytest.raises(WeightsFileError, match="'deeplab-r50' has not"):  # built directly, without a config
        SegmentationEncoder("deeplab-r50", 64, weights="imagenet")


def test_cli_help_explains_each_option():
    from viewseg.train.official_cli import build_parser

    text = build_parser().format_help()
    for option in ("CKPT", "OUT", "--label-set", "--width", "--height", "--force", "weights_only=True"):
        assert option in text
    assert "viewseg-eval runs/official/replica.ckpt" in text  # the example kept as written
