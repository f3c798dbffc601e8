"""Files on disk: atomic writes, and JSON, NPY and PNG on top of them.

Every writer here is atomic: the data goes to a temporary file ``.NAME.XXXXXXXX.tmp`` in the destination folder,
is fsync'ed, and replaces ``NAME`` with one ``os.replace``; if anything fails the temporary file is removed and
``NAME`` is left as it was (absent, or its old content). A folder as a whole is not atomic.

Every reader raises :class:`FileFormatError` naming the file and the problem (missing file, malformed content,
wrong shape or type). PNG encodings (:func:`write_png` / :func:`read_png`): 8-bit RGB ``(H, W, 3) uint8``,
8-bit grey ``(H, W) uint8`` and 16-bit grey ``(H, W) uint16``, encoded by OpenCV with its default settings.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, BinaryIO, Iterator

import cv2
import numpy as np


class FileFormatError(ValueError):
    """A file is missing, unreadable or not what was expected; the message is ``"<path>: <problem>"``."""

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):  # picklable (the default would call cls(message)): crosses from worker processes
        return type(self), (self.path, self.problem)


# ----------------------------------------------------------------------------------------------- atomic writes


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for binary writing; move it onto ``path`` only on success.

    The temporary file lives in the destination folder (so ``os.replace`` is atomic), is fsync'ed before the
    rename, gets mode 0o644, and is removed if anything raises; the destination is then left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


#: The names :func:`atomic_write` gives its temporary files: ``.NAME.XXXXXXXX.tmp`` (``tempfile.mkstemp``'s 8
#: random characters). A kill between creating one and the rename leaves one behind.
TEMP_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")


def is_temp_file(path: str | os.PathLike) -> bool:
    """Whether ``path``'s name is one of :func:`atomic_write`'s temporary files (never an output)."""
    return bool(TEMP_NAME.match(Path(path).name))


def remove_stale_temp_files(folder: str | os.PathLike, recursive: bool = True) -> list[Path]:
    """Delete the temporary files (and :func:`atomic_folder` folders) an interrupted writer left in ``folder`` and
    its sub-folders; returns them.

    Call it when a job that owns ``folder`` starts or resumes (one writer per folder): any temporary file there
    then belongs to a killed earlier run. Files of other names are never touched.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [p for p in (folder.rglob(".*.tmp") if recursive else folder.glob(".*.tmp")) if is_temp_file(p)]
    found = [p for p in found if not any(q in found for q in p.parents)]  # inside a temporary folder: goes with it
    for p in found:
        if p.is_dir() and not p.is_symlink():  # an atomic_folder's
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
    return found


