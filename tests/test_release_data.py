"""The official ViewSeg release's pair data as a dataset source (viewseg.data.release).

Fixtures are written IN THE RELEASE FORMAT (a torch-saved list of plain dicts, PNG images, HDF5 / .npy
semantics and depth) from the project's own tiny rendered dataset, so the release reader can be compared with
the project's reader view by view. PyTorch3D's camera convention is written out independently here (row-vector
world-to-view transform, NDC projection, the rasterizer's pixel centres with +X left, +Y up).
"""

import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from viewseg.core.camera import (
    Intrinsics,
    c2w_opencv_to_pytorch3d,
    intrinsics_from_ndc,
    intrinsics_to_ndc,
    project_points,
    pytorch3d_to_c2w_opencv,
    ray_distance_to_planar_depth,
    unproject,
    pixel_centers,
)
from viewseg.data.images import ImageFileError
from viewseg.data.layout import DatasetFolderError, find_scenes
from viewseg.data.pairs import PairDataset
from viewseg.data.release import ReleaseOptions, is_release_root, load_release_scenes
from viewseg.data.scene import load_scene
from viewseg.data.views import ViewDataset
from viewseg.labelmaps import IGNORE_INDEX, get_label_set

h5py = pytest.importorskip("h5py")


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


# ---------------------------------------------------------------------------------------------- the conversion


def pytorch3d_pixel_centre_ndc(j, i, width, height):
    """NDC (x, y) of the centre of pixel (row i, column j) as PyTorch3D's rasterizer places it: the pixel grid is
    flipped (column 0 is at +X, the left; row 0 at +Y, the top) and ``pix_to_ndc(k, S, S_other) =
    -r + (2 k + 1) r / S`` with ``r = max(S / S_other, 1)`` (the shorter side spans [-1, 1])."""
    def pix_to_ndc(k, S, S_other):
        r = max(S / S_other, 1.0)
        return -r + (2 * k + 1) * r / S

    return pix_to_ndc(width - 1 - j, width, height), pix_to_ndc(height - 1 - i, height, width)


@pytest.mark.parametrize("seed", range(6))
def test_a_world_point_lands_on_the_same_pixel_in_both_conventions(seed):
    rng = np.random.default_rng(seed)
    width, height = [(64, 48), (48, 64), (101, 37), (50, 50), (1024, 768), (37, 90)][seed]
    R, T = random_rotation(rng), rng.normal(size=3) * 2  # PyTorch3D's row-vector world-to-view
    focal = rng.uniform(0.5, 3.0, size=2) if seed % 2 else np.array([rng.uniform(0.5, 3.0)])
    pp = None if seed < 3 else rng.uniform(-0.2, 0.2, size=2)
    fx, fy = focal[0], focal[-1]
    px, py = (0.0, 0.0) if pp is None else pp

    # the release: a point on the ray of pixel (i, j)'s centre, at view depth Z, in PyTorch3D's frames
    i, j = rng.integers(0, height, size=20), rng.integers(0, width, size=20)
    x_ndc, y_ndc = np.transpose([pytorch3d_pixel_centre_ndc(jj, ii, width, height) for ii, jj in zip(i, j)])
    Z = rng.uniform(0.5, 10.0, size=20)
    X_view = np.stack([(x_ndc - px) / fx * Z, (y_ndc - py) / fy * Z, Z], -1)  # x_ndc = fx X / Z + px
    X_world = (X_view - T) @ R.T  # inverts X_view = X_world @ R + T (R orthonormal)
    assert np.allclose(X_world @ R + T, X_view)

    # the project: c2w_opencv and pixel intrinsics, its own projection
    c2w = pytorch3d_to_c2w_opencv(R, T)
    intr = intrinsics_from_ndc(focal, width, height, pp)
    uv, z = project_points(X_world, intr, c2w)
    assert np.allclose(uv, np.stack([j + 0.5, i + 0.5], -1), atol=1e-9)
    assert np.allclose(z, Z)  # PyTorch3D's view z is OpenCV's z

    # any world point: PyTorch3D's continuous NDC projection -> the same pixel position (NDC linear in pixels)
    P = c2w[:3, 3] + rng.normal(size=(50, 3)) + 3 * c2w[:3, 2]
    Xv = P @ R + T
    ndc = np.stack([fx * Xv[:, 0] / Xv[:, 2] + px, fy * Xv[:, 1] / Xv[:, 2] + py], -1)
    # the rasterizer's pixel centres are affine in the index: solve for the fractional (j, i) of each NDC point
    x0, y0 = pytorch3d_pixel_centre_ndc(0, 0, width, height)
    x1, y1 = pytorch3d_pixel_centre_ndc(1, 1, width, height)
    jj, ii = (ndc[:, 0] - x0) / (x1 - x0), (ndc[:, 1] - y0) / (y1 - y0)
    uv2, _ = project_points(P, intr, c2w)
    assert np.allclose(uv2, np.stack([jj + 0.5, ii + 0.5], -1), atol=1e-8)


