"""viewseg.core.io (atomic writes, JSON, NPY, PNG), core.ply's direct API and the dataset's image encodings."""

from __future__ import annotations

import json
import os

import cv2
import numpy as np
import plyfile
import pytest
from PIL import Image

from viewseg.core import io as core_io
from viewseg.core.io import (
    FileFormatError,
    atomic_write,
    copy_file,
    read_json,
    read_npy,
    read_png,
    write_bytes,
    write_json,
    write_npy,
    write_pil_png,
    write_png,
    write_text,
)
from viewseg.core.mesh import Mesh
from viewseg.core.ply import read_mesh, write_mesh, write_vertex_ply
from viewseg.data import images

# ----------------------------------------------------------------------------------------------- atomic writes


def test_atomic_write_uses_a_temp_file_in_the_folder(tmp_path):
    with atomic_write(tmp_path / "a.bin") as f:
        f.write(b"abc")
        (tmp,) = tmp_path.iterdir()  # only the temporary file exists while writing
        assert tmp.name.startswith(".a.bin.") and tmp.name.endswith(".tmp")
    assert (tmp_path / "a.bin").read_bytes() == b"abc"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]
    assert (tmp_path / "a.bin").stat().st_mode & 0o777 == 0o644


def test_atomic_write_error_leaves_no_file_and_no_temp(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_write(tmp_path / "a.bin") as f:
            f.write(b"half")
            raise RuntimeError("crash")
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_error_keeps_old_content(tmp_path, monkeypatch):
    write_bytes(tmp_path / "a.bin", b"old")

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(core_io.os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space"):
        write_text(tmp_path / "a.bin", "new")
    assert (tmp_path / "a.bin").read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


@pytest.mark.parametrize("link", [False, True])
def test_copy_file(tmp_path, link):
    write_bytes(tmp_path / "src", b"data" * 1000)
    write_bytes(tmp_path / "dst", b"old")
    copy_file(tmp_path / "src", tmp_path / "dst", link=link)
    assert (tmp_path / "dst").read_bytes() == b"data" * 1000
    assert os.path.samefile(tmp_path / "src", tmp_path / "dst") == link  # tmp_path allows hard links
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dst", "src"]


# ----------------------------------------------------------------------------------------------- JSON, NPY


def test_json_bytes_and_round_trip(tmp_path):
    doc = {"b": [1, 2.5, None], "a": {"x": "é"}, "n": -3}
    write_json(tmp_path / "one.json", doc)
    write_json(tmp_path / "two.json", doc, indent=2)
    assert (tmp_path / "one.json").read_bytes() == (json.dumps(doc, indent=1) + "\n").encode()
    assert (tmp_path / "two.json").read_bytes() == (json.dumps(doc, indent=2) + "\n").encode()
    assert read_json(tmp_path / "one.json") == doc == read_json(tmp_path / "two.json")


@pytest.mark.parametrize("content, words", [
    (None, "file not found"),
    (b'{"a": [1, 2,, 3]}', "malformed JSON"),
    (b'{"a": 1', "line 1 column"),
    (b'\xff\xfe{}', "not UTF-8"),
])
def test_read_json_errors_name_the_file(tmp_path, content, words):
    path = tmp_path / "doc.json"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(FileFormatError) as err:
        read_json(path)
    assert str(err.value).startswith(f"{path}: ") and words in str(err.value)
    assert err.value.path == path


def test_npy_round_trip_and_checks(tmp_path):
    arr = np.arange(12, dtype=np.float32).reshape(3, 4)
    write_npy(tmp_path / "a.npy", arr)
    np.testing.assert_array_equal(read_npy(tmp_path / "a.npy", np.float32, (3, 4)), arr)
    with pytest.raises(FileFormatError, match=r"a\.npy: expected dtype float64"):
        read_npy(tmp_path / "a.npy", np.float64)
    with pytest.raises(FileFormatError, match=r"a\.npy: expected shape \(4, 3\)"):
        read_npy(tmp_path / "a.npy", shape=(4, 3))
    (tmp_path / "b.npy").write_bytes(b"not numpy")
    with pytest.raises(FileFormatError, match=r"b\.npy: not a readable \.npy"):
        read_npy(tmp_path / "b.npy")


# ----------------------------------------------------------------------------------------------- PNG


def _rgb(h=5, w=7):
    return np.random.default_rng(0).integers(0, 256, (h, w, 3)).astype(np.uint8)


@pytest.mark.parametrize("kind", ["rgb8", "grey8", "grey16"])
def test_png_round_trip(tmp_path, kind):
    rng = np.random.default_rng(1)
    img, dtype, channels = {
        "rgb8": (_rgb(), np.uint8, 3),
        "grey8": (rng.integers(0, 256, (5, 7)).astype(np.uint8), np.uint8, 1),
        "grey16": (rng.integers(0, 65536, (5, 7)).astype(np.uint16), np.uint16, 1),
    }[kind]
    write_png(tmp_path / "x.png", img)
    back = read_png(tmp_path / "x.png", dtype, channels, shape=(5, 7))
    assert back.dtype == dtype
    np.testing.assert_array_equal(back, img)
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "x.png")), img)  # RGB order on disk


