"""Pixel encodings of the dataset's view images; written atomically, read back with checks (:mod:`viewseg.core.io`).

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

import numpy as np

from viewseg.core.io import FileFormatError, read_png, write_png

#: Metres per unit of a depth PNG (millimetres, as Semantic-NeRF and nerfstudio's default). Stored in metadata.
DEPTH_SCALE = 0.001
#: Largest depth a uint16 PNG can hold at DEPTH_SCALE (65.535 m); deeper pixels are clipped to it.
MAX_DEPTH_M = 65535 * DEPTH_SCALE


class ImageFileError(FileFormatError):
    """A dataset image is missing or unreadable, or has the wrong size or type (the message names the file)."""


def write_rgb(path: str | Path, rgb: np.ndarray) -> None:
    """(H, W, 3) RGB (cast to uint8) -> 8-bit PNG."""
    write_png(path, np.ascontiguousarray(rgb, dtype=np.uint8))


def write_label16(path: str | Path, ids: np.ndarray) -> None:
    """(H, W) integer ids in 0..65535 -> 16-bit PNG (instance ids)."""
    ids = np.asarray(ids)
    if ids.size and (ids.min() < 0 or ids.max() > 65535):
        raise ValueError(f"{path}: ids must fit in 16 bits, got range {ids.min()}..{ids.max()}")
    write_png(path, ids.astype(np.uint16))


def write_label8(path: str | Path, ids: np.ndarray) -> None:
    """(H, W) integer ids in 0..255 -> 8-bit PNG (class ids; 255 = ignore)."""
    ids = np.asarray(ids)
    if ids.size and (ids.min() < 0 or ids.max() > 255):
        raise ValueError(f"{path}: class ids must fit in 8 bits, got range {ids.min()}..{ids.max()}")
    write_png(path, ids.astype(np.uint8))


def depth_to_uint16(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) float metres (0 = nothing hit) -> uint16 units of DEPTH_SCALE, rounded, clipped to 65535."""
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0, posinf=0.0)
    return np.clip(np.rint(d / DEPTH_SCALE), 0, 65535).astype(np.uint16)


def write_depth(path: str | Path, depth_m: np.ndarray) -> None:
    """(H, W) float32 planar depth in metres -> 16-bit PNG in millimetres."""
    write_png(path, depth_to_uint16(depth_m))


def _read(path: str | Path, dtype, channels: int, shape: tuple[int, int] | None) -> np.ndarray:
    try:
        return read_png(path, dtype, channels, shape)
    except FileFormatError as e:
        raise ImageFileError(e.path, e.problem) from None


def read_rgb(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """8-bit RGB PNG -> (H, W, 3) uint8 RGB. ``shape`` = (H, W) to check."""
    return _read(path, np.uint8, 3, shape)


def read_label16(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """16-bit PNG -> (H, W) uint16 ids."""
    return _read(path, np.uint16, 1, shape)


def read_label8(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """8-bit PNG -> (H, W) uint8 class ids."""
    return _read(path, np.uint8, 1, shape)


def read_depth(path: str | Path, shape: tuple[int, int] | None = None, scale: float = DEPTH_SCALE) -> np.ndarray:
    """16-bit depth PNG -> (H, W) float32 metres (0 = nothing hit); ``scale`` from the dataset's metadata."""
    return _read(path, np.uint16, 1, shape).astype(np.float32) * np.float32(scale)
