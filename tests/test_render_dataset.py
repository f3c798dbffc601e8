"""viewseg-render's dataset writer: layout, encodings, resume after a kill, bad input, exports, CLI."""

import hashlib
import json
import shutil

import numpy as np
import killpoints
import pytest

from viewseg.labelmaps import get_label_set, instance_to_class_table
from viewseg.data import images
from viewseg.render.cli import main as render_main
from viewseg.data.writer import DatasetError
from viewseg.render.dataset import RenderConfig, render_scene
from viewseg.scenes.errors import SceneFormatError
from viewseg.scenes.replica_io import SEMANTIC_INFO_JSON, read_semantic_info
from viewseg.core.camera import Intrinsics, c2w_gl_to_opencv
from viewseg.trajectories.circle import CircleConfig
from viewseg.data.layout import pairs_from_json
from viewseg.trajectories.pairs import PairConfig

SMALL = dict(width=96, height=72, circle=CircleConfig(num_views=10), pairs=PairConfig())


def tree_hashes(root):
    return {str(p.relative_to(root)): hashlib.sha1(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def rendered(tiny_scene_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "scene"
    cfg = RenderConfig(label_set="nyu13", float_depth=True, semantic_nerf=True, **SMALL)
    result = render_scene(tiny_scene_dir, out, cfg, progress=False)
    return out, cfg, result


def test_layout_and_metadata(rendered):
    out, cfg, result = rendered
    assert result.state == "complete" and result.num_views == 10 and result.rendered == 10
    for d in ("rgb", "instance", "semantic", "depth"):
        assert sorted(p.name for p in (out / d).iterdir()) == [f"{i:06d}.png" for i in range(10)]
    assert len(list((out / "depth_float").glob("*.npy"))) == 10
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["state"] == "complete" and manifest["label_set"] == "nyu13"
    assert manifest["depth_scale"] == 0.001 and manifest["ignore_index"] == 255
    assert manifest["versions"]["renderer"] == "pyrender-egl" and manifest["versions"]["pyrender"]
    cams = json.loads((out / "cameras.json").read_text())
    assert Intrinsics.from_dict(cams["intrinsics"]) == cfg.intrinsics()
    assert "Z-up" in cams["world"] and cams["camera_axes"].startswith("opencv")
    assert (out / "contact_sheet.png").stat().st_size > 1000
    assert not list(out.rglob("*.tmp*"))  # no temp file left over


def test_encodings_agree_with_each_other(rendered, tiny_scene_dir):
    out, cfg, _ = rendered
    info = read_semantic_info(tiny_scene_dir / "habitat" / "info_semantic.json")
    table = instance_to_class_table(info, get_label_set("nyu13"))
    for i in (0, 5):
        n = f"{i:06d}"
        inst = images.read_label16(out / "instance" / f"{n}.png", (72, 96))
        sem = images.read_label8(out / "semantic" / f"{n}.png", (72, 96))
        np.testing.assert_array_equal(sem, table[inst])
        depth_png = images.read_depth(out / "depth" / f"{n}.png")
        depth_f = np.load(out / "depth_float" / f"{n}.npy")
        assert np.abs(depth_png - depth_f).max() <= 0.0005 + 1e-6  # millimetre rounding
        assert ((depth_f > 0) == (inst > 0)).all()  # 0 = no hit in both
        assert images.read_rgb(out / "rgb" / f"{n}.png").shape == (72, 96, 3)


def test_pairs_follow_the_rules(rendered):
    out, cfg, result = rendered
    pairs = pairs_from_json((out / "pairs.json").read_text())
    assert len(pairs) == result.num_pairs > 0
    for p in pairs:
        assert len(p.sources) == 4 and p.target not in p.sources
        assert min(p.overlaps) >= 0.10 and min(p.translations) > 0.5 and min(p.rotations_deg) >= 30.0


def test_nerfstudio_transforms(rendered):
    out, cfg, _ = rendered
    tf = json.loads((out / "transforms.json").read_text())
    cams = json.loads((out / "cameras.json").read_text())
    assert (tf["w"], tf["h"]) == (96, 72) and tf["fl_x"] == cfg.intrinsics().fx
    for f, c in zip(tf["frames"], cams["frames"]):
        assert (out / f["file_path"]).exists() and (out / f["depth_file_path"]).exists()
        np.testing.assert_allclose(c2w_gl_to_opencv(np.array(f["transform_matrix"])), c["c2w_opencv"], atol=1e-12)


def test_semantic_nerf_layout(rendered):
    out, _, _ = rendered
    sn = out / "semantic_nerf"
    sem = images.read_label8(out / "semantic" / "000003.png")
    sn_sem = images.read_label8(sn / "semantic_class" / "semantic_class_3.png")
    np.testing.assert_array_equal(sn_sem, np.where(sem == 255, 0, sem))  # nyu13 is 1-based: 0 = void
    traj = np.loadtxt(sn / "traj_w_c.txt").reshape(-1, 4, 4)
    cams = json.loads((out / "cameras.json").read_text())
    np.testing.assert_allclose(traj, [f["c2w_opencv"] for f in cams["frames"]], atol=1e-7)
    assert (sn / "rgb" / "rgb_9.png").read_bytes() == (out / "rgb" / "000009.png").read_bytes()


def test_killed_and_resumed_render_gives_the_same_files(tiny_scene_dir, tmp_path):
    from viewseg.render import make_renderer

    cfg = RenderConfig(label_set="nyu40", **SMALL)
    whole = render_scene(tiny_scene_dir, tmp_path / "whole", cfg, progress=False)
    with make_renderer("pyrender") as inner:
        with pytest.raises(KeyboardInterrupt):
            render_scene(tiny_scene_dir, tmp_path / "resumed", cfg, renderer=killpoints.DyingRenderer(inner, 4), progress=False)
    state = json.loads((tmp_path / "resumed" / "manifest.json").read_text())["state"]
    assert state == "rendering" and len(list((tmp_path / "resumed" / "rgb").iterdir())) == 4
    again = render_scene(tiny_scene_dir, tmp_path / "resumed", cfg, progress=False)
    assert again.rendered == 6 and whole.rendered == 10
    assert tree_hashes(tmp_path / "resumed") == tree_hashes(tmp_path / "whole")
    assert render_scene(tiny_scene_dir, tmp_path / "resumed", cfg, progress=False).rendered == 0  # complete: skip


def test_other_settings_in_the_same_folder_are_refused(tiny_scene_dir, rendered):
    out, cfg, _ = rendered
    with pytest.raises(DatasetError, match="other settings"):
        render_scene(tiny_scene_dir, out, RenderConfig(label_set="nyu40", **SMALL), progress=False)


def test_a_moved_scene_folder_with_the_same_content_is_the_same_render(tiny_scene_dir, rendered, tmp_path):
    """The manifest records the scene folder's path and a digest of its files: the same files at another path
    (a moved or copied scene, e.g. a copied benchmark folder) resume the render as complete, and its manifest then
    names the new path; other settings, or other content at either path, are still refused."""
    out = tmp_path / "render"
    shutil.copytree(rendered[0], out)  # this test rewrites the manifest: not the module's render
    cfg = rendered[1]
    moved = tmp_path / "elsewhere" / tiny_scene_dir.name
    shutil.copytree(tiny_scene_dir, moved)
    before = tree_hashes(out)
    assert render_scene(moved, out, cfg, progress=False).rendered == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["settings"]["source"] == str(moved.resolve())  # where its scene is now; no other file changed
    assert {k: v for k, v in tree_hashes(out).items() if k != "manifest.json"} == \
        {k: v for k, v in before.items() if k != "manifest.json"}
    with pytest.raises(DatasetError, match="other settings"):
        render_scene(moved, out, RenderConfig(label_set="nyu40", **SMALL), progress=False)
    third = tmp_path / "third" / tiny_scene_dir.name
    shutil.copytree(tiny_scene_dir, third)
    info = third / SEMANTIC_INFO_JSON  # a file the render reads (RENDER_INPUTS), still valid JSON
    info.write_bytes(info.read_bytes() + b"\n")
    with pytest.raises(DatasetError, match="other settings"):  # another path and content: not this render
        render_scene(third, out, cfg, progress=False)
    info = moved / SEMANTIC_INFO_JSON
    info.write_bytes(info.read_bytes() + b"\n")
    with pytest.raises(DatasetError, match="other content of the scene folder"):  # its recorded path, changed
        render_scene(moved, out, cfg, progress=False)


def test_bad_input_leaves_nothing_behind(tiny_scene_dir, tmp_path):
    (tmp_path / "empty_scene").mkdir()
    with pytest.raises(SceneFormatError, match="empty_scene"):
        render_scene(tmp_path / "empty_scene", tmp_path / "o1", RenderConfig(**SMALL), progress=False)
    with pytest.raises(ValueError, match="nyu99"):
        render_scene(tiny_scene_dir, tmp_path / "o2", RenderConfig(label_set="nyu99", **SMALL), progress=False)
    too_high = RenderConfig(width=96, height=72, circle=CircleConfig(num_views=10, height=20.0))
    with pytest.raises(ValueError, match="no free point"):
        render_scene(tiny_scene_dir, tmp_path / "o3", too_high, progress=False)
    assert not any((tmp_path / f"o{i}").exists() for i in (1, 2, 3))


def test_cli_help_and_sharded_parallel_run(tiny_scenes_dir, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        render_main(["--help"])
    assert e.value.code == 0
    assert "--shard" in capsys.readouterr().out
    args = ["--out", str(tmp_path / "ds"), "--width", "64", "--height", "48", "--views", "8", "--workers", "2"]
    assert render_main([str(tiny_scenes_dir), *args, "--shard", "1/2"]) == 0
    names = sorted(p.name for p in tiny_scenes_dir.iterdir() if p.is_dir())
    assert sorted(p.name for p in (tmp_path / "ds").iterdir() if p.is_dir()) == [names[1]]
    assert render_main([str(tiny_scenes_dir), *args]) == 0  # the other shard; the done one is skipped
    assert sorted(p.name for p in (tmp_path / "ds").iterdir() if p.is_dir()) == names
    with pytest.raises(SystemExit, match="not a scene folder"):
        render_main([str(tmp_path / "nothing"), "--out", str(tmp_path / "x")])