def test_png_bytes_are_opencv_defaults(tmp_path):
    img = _rgb()
    write_png(tmp_path / "x.png", img)
    assert (tmp_path / "x.png").read_bytes() == cv2.imencode(".png", img[..., ::-1].copy())[1].tobytes()


def test_pil_png_is_what_pil_saves(tmp_path):
    im = Image.fromarray(_rgb(40, 30))
    write_pil_png(tmp_path / "a.png", im)
    im.save(tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


@pytest.mark.parametrize("case, words", [
    ("missing", "file not found"),
    ("garbage", "not a readable image"),
    ("wrong_depth", "expected a uint16 image with 1 channel(s), got uint8"),
    ("wrong_channels", "expected a uint8 image with 1 channel(s), got uint8 with 3"),
    ("wrong_size", "expected 8x5 pixels, got 7x5"),
])
def test_bad_png_errors_name_the_file(tmp_path, case, words):
    path = tmp_path / f"{case}.png"
    if case == "garbage":
        path.write_bytes(b"\x89PNG but not really")
    elif case != "missing":
        write_png(path, _rgb() if case == "wrong_channels" else _rgb()[..., 0])
    dtype, shape = (np.uint16, None) if case == "wrong_depth" else (np.uint8, (5, 8) if case == "wrong_size" else None)
    with pytest.raises(FileFormatError) as err:
        read_png(path, dtype, 1, shape)
    assert str(err.value).startswith(f"{path}: ") and words in str(err.value), str(err.value)


def test_write_png_rejects_other_arrays_and_writes_nothing(tmp_path):
    for bad in (np.zeros((4, 4), np.float32), np.zeros((4, 4, 4), np.uint8), np.zeros((4, 4, 3), np.uint16)):
        with pytest.raises(ValueError, match=r"bad\.png: PNG: expected"):
            write_png(tmp_path / "bad.png", bad)
    assert list(tmp_path.iterdir()) == []


def test_dataset_images_encodings(tmp_path):
    depth = np.array([[0.0, 1.2344], [65.6, np.nan]], np.float32)
    images.write_depth(tmp_path / "d.png", depth)
    np.testing.assert_allclose(images.read_depth(tmp_path / "d.png", (2, 2)),
                               [[0, 1.234], [images.MAX_DEPTH_M, 0]], atol=1e-6)
    images.write_label16(tmp_path / "i.png", np.array([[0, 65535]]))
    assert images.read_label16(tmp_path / "i.png").tolist() == [[0, 65535]]
    with pytest.raises(ValueError, match="8 bits"):
        images.write_label8(tmp_path / "s.png", np.array([[256]]))
    with pytest.raises(images.ImageFileError, match=r"i\.png: expected a uint8 image") as err:
        images.read_label8(tmp_path / "i.png")
    assert isinstance(err.value, FileFormatError) and err.value.path == tmp_path / "i.png"


# ----------------------------------------------------------------------------------------------- core.ply


def test_core_ply_mesh_round_trip_and_errors(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    col = np.full((4, 3), 7, np.uint8)
    write_mesh(tmp_path / "m.ply", v, col, np.array([[0, 1, 2, 3]]), object_ids=np.array([9]))
    m = read_mesh(tmp_path / "m.ply")
    assert isinstance(m, Mesh) and m.faces.tolist() == [[0, 1, 2, 3]] and m.object_ids.tolist() == [9]
    np.testing.assert_allclose(m.normals, [[0, 0, 1]] * 4, atol=1e-6)
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\n")
    with pytest.raises(FileFormatError, match=r"bad\.ply: bad PLY header.*end_header") as err:
        read_mesh(tmp_path / "bad.ply")
    assert err.value.path == tmp_path / "bad.ply"


def test_vertex_ply_for_point_clouds(tmp_path):
    rec = np.zeros(3, [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("class", "u1")])
    rec["x"], rec["class"] = [1, 2, 3], [4, 5, 6]
    write_vertex_ply(tmp_path / "c.ply", rec, comments=["a cloud"])
    raw = (tmp_path / "c.ply").read_bytes()
    assert raw.startswith(b"ply\nformat binary_little_endian 1.0\ncomment a cloud\nelement vertex 3\n"
                          b"property float x\nproperty float y\nproperty float z\nproperty uchar red\n"
                          b"property uchar class\nend_header\n")
    assert raw.endswith(rec.tobytes())
    data = plyfile.PlyData.read(str(tmp_path / "c.ply"))
    assert data.comments == ["a cloud"] and data["vertex"]["class"].tolist() == [4, 5, 6]
    with pytest.raises(ValueError, match="structured"):
        write_vertex_ply(tmp_path / "d.ply", np.zeros((3, 3), np.float32))


def test_remove_stale_temp_files(tmp_path):
    from viewseg.core.io import atomic_write, is_temp_file, remove_stale_temp_files

    (tmp_path / "sub").mkdir()
    keep = [tmp_path / "a.png", tmp_path / ".hidden", tmp_path / "sub" / "b.tmp", tmp_path / ".x.tmp"]
    for p in keep:
        p.write_bytes(b"k")
    stale = [tmp_path / ".a.png.k3j_x9Qa.tmp", tmp_path / "sub" / ".000001.npy.AbCdEfGh.tmp"]
    for p in stale:
        p.write_bytes(b"partial")
    # a real temp name, as atomic_write makes it, matches the pattern
    try:
        with atomic_write(tmp_path / "c.json") as f:
            f.write(b"{}")
            live = [p for p in tmp_path.iterdir() if p.name.startswith(".c.json.")]
            assert len(live) == 1 and is_temp_file(live[0])
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert sorted(remove_stale_temp_files(tmp_path)) == sorted(stale)
    assert all(p.exists() for p in keep) and not any(p.exists() for p in stale)
    assert remove_stale_temp_files(tmp_path / "missing") == []
    assert remove_stale_temp_files(tmp_path, recursive=False) == []


def test_file_format_errors_survive_pickling():
    import pickle

    from viewseg.core.io import FileFormatError
    from viewseg.data.images import ImageFileError

    for cls in (FileFormatError, ImageFileError):
        e = pickle.loads(pickle.dumps(cls("a/b.png", "not a readable image")))
        assert type(e) is cls and str(e) == "a/b.png: not a readable image" and e.problem == "not a readable image"


def test_atomic_folder_replaces_whole_or_not_at_all(tmp_path):
    from viewseg.core.io import atomic_folder, is_temp_file, remove_stale_temp_files

    dst = tmp_path / "preds"
    with atomic_folder(dst) as d:
        (d / "a.png").write_bytes(b"1")
        assert not dst.exists()  # nothing visible until it is complete
    assert sorted(p.name for p in dst.iterdir()) == ["a.png"]
    try:
        with atomic_folder(dst) as d:
            (d / "b.png").write_bytes(b"2")
            raise RuntimeError("failed part-way")
    except RuntimeError:
        pass
    assert sorted(p.name for p in dst.iterdir()) == ["a.png"]  # the old folder, as it was
    with atomic_folder(dst) as d:
        (d / "c.png").write_bytes(b"3")
    assert sorted(p.name for p in dst.iterdir()) == ["c.png"]  # replaced as a whole
    assert not [p for p in tmp_path.iterdir() if is_temp_file(p)]
    stale = tmp_path / ".preds.AbCd1234.tmp"  # an atomic_folder of a killed run
    (stale / "x").mkdir(parents=True)
    (stale / "x" / ".y.png.AbCd1234.tmp").write_bytes(b"")
    assert remove_stale_temp_files(tmp_path) == [stale] and not stale.exists() and dst.is_dir()
