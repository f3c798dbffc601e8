"""Pictures of predictions: paper-layout figures, trajectory GIFs, semantic point clouds (and their CLIs)."""

import argparse
import json

import numpy as np
import pytest
import torch
from PIL import Image

from viewseg.eval import figures as fg
from viewseg.eval.cli import main as eval_main
from viewseg.eval.pointcloud import (
    PLY_VERTEX_DTYPE,
    frustum_bounds,
    grid_points,
    in_view_mask,
    query_field,
    semantic_point_cloud,
    viewing_directions,
    write_point_cloud_ply,
)
from viewseg.eval.video import pick_frames, scene_pairs, trajectory_video
from viewseg.eval.visualize_cli import figures_main, pointcloud_main, video_main
from viewseg.labelmaps import colorize, get_label_set
from viewseg.core.camera import Intrinsics, project_points

from tests.reference.viewseg_query import query_points_reference


@pytest.fixture(scope="module")
def model_and_data(tiny_run, tiny_dataset_dir):
    from viewseg.eval.evaluate import eval_dataset, load_model

    from viewseg.model.checkpoint import resolve_checkpoint

    model, cfg = load_model(resolve_checkpoint(tiny_run), "cpu")
    return model, eval_dataset(tiny_dataset_dir, cfg, size=(32, 16))  # small renders: 512 rays per image


def _example(h=12, w=16, v=4, seed=0):
    rng = np.random.default_rng(seed)
    src = rng.integers(0, 256, (v, h, w, 3), dtype=np.uint8)
    tgt = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    pred = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    sem_t = rng.choice([1, 2, 5, 255], (h, w))
    sem_p = rng.choice([1, 3, 5], (h, w))
    depth_t = rng.uniform(0.3, 8.0, (h, w)).astype(np.float32)
    depth_t[0, 0] = 0.0  # no hit
    depth_p = rng.uniform(0.3, 8.0, (h, w)).astype(np.float32)
    return src, tgt, sem_t, depth_t, pred, sem_p, depth_p


def test_log_depth_colormap_ends_ticks_and_no_hit():
    c = fg.log_depth_colormap(np.array([0.0, 0.05, 0.1, 1.0, 20.0, 50.0]))
    assert (c[0] == 0).all()  # no hit: black
    assert (c[1] == c[2]).all() and (c[4] == c[5]).all()  # clipped at both ends
    # room depths get distinct colours, and equal ratios are equal steps: 0.5 and 1 m differ like 5 and 10 m
    room = fg.log_depth_colormap(np.array([0.5, 1.0, 2.0, 4.0, 6.0]))
    assert len({tuple(x) for x in room}) == 5
    from matplotlib import colormaps
    t = (np.log(2.0) - np.log(0.1)) / (np.log(20.0) - np.log(0.1))
    assert np.abs(fg.log_depth_colormap(np.array([2.0]))[0].astype(int)
                  - np.round(np.array(colormaps["turbo"](t)[:3]) * 255)).max() <= 1


def test_paper_figure_layout_panels_and_legends():
    ls = get_label_set("nyu40")
    src, tgt, sem_t, depth_t, pred, sem_p, depth_p = _example()
    scale = 3
    img = fg.paper_figure(src, tgt, sem_t, depth_t, pred, sem_p, depth_p, ls, scale=scale)
    lay = fg.figure_layout(4, 16, 12, scale)
    assert img.size[0] == lay.width == 2 * fg.MARGIN + 10 * 16 * scale + 7 * fg.PANEL_GAP + 2 * fg.GROUP_GAP
    assert lay.titles[4:] == ("target RGB", "true semantics", "true depth", "predicted RGB",
                              "predicted semantics", "predicted depth")
    a = np.asarray(img)
    for k, expected in enumerate([*src, tgt, colorize(sem_t, ls), fg.log_depth_colormap(depth_t), pred,
                                  colorize(sem_p, ls), fg.log_depth_colormap(depth_p)]):
        left, top, right, bottom = lay.box(k)
        panel = a[top:bottom, left:right]
        assert panel.shape == (12 * scale, 16 * scale, 3)
        assert (panel[::scale, ::scale] == expected).all(), lay.titles[k]  # nearest upscaling of the input
        assert (panel[scale - 1::scale, scale - 1::scale] == expected).all()
    # titles drawn above the panels, legends below them
    assert (a[fg.MARGIN:lay.panels_top, lay.panel_x[4]:lay.panel_x[4] + 16 * scale] < 128).any()
    legend = a[lay.legend_top:]
    turbo_mid = fg.log_depth_colormap(np.array([np.sqrt(0.1 * 20.0)]))[0]
    assert (legend == turbo_mid).all(-1).any()  # the depth colour bar
    for c in fg.classes_present(ls, sem_t, sem_p):
        assert (legend == ls.palette[c]).all(-1).sum() >= 100, c  # a swatch per present class
    assert fg.classes_present(ls, sem_t, sem_p) == [1, 2, 3, 5]
    assert (legend == ls.palette[4]).all(-1).sum() == 0  # absent class: no swatch
    with_header = fg.paper_figure(src, tgt, sem_t, depth_t, None, sem_p, depth_p, ls, scale=1, header="x")
    lay1 = fg.figure_layout(4, 16, 12, 1, header=True)
    box = np.asarray(with_header)[lay1.box(7)[1]:lay1.box(7)[3], lay1.box(7)[0]:lay1.box(7)[2]]
    assert (box == fg.NO_PREDICTION_GREY).all()  # predicted RGB missing: grey
    with pytest.raises(ValueError, match="src_rgb"):
        fg.paper_figure(src[:, :5], tgt, sem_t, depth_t, pred, sem_p, depth_p, ls)