def test_conversions_round_trip():
    rng = np.random.default_rng(0)
    R = np.stack([random_rotation(rng) for _ in range(5)])
    T = rng.normal(size=(5, 3))
    c2w = pytorch3d_to_c2w_opencv(R, T)  # batched
    assert c2w.shape == (5, 4, 4) and np.allclose(c2w[:, 3], [0, 0, 0, 1])
    R2, T2 = c2w_opencv_to_pytorch3d(c2w)
    assert np.allclose(R2, R) and np.allclose(T2, T)
    intr = Intrinsics(100, 60, 70.0, 80.0, 45.0, 33.0)
    f, p = intrinsics_to_ndc(intr)
    back = intrinsics_from_ndc(f, 100, 60, p)
    assert list(back.to_dict().values()) == pytest.approx(list(intr.to_dict().values()))
    # Hypersim: 1024x768 at 60 deg hfov is f = 886.81 px = 2.3094 NDC (s = 384 px per NDC unit)
    h = intrinsics_from_ndc(886.81 / 384, 1024, 768)
    assert (h.fx, h.fy, h.cx, h.cy) == pytest.approx((886.81, 886.81, 512.0, 384.0))
    with pytest.raises(ValueError, match="focal_length"):
        intrinsics_from_ndc([1.0, 2.0, 3.0], 10, 10)


def test_ray_distance_to_planar_depth_uses_each_axis_focal():
    rng = np.random.default_rng(1)
    intr = Intrinsics(40, 30, 30.0, 45.0, 18.0, 16.5)  # fx != fy, off-centre principal point
    c2w = pytorch3d_to_c2w_opencv(random_rotation(rng), rng.normal(size=3))
    z = rng.uniform(0.5, 5.0, size=(30, 40))
    u, v = pixel_centers(40, 30)
    pts = unproject(np.stack([u, v], -1), z, intr, c2w)  # (H, W, 3)
    distance = np.linalg.norm(pts - c2w[:3, 3], axis=-1)
    distance[0, :3] = np.nan  # Hypersim: no hit
    out = ray_distance_to_planar_depth(distance, intr)
    assert out.dtype == np.float32 and out[0, :3].tolist() == [0, 0, 0]
    assert np.allclose(out[1:], z[1:], rtol=1e-6)


# ---------------------------------------------------------------------------------------------- fixtures


def view_dict(scene, index, c2w, intr, paths, two_focals: bool, meters_per_asset=1.0):
    R, T = c2w_opencv_to_pytorch3d(c2w)
    f, _ = intrinsics_to_ndc(intr)
    return {"R": torch.tensor(R, dtype=torch.float32), "T": torch.tensor(T, dtype=torch.float32),
            "focal_length": torch.tensor(f if two_focals else f[:1], dtype=torch.float32),
            "img_path": paths[0], "sem_path": paths[1], "depth_path": paths[2],
            "camera_idx": index, "scene_id": scene, "meters_per_asset": meters_per_asset}


