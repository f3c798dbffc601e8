"""Image files of the dataset: encodings, written atomically, read back with checks.

=============  ======================================  =========================================
folder         PNG                                     meaning
=============  ======================================  =========================================
``rgb/``       8-bit RGB                               unlit vertex colours
``instance/``  16-bit grey (uint16)                    instance id per pixel, 0 = nothing hit
``semantic/``  8-bit grey (uint8)                      class id of the dataset's label set,
                                                       ``IGNORE_INDEX`` (255) = void / nothing hit
``depth/``     16-bit grey (uint16)                    planar z-depth in units of ``DEPTH_SCALE``
                                                       metres (millimetres), 0 = nothing hit
=============  ======================================  =========================================
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from viewseg.scenes.ply import atomic_write

#: Metres per unit of a depth PNG (millimetres, as Semantic-NeRF and nerfstudio's default). Stored in metadata.
DEPTH_SCALE = 0.001
#: Largest depth a uint16 PNG can hold at DEPTH_SCALE (65.535 m); deeper pixels are clipped to it.
MAX_DEPTH_M = 65535 * DEPTH_SCALE


class ImageFileError(ValueError):
    """A dataset image is missing or unreadable, or has the wrong size or type (the message names the file)."""


def _write_png(path: Path, img: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ImageFileError(f"{path}: PNG encoding failed")
    with atomic_write(path) as f:
        f.write(buf.tobytes())


def write_rgb(path: str | Path, rgb: np.ndarray) -> None:
    """(H, W, 3) uint8 RGB -> 8-bit PNG."""
    _write_png(Path(path), cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2BGR))


def write_label16(path: str | Path, ids: np.ndarray) -> None:
    """(H, W) integer ids in 0..65535 -> 16-bit PNG (instance ids)."""
    ids = np.asarray(ids)
    if ids.size and (ids.min() < 0 or ids.max() > 65535):
        raise ValueError(f"{path}: ids must fit in 16 bits, got range {ids.min()}..{ids.max()}")
    _write_png(Path(path), ids.astype(np.uint16))


def write_label8(path: str | Path, ids: np.ndarray) -> None:
    """(H, W) integer ids in 0..255 -> 8-bit PNG (class ids; 255 = ignore)."""
    ids = np.asarray(ids)
    if ids.size and (ids.min() < 0 or ids.max() > 255):
        raise ValueError(f"{path}: class ids must fit in 8 bits, got range {ids.min()}..{ids.max()}")
    _write_png(Path(path), ids.astype(np.uint8))


def depth_to_uint16(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) float metres (0 = nothing hit) -> uint16 units of DEPTH_SCALE, rounded, clipped to 65535."""
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0, posinf=0.0)
    return np.clip(np.rint(d / DEPTH_SCALE), 0, 65535).astype(np.uint16)


def write_depth(path: str | Path, depth_m: np.ndarray) -> None:
    """(H, W) float32 planar depth in metres -> 16-bit PNG in millimetres."""
    _write_png(Path(path), depth_to_uint16(depth_m))


def write_npy(path: str | Path, arr: np.ndarray) -> None:
    """Any array -> ``.npy``, atomically (float depth)."""
    with atomic_write(Path(path)) as f:
        np.save(f, arr, allow_pickle=False)


def _read(path: Path, flags: int, expect_dtype, expect_ndim: int, shape: tuple[int, int] | None) -> np.ndarray:
    if not path.is_file():
        raise ImageFileError(f"{path}: file not found")
    img = cv2.imread(str(path), flags)
    if img is None:
        raise ImageFileError(f"{path}: not a readable image")
    if img.dtype != expect_dtype or img.ndim != expect_ndim:
        raise ImageFileError(f"{path}: expected a {np.dtype(expect_dtype).name} image with {expect_ndim} dims, "
                             f"got {img.dtype.name} with shape {img.shape}")
    if shape is not None and img.shape[:2] != tuple(shape):
        raise ImageFileError(f"{path}: expected {shape[1]}x{shape[0]} pixels, got {img.shape[1]}x{img.shape[0]}")
    return img


def read_rgb(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """8-bit PNG -> (H, W, 3) uint8 RGB. ``shape`` = (H, W) to check."""
    return cv2.cvtColor(_read(Path(path), cv2.IMREAD_COLOR, np.uint8, 3, shape), cv2.COLOR_BGR2RGB)


def read_label16(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """16-bit PNG -> (H, W) uint16 ids."""
    return _read(Path(path), cv2.IMREAD_UNCHANGED, np.uint16, 2, shape)


def read_label8(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """8-bit PNG -> (H, W) uint8 class ids."""
    return _read(Path(path), cv2.IMREAD_UNCHANGED, np.uint8, 2, shape)


def read_depth(path: str | Path, shape: tuple[int, int] | None = None, scale: float = DEPTH_SCALE) -> np.ndarray:
    """16-bit depth PNG -> (H, W) float32 metres (0 = nothing hit); ``scale`` from the dataset's metadata."""
    return (_read(Path(path), cv2.IMREAD_UNCHANGED, np.uint16, 2, shape).astype(np.float32) * np.float32(scale))