def test_figures_cli_on_saved_predictions(tiny_run, tiny_dataset_dir, tmp_path, capsys):
    from viewseg.data import images
    from viewseg.data.pairs import PairDataset

    pred = tmp_path / "pred"  # predictions at 32x16, below the dataset's 64x48
    assert eval_main([str(tiny_run), str(tiny_dataset_dir), "--max-pairs", "2", "--out", str(tmp_path / "rep"),
                      "--save-predictions", str(pred), "--width", "32", "--height", "16", "--no-progress",
                      "--device", "cpu"]) == 0
    out = tmp_path / "figs"
    assert figures_main([str(pred), str(tiny_dataset_dir), "--out", str(out), "--scale", "2", "--no-progress"]) == 0
    doc = json.loads((pred / "predictions.json").read_text())
    names = sorted(p.name for p in out.glob("*.png"))
    assert names == sorted(fg.figure_name(p["scene"], p["target"]) for p in doc["predictions"]) and len(names) == 2
    p0 = doc["predictions"][0]
    w, h = doc["width"], doc["height"]
    assert (w, h) == (32, 16)
    lay = fg.figure_layout(4, w, h, 2, header=True)
    with Image.open(out / fg.figure_name(p0["scene"], p0["target"])) as im:
        a = np.asarray(im.convert("RGB"))
    assert a.shape[1] == lay.width

    def panel(k):
        left, top, _, _ = lay.box(k)
        return a[top:top + 2 * h:2, left:left + 2 * w:2]

    ds = PairDataset(tiny_dataset_dir, scenes=[p0["scene"]], image_size=(w, h))
    scene = ds.scenes[0]
    for k, view in enumerate([*p0["sources"], p0["target"]]):  # the pair's own views, at the predictions' size
        assert (panel(k) == fg.as_uint8(ds.load_view(scene, view)[0])).all()
    true_sem = ds.load_view(scene, p0["target"])[1]
    assert (panel(5) == colorize(true_sem, ds.label_set)).all()
    assert (panel(7) == images.read_rgb(pred / p0["rgb"])).all()  # predicted RGB = the saved prediction
    assert (panel(8) == colorize(images.read_label8(pred / p0["semantic"]), ds.label_set)).all()
    assert figures_main([str(pred), str(tiny_dataset_dir), "--out", str(tmp_path / "one"), "--max", "1",
                         "--no-progress"]) == 0
    assert len(list((tmp_path / "one").glob("*.png"))) == 1
    capsys.readouterr()
    assert figures_main([str(tmp_path / "nothing"), str(tiny_dataset_dir), "--out", str(out)]) == 1
    assert "predictions.json" in capsys.readouterr().err
    assert figures_main([str(pred), str(tmp_path / "no_data"), "--out", str(out)]) == 1
    assert "no_data" in capsys.readouterr().err


def test_pick_frames():
    assert pick_frames(5, 12) == [0, 1, 2, 3, 4]
    assert pick_frames(10, 3) == [0, 4, 9]  # linspace 0, 4.5, 9 rounded half to even
    assert pick_frames(10, 1) == [0]
    with pytest.raises(ValueError):
        pick_frames(10, 0)