def write_release(dataset_dir, tiny_dataset_dir, kind: str):
    """The tiny dataset in the release's format: ``kind`` "hypersim" (images under the sibling
    hypersim_renderings/, .hdf5 NYU-40 semantics and ray distances) or "replica" (paths relative to the parent,
    .npy nyu37 ids and planar depth). cameras_train.pt: every pair; cameras_test.pt: the second scene's."""
    data_root = dataset_dir.parent
    image_root = data_root / "hypersim_renderings" if kind == "hypersim" else data_root
    vocab = get_label_set("nyu40" if kind == "hypersim" else "nyu37")
    splits = {"train": [], "test": []}
    for s, folder in enumerate(find_scenes(tiny_dataset_dir)):
        scene = load_scene(folder, vocab)
        views = {}
        for i in range(scene.num_views):
            rgb_src = folder / "rgb" / f"{i:06d}.png"
            _, sem, depth, intr = scene.load_view(i)
            sem = np.where(sem == IGNORE_INDEX, -1, sem)
            rel = Path(f"{kind}_{folder.name}") / "images"
            (image_root / rel).mkdir(parents=True, exist_ok=True)
            shutil.copy(rgb_src, image_root / rel / f"frame.{i:04d}.color.png")
            if kind == "hypersim":
                u, v = pixel_centers(intr.width, intr.height)
                pts = unproject(np.stack([u, v], -1), depth, intr, scene.c2w[i])
                distance = np.linalg.norm(pts - scene.c2w[i][:3, 3], axis=-1).astype(np.float32)
                distance[depth == 0] = np.nan
                sem_rel, depth_rel = rel / f"frame.{i:04d}.semantic.hdf5", rel / f"frame.{i:04d}.depth_meters.hdf5"
                with h5py.File(image_root / sem_rel, "w") as f:
                    f.create_dataset("dataset", data=sem.astype(np.int16))
                with h5py.File(image_root / depth_rel, "w") as f:
                    f.create_dataset("dataset", data=distance)
            else:
                sem_rel, depth_rel = rel / f"{i:06d}_sem.npy", rel / f"{i:06d}_depth.npy"
                np.save(image_root / sem_rel, sem.astype(np.int32))
                np.save(image_root / depth_rel, depth.astype(np.float32))
            paths = (str(rel / f"frame.{i:04d}.color.png"), str(sem_rel), str(depth_rel))
            views[i] = view_dict(folder.name, i, scene.c2w[i], intr, paths, two_focals=kind == "hypersim",
                                 meters_per_asset=0.5)
        for k, p in enumerate(scene.pairs):
            entry = {"source": [views[j] for j in p.sources], "target": [views[p.target]],
                     "pair_id": f"{folder.name}_{k}"}
            splits["train"].append(entry)
            if s == 1:
                splits["test"].append(entry)
    dataset_dir.mkdir(parents=True, exist_ok=True)
    for split, entries in splits.items():
        torch.save(entries, dataset_dir / f"cameras_{split}.pt")
    return dataset_dir


@pytest.fixture(scope="module")
def hypersim_dir(tiny_dataset_dir, tmp_path_factory):
    return write_release(tmp_path_factory.mktemp("release") / "hypersim", tiny_dataset_dir, "hypersim")


@pytest.fixture(scope="module")
def replica_dir(tiny_dataset_dir, tmp_path_factory):
    return write_release(tmp_path_factory.mktemp("release") / "replica", tiny_dataset_dir, "replica")


def assert_same_pairs(a: PairDataset, b: PairDataset, depth_atol: float):
    assert len(a) == len(b) and [s.name for s in a.scenes] == [s.name for s in b.scenes]
    for index in range(len(a)):
        x = a.sample(index, include_full_target=True)
        y = b.sample(index, include_full_target=True)
        assert x.scene == y.scene
        for name in ("src_rgb", "tgt_rgb_full", "tgt_rgb_src", "tgt_uv", "src_uv", "tgt_rgb", "src_ray_rgb"):
            assert torch.equal(getattr(x, name), getattr(y, name)), name
        for name in ("tgt_sem_full", "src_sem_full", "tgt_sem", "src_ray_sem"):
            assert torch.equal(getattr(x, name), getattr(y, name)), name
        for name in ("tgt_depth_full", "src_depth_full", "tgt_depth", "src_ray_depth"):
            assert torch.allclose(getattr(x, name), getattr(y, name), atol=depth_atol, rtol=0), name
        for name in ("src_K", "tgt_K", "src_c2w", "tgt_c2w"):
            assert torch.allclose(getattr(x, name), getattr(y, name), atol=1e-5), name


# ---------------------------------------------------------------------------------------------- the reader