def output_folder_problem(folder: str | os.PathLike) -> str | None:
    """Why files cannot be written in ``folder`` (created when missing), or None: ``folder`` or a parent of it is
    an existing non-folder, or the nearest existing folder is not writable. The text follows ``"<folder>: "``."""
    folder = Path(folder)
    for p in (folder, *folder.parents):
        if not p.exists():
            continue
        if not p.is_dir():
            return "exists and is not a folder" if p == folder else f"{p} exists and is not a folder"
        if not os.access(p, os.W_OK | os.X_OK):
            return f"{'it' if p == folder else p} is not writable"
        return None
    return None


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary folder ``.NAME.XXXXXXXX.tmp`` beside ``path`` to fill; it becomes ``path`` only on success.

    An existing ``path`` is replaced as a whole (renamed away, then deleted) once the new one is complete; if
    anything raises, the temporary folder is deleted and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        if path.exists():
            old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
            os.replace(path, old / path.name)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """``data`` -> ``path``, atomically."""
    with atomic_write(path) as f:
        f.write(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    """``text`` -> ``path`` as UTF-8 (no newline translation), atomically."""
    write_bytes(path, text.encode("utf-8"))


def copy_file(src: str | os.PathLike, dst: str | os.PathLike, *, link: bool = False) -> None:
    """``dst`` becomes a copy of ``src``, atomically; with ``link`` a hard link when the file system allows.

    A hard link shares the content: writing into one file in place changes the other (our writers replace files,
    so they never do).
    """
    src, dst = Path(src), Path(dst)
    if link:
        fd, tmp = tempfile.mkstemp(dir=dst.parent, prefix=f".{dst.name}.", suffix=".tmp")
        os.close(fd)
        os.unlink(tmp)  # os.link needs a free name; mkstemp only picked one
        try:
            os.link(src, tmp)
        except OSError:
            pass  # another file system, or no hard links there: copy below
        else:
            try:
                os.replace(tmp, dst)
            except BaseException:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
                raise
            return
    with open(src, "rb") as fin, atomic_write(dst) as fout:
        shutil.copyfileobj(fin, fout)


# ----------------------------------------------------------------------------------------------- JSON


def write_json(path: str | os.PathLike, obj: Any, *, indent: int | None = 1) -> None:
    """``json.dumps(obj, indent=indent) + "\\n"`` -> ``path`` (UTF-8), atomically."""
    write_text(path, json.dumps(obj, indent=indent) + "\n")


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file; :class:`FileFormatError` when it is missing, not UTF-8 or malformed."""
    path = Path(path)
    text = _read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise FileFormatError(path, f"malformed JSON: {e.msg} (line {e.lineno} column {e.colno})") from None


def _read_text(path: Path) -> str:
    _check_file(path)
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise FileFormatError(path, f"not UTF-8 text (byte {e.start})") from None


def _check_file(path: Path) -> None:
    if not path.exists():
        raise FileFormatError(path, "file not found")
    if not path.is_file():
        raise FileFormatError(path, "not a regular file")


# ----------------------------------------------------------------------------------------------- NPY


def write_npy(path: str | os.PathLike, arr: np.ndarray) -> None:
    """Any array -> ``.npy`` (no pickles), atomically."""
    with atomic_write(path) as f:
        np.save(f, np.asarray(arr), allow_pickle=False)


def read_npy(path: str | os.PathLike, dtype: np.dtype | str | None = None,
             shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Load a ``.npy`` (no pickles); ``dtype`` / ``shape`` are checked when given."""
    path = Path(path)
    _check_file(path)
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise FileFormatError(path, f"not a readable .npy file ({e})") from None
    if not isinstance(arr, np.ndarray):
        raise FileFormatError(path, "not a .npy file (an .npz archive?)")
    if dtype is not None and arr.dtype != np.dtype(dtype):
        raise FileFormatError(path, f"expected dtype {np.dtype(dtype).name}, got {arr.dtype.name}")
    if shape is not None and arr.shape != tuple(shape):
        raise FileFormatError(path, f"expected shape {tuple(shape)}, got {arr.shape}")
    return arr


# ----------------------------------------------------------------------------------------------- PNG


def _check_png_array(img: np.ndarray) -> str | None:
    """None when ``img`` is one of the PNG encodings of this module, else the problem."""
    if img.dtype == np.uint8 and (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)):
        return None
    if img.dtype == np.uint16 and img.ndim == 2:
        return None
    return f"expected (H, W, 3) uint8 RGB, (H, W) uint8 or (H, W) uint16, got {img.dtype.name} {img.shape}"


def encode_png(img: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3) uint8 RGB, (H, W) uint8 or (H, W) uint16 array (OpenCV, default settings)."""
    img = np.asarray(img)
    problem = _check_png_array(img)
    if problem is not None:
        raise ValueError(f"PNG: {problem}")
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError(f"PNG encoding of a {img.dtype.name} {img.shape} array failed")
    return buf.tobytes()


def write_png(path: str | os.PathLike, img: np.ndarray) -> None:
    """(H, W, 3) uint8 RGB, (H, W) uint8 or (H, W) uint16 -> PNG, atomically; ValueError names the file."""
    try:
        data = encode_png(img)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    write_bytes(path, data)


def write_pil_png(path: str | os.PathLike, image) -> None:
    """A PIL image -> PNG with PIL's encoder and default settings (figures, previews), atomically."""
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    write_bytes(path, buf.getvalue())


def read_png(path: str | os.PathLike, dtype: np.dtype | str, channels: int,
             shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read a PNG as stored and check it: ``channels`` 3 gives (H, W, 3) RGB, 1 gives (H, W).

    ``dtype`` is uint8 or uint16; ``shape`` = (H, W) to check. :class:`FileFormatError` names the file and
    the problem (missing, not an image, other type / channel count / size).
    """
    path = Path(path)
    dtype = np.dtype(dtype)
    _check_file(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FileFormatError(path, "not a readable image")
    got_channels = 1 if img.ndim == 2 else img.shape[2]
    if img.dtype != dtype or got_channels != channels:
        raise FileFormatError(path, f"expected a {dtype.name} image with {channels} channel(s), "
                                    f"got {img.dtype.name} with {got_channels} channel(s), shape {img.shape}")
    if shape is not None and img.shape[:2] != tuple(shape):
        raise FileFormatError(path, f"expected {shape[1]}x{shape[0]} pixels, got {img.shape[1]}x{img.shape[0]}")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB) if channels == 3 else img