def test_every_cli_option_has_help():
    from viewseg.eval import visualize_cli as cli

    for build in (cli.build_figures_parser, cli.build_video_parser, cli.build_pointcloud_parser):
        parser = build()
        assert parser.description and parser.formatter_class is argparse.ArgumentDefaultsHelpFormatter
        assert all(a.help for a in parser._actions), parser.prog
        assert "--no-progress" in parser.format_help()


def test_trajectory_video_frames(model_and_data, tmp_path):
    model, ds = model_and_data
    scene = ds.scenes[0].name
    pairs = scene_pairs(ds, scene)
    assert len(pairs) >= 3
    res = trajectory_video(model, ds, scene, tmp_path / "v" / "traj.gif", num_frames=3, fps=5, progress=False)
    assert res.frames == 3 and len(res.targets) == 3
    assert res.targets == sorted(res.targets) and len(set(res.targets)) == 3
    assert set(res.targets) <= {t for _, t in pairs}
    for i, t in zip(res.pair_indices, res.targets):
        si, target, _ = ds.items[i]
        assert ds.scenes[si].name == scene and target == t
    with Image.open(res.path) as im:
        assert im.n_frames == 3 and im.info.get("loop") == 0 and im.info.get("duration") == 200
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
    assert frames[0].shape[1] == 4 * ds.width * 8 + 3 * fg.PANEL_GAP  # auto scale: 8 x 32 px = 256 px panels
    assert all((a != b).any() for a, b in zip(frames, frames[1:]))