@pytest.mark.parametrize("kind, label_set", [("hypersim", "nyu37"), ("hypersim", "nyu40"), ("replica", "nyu37")])
def test_release_reads_as_the_projects_own_dataset(kind, label_set, hypersim_dir, replica_dir, tiny_dataset_dir):
    root = hypersim_dir if kind == "hypersim" else replica_dir
    assert is_release_root(root) and not is_release_root(tiny_dataset_dir)
    for size in (None, (32, 24)):  # as stored, and resized (intrinsics scaled with the images)
        ours = PairDataset(tiny_dataset_dir, label_set=label_set, image_size=size, rays_per_image=50,
                           source_rays_per_image=10)
        release = PairDataset(root, label_set=label_set, image_size=size, rays_per_image=50,
                              source_rays_per_image=10)
        assert_same_pairs(ours, release, depth_atol=2e-5)
    # the pairs measure translation and rotation like pairs.json (overlap is not in the release)
    p_ours, p_rel = ours.scenes[0].pairs[0], release.scenes[0].pairs[0]
    assert np.allclose(p_ours.translations, p_rel.translations, atol=1e-5)
    assert np.allclose(p_ours.rotations_deg, p_rel.rotations_deg, atol=1e-2)


def test_views_split_file_and_depth_units(hypersim_dir, tiny_dataset_dir):
    ours = ViewDataset(tiny_dataset_dir, None, "nyu37", 64, 48)
    release = ViewDataset(hypersim_dir, None, "nyu37", 64, 48)
    assert len(release) == len(ours) == 24  # each distinct view once
    # the test split holds the second scene only; a cameras_*.pt file as the root decides the split itself
    test = PairDataset(hypersim_dir, release=ReleaseOptions(split="test"), label_set="nyu37")
    direct = PairDataset(hypersim_dir / "cameras_test.pt", label_set="nyu37")
    second = find_scenes(tiny_dataset_dir)[1].name
    assert [s.name for s in test.scenes] == [s.name for s in direct.scenes] == [second]
    with pytest.raises(DatasetFolderError, match="cameras_val.pt: no such split file"):
        PairDataset(hypersim_dir, release=ReleaseOptions(split="val"))
    # depth in asset units: times meters_per_asset (0.5 in the fixture)
    ls = get_label_set("nyu37")
    metres = load_release_scenes(hypersim_dir, None, ls)[0].load_view(0).depth
    asset = load_release_scenes(hypersim_dir, None, ls, ReleaseOptions(depth_units="asset"))[0].load_view(0).depth
    assert np.allclose(asset, 0.5 * metres, atol=1e-6) and metres.max() > 0


def one_view_release(folder, sem=None, depth=None, focal=(1.5, 2.0), pp=(0.1, -0.05), size=(40, 30)):
    """A one-pair release in ``folder`` whose views are one hand-made view."""
    folder.mkdir(parents=True)
    W, H = size
    from viewseg.core.io import write_png

    write_png(folder / "a.png", np.full((H, W, 3), 77, np.uint8))
    with h5py.File(folder / "a.semantic.hdf5", "w") as f:
        f.create_dataset("dataset", data=np.zeros((H, W), np.int16) if sem is None else sem)
    with h5py.File(folder / "a.depth.hdf5", "w") as f:
        f.create_dataset("dataset", data=np.ones((H, W), np.float32) if depth is None else depth)
    view = {"R": torch.eye(3), "T": torch.tensor([0.0, 0.0, 1.0]), "focal_length": torch.tensor(focal),
            "principal_point": torch.tensor(pp), "img_path": "a.png", "sem_path": "a.semantic.hdf5",
            "depth_path": "a.depth.hdf5", "camera_idx": 0, "scene_id": "s0", "meters_per_asset": 1.0}
    torch.save([{"source": [view], "target": [view], "pair_id": 0}], folder / "cameras_train.pt")
    return folder


def test_hypersim_labels_follow_the_releases_rule_and_depth_its_own_intrinsics(tmp_path):
    ids = np.array([-1, 0, 1, 2, 22, 36, 37, 38, 39, 40], np.int16)
    sem = np.resize(ids, (30, 40))
    rng = np.random.default_rng(2)
    distance = rng.uniform(1.0, 4.0, size=(30, 40)).astype(np.float32)
    folder = one_view_release(tmp_path / "h", sem=sem, depth=distance)
    view = load_release_scenes(folder, None, get_label_set("nyu37"))[0].load_view(0)
    official = sem.astype(np.int64) - 1  # the release's reader: id - 1; 37, 38, 39 and negatives ignored
    official[(official >= 37) | (official < 0)] = IGNORE_INDEX
    assert np.array_equal(view.semantic, official)
    intr = view.intrinsics  # focal (1.5, 2.0), principal point (0.1, -0.05) NDC at 40x30: s = 15 px per unit
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == pytest.approx((22.5, 30.0, 20 - 1.5, 15 + 0.75))
    u, v = pixel_centers(40, 30)
    ray = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], -1)
    assert np.allclose(view.depth, distance / np.linalg.norm(ray, axis=-1), rtol=1e-6)
    with pytest.raises(DatasetFolderError, match="replica"):  # Replica's own ids are not reachable from NYU-40
        load_release_scenes(folder, None, get_label_set("replica"))