def test_video_cli(tiny_run, tiny_dataset_dir, tmp_path, capsys):
    scene = sorted(p.name for p in tiny_dataset_dir.iterdir() if p.is_dir())[1]
    out = tmp_path / "cli.gif"
    assert video_main([str(tiny_run), str(tiny_dataset_dir), "--scene", scene, "--out", str(out), "--frames", "2",
                       "--width", "32", "--height", "16", "--scale", "1", "--device", "cpu", "--no-progress"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 2
    assert "2 frames" in capsys.readouterr().out
    assert video_main([str(tmp_path / "nope"), str(tiny_dataset_dir), "--scene", scene, "--out", str(out)]) == 1
    assert "no checkpoint" in capsys.readouterr().err
    assert video_main([str(tiny_run), str(tiny_dataset_dir), "--scene", "missing_scene", "--out", str(out),
                       "--device", "cpu"]) == 1
    assert "missing_scene" in capsys.readouterr().err
    assert video_main([str(tiny_run), str(tiny_dataset_dir), "--scene", scene, "--out", str(out), "--width",
                       "50"]) == 2
    assert "multiple of 16" in capsys.readouterr().err


def test_grid_and_in_view_mask_match_a_plain_loop(model_and_data):
    _, ds = model_and_data
    s = ds.sample(0, epoch=0, include_full_target=False)
    K, c2w = s.src_K.double().numpy(), s.src_c2w.double().numpy()
    bounds = frustum_bounds(K, c2w, ds.source_width, ds.source_height, 0.1, 3.0)
    pts, spacing = grid_points(bounds, 9)
    assert (pts >= bounds[0] - 1e-9).all() and (pts <= bounds[1] + 1e-9).all()
    assert np.isclose(np.ptp(pts, axis=0).max(), 8 * spacing)
    mask = in_view_mask(pts, K, c2w, ds.source_width, ds.source_height, 0.1, 3.0)
    assert 0 < mask.sum() < len(mask)
    intr = [Intrinsics(ds.source_width, ds.source_height, k[0, 0], k[1, 1], k[0, 2], k[1, 2]) for k in K]
    ref = []
    for p in pts:  # the slow, obvious version: one point and one camera at a time
        seen = False
        for ix, pose in zip(intr, c2w):
            uv, z = project_points(p, ix, pose)
            seen |= bool(0.1 <= z <= 3.0 and 0 <= uv[0] <= ds.source_width and 0 <= uv[1] <= ds.source_height)
        ref.append(seen)
    assert (mask == np.array(ref)).all()


def test_chunked_field_query_matches_one_query(model_and_data):
    model, ds = model_and_data
    s = ds.sample(0, epoch=0, include_full_target=False)
    rng = np.random.default_rng(0)
    c = s.src_c2w[:, :3, 3].double().numpy().mean(0)
    pts = c + rng.uniform(-1.5, 1.5, (37, 3))
    dirs = viewing_directions(pts, s.src_c2w.double().numpy())
    assert np.allclose(np.linalg.norm(dirs, axis=-1), 1.0)
    with torch.no_grad():
        feats = model.encode(s.src_rgb[None])
        K, c2w = s.src_K[None], s.src_c2w[None]
        sig_a, log_a = query_field(model, feats, K, c2w, pts, dirs, chunk=5)
        sig_b, log_b = query_field(model, feats, K, c2w, pts, dirs, chunk=1000)
        ref = query_points_reference(model, feats, K, c2w, torch.as_tensor(pts, dtype=torch.float32)[None, :, None],
                                     torch.as_tensor(dirs, dtype=torch.float32)[None], fine=model.cfg.n_fine > 0)
    assert sig_a.shape == (37,) and log_a.shape == (37, model.cfg.num_classes)
    assert np.allclose(sig_a, sig_b, atol=1e-5) and np.allclose(log_a, log_b, atol=1e-5)
    assert np.allclose(sig_a, ref.sigma[0, :, 0].numpy(), atol=1e-4, rtol=1e-4)
    assert np.allclose(log_a, ref.semantic_logits[0, :, 0].numpy(), atol=1e-4, rtol=1e-4)


def test_semantic_point_cloud_and_ply(model_and_data, tmp_path):
    import open3d as o3d
    from plyfile import PlyData

    model, ds = model_and_data
    s = ds.sample(0, epoch=0, include_full_target=False)
    cloud = semantic_point_cloud(model, s, ds.label_set, grid=12, keep_fraction=0.2, max_depth=4.0)
    n = len(cloud.points)
    assert n == int(np.ceil(0.2 * cloud.num_in_view)) and n > 0
    assert cloud.points.dtype == np.float32 and cloud.colors.dtype == np.uint8
    assert (cloud.colors == colorize(cloud.classes, ds.label_set)).all()
    assert (cloud.points >= cloud.bounds[0] - 1e-4).all() and (cloud.points <= cloud.bounds[1] + 1e-4).all()
    K, c2w = s.src_K.double().numpy(), s.src_c2w.double().numpy()
    assert in_view_mask(cloud.points, K, c2w, ds.source_width, ds.source_height, model.cfg.near - 1e-4, 4.0 + 1e-4).all()
    # the densest points were kept: a threshold just below the weakest kept density keeps at least as many
    thr = semantic_point_cloud(model, s, ds.label_set, grid=12, threshold=float(cloud.density.min()) - 1e-6,
                               max_depth=4.0, chunk=97)
    assert len(thr.points) >= n and (thr.density > cloud.density.min() - 1e-6).all()
    path = write_point_cloud_ply(tmp_path / "pc" / "cloud.ply", cloud)
    v = PlyData.read(str(path))["vertex"].data
    assert v.dtype.names == PLY_VERTEX_DTYPE.names and len(v) == n
    xyz = np.stack([v["x"], v["y"], v["z"]], -1)
    rgb = np.stack([v["red"], v["green"], v["blue"]], -1)
    assert (xyz == cloud.points).all() and (rgb == cloud.colors).all()
    assert (v["class"] == cloud.classes).all() and (v["density"] == cloud.density).all()
    assert (rgb == colorize(v["class"], ds.label_set)).all()
    o3 = o3d.io.read_point_cloud(str(path))
    assert len(o3.points) == n
    assert np.allclose(np.asarray(o3.points), cloud.points, atol=1e-5)
    assert np.allclose(np.asarray(o3.colors) * 255, cloud.colors, atol=0.5)


def test_pointcloud_cli(tiny_run, tiny_dataset_dir, tmp_path, capsys):
    scene = sorted(p.name for p in tiny_dataset_dir.iterdir() if p.is_dir())[0]
    out = tmp_path / "cli.ply"
    assert pointcloud_main([str(tiny_run), str(tiny_dataset_dir), "--scene", scene, "--pair", "1", "--out", str(out),
                            "--grid", "10", "--width", "32", "--height", "16", "--device", "cpu",
                            "--no-progress"]) == 0
    from plyfile import PlyData
    assert len(PlyData.read(str(out))["vertex"].data) > 0
    assert "in-view grid points" in capsys.readouterr().out
    assert pointcloud_main([str(tmp_path / "nope"), str(tiny_dataset_dir), "--scene", scene, "--out", str(out)]) == 1
    assert "no checkpoint" in capsys.readouterr().err
    assert pointcloud_main([str(tiny_run), str(tiny_dataset_dir), "--scene", scene, "--pair", "999", "--out",
                            str(out), "--device", "cpu"]) == 2
    assert "--pair 999" in capsys.readouterr().err