# ---------------------------------------------------------------------------------------------- bad files


def _touch(path):
    Path(path).touch()
    return "the pickled code ran"


class _Payload:
    """Unpickling this calls _touch (a stand-in for any code a pickle can run)."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return _touch, (str(self.path),)


def test_a_pickled_object_is_refused_and_its_code_never_runs(tmp_path, hypersim_dir):
    probe = tmp_path / "probe"
    pickle.loads(pickle.dumps(_Payload(probe)))
    assert probe.exists()  # the payload is live: plain unpickling runs it
    folder, marker = tmp_path / "evil", tmp_path / "marker"
    folder.mkdir()
    entries = torch.load(hypersim_dir / "cameras_train.pt", weights_only=True)
    entries[0]["extra"] = _Payload(marker)
    torch.save(entries, folder / "cameras_train.pt")
    with pytest.raises(DatasetFolderError) as e:
        PairDataset(folder)
    msg = str(e.value)
    assert str(folder / "cameras_train.pt") in msg and "_touch" in msg and "never runs code" in msg
    assert "False" not in msg and "weights_only" not in msg  # no hint to unpickle code
    assert not marker.exists()
    (folder / "cameras_train.pt").write_bytes(b"not a torch file")
    with pytest.raises(DatasetFolderError, match="not a file written by torch.save"):
        PairDataset(folder)


def test_a_missing_file_names_the_entry_and_the_path(tmp_path, hypersim_dir):
    entries = torch.load(hypersim_dir / "cameras_train.pt", weights_only=True)
    entries[1] = {**entries[1], "target": [{**entries[1]["target"][0], "img_path": "nowhere/frame.png"}]}
    folder = tmp_path / "missing"
    folder.mkdir()
    torch.save(entries, folder / "cameras_train.pt")
    image_root = hypersim_dir.parent / "hypersim_renderings"
    ds = PairDataset(folder, release=ReleaseOptions(image_root=str(image_root)), label_set="nyu37")
    ds.sample(0)
    with pytest.raises(ImageFileError) as e:
        ds.sample(1)
    msg = str(e.value)
    assert "entry 1" in msg and "target view" in msg and "nowhere/frame.png" in msg and str(image_root) in msg
    with pytest.raises(DatasetFolderError, match="data.release_image_root"):  # the auto search finds no image
        PairDataset(folder)
    entries[2]["source"][0] = {**entries[2]["source"][0], "R": torch.ones(3, 3)}
    torch.save(entries, folder / "cameras_train.pt")
    with pytest.raises(DatasetFolderError, match="entry 2 source view 0: R is not a rotation"):
        PairDataset(folder, release=ReleaseOptions(image_root=str(image_root)))


# ---------------------------------------------------------------------------------------------- end to end


def test_training_and_evaluation_run_on_release_data(tmp_path, hypersim_dir, tiny_dataset_dir):
    import json

    from viewseg.eval.cli import main as eval_main
    from viewseg.train.cli import main as train_main

    run = tmp_path / "run"
    assert train_main(["--data", str(hypersim_dir), "--out", str(run), "--preset", "cpu-tiny", "--steps", "2",
                       "--set", "cpu_threads=1", "--set", "data.label_set=nyu37", "--set", "model.num_classes=37",
                       "--set", "optim.preview_every=0", "--no-progress"]) == 0
    out = tmp_path / "eval"
    assert eval_main([str(run), str(hypersim_dir), "--max-pairs", "2", "--out", str(out), "--device", "cpu",
                      "--no-progress", "--save-predictions", str(tmp_path / "pred")]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["num_pairs"] == 2 and metrics["label_set"] == "nyu37"
    second = find_scenes(tiny_dataset_dir)[1].name  # evaluation reads the test split: the second scene only
    preds = json.loads((tmp_path / "pred" / "predictions.json").read_text())["predictions"]
    assert {p["scene"] for p in preds} == {second}
