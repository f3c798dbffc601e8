"""PLY meshes (Replica's ``mesh.ply`` and ``habitat/mesh_semantic.ply``, as :class:`viewseg.core.mesh.Mesh`) and
point clouds, through plyfile.

Reading (:func:`read_mesh`): plyfile parses the header and the data; a binary face element is read with plyfile's
fixed-stride path (``known_list_len``, memory-mapped), with the corner count of face 0, and plyfile checks that
every face has it. What is accepted (anything else raises :class:`~viewseg.core.io.FileFormatError` naming the
file and the problem):

- ``format`` ``binary_little_endian``, ``binary_big_endian`` or ``ascii``, version ``1.0``.
- ``element vertex`` with ``x y z`` (float or double), optional ``nx ny nz`` (all three or none),
  ``red green blue`` (uchar, required), optional ``alpha`` (uchar); other scalar vertex properties are skipped.
- ``element face`` with ``property list <uchar|ushort|int|...> <int|uint|...> vertex_indices`` (or
  ``vertex_index``); every face has 3 corners or every face has 4 (a mixed mesh is an error: this reader never
  triangulates); optional scalar ``object_id`` of any integer type; other scalar face properties are skipped.
- Any other element (scalar or list properties) anywhere in the file is skipped.
- The data must end where the header's counts say: bytes after the last element (binary), or lines after the
  last row other than blank ones (ASCII), are an error (a header that declares fewer faces than the file holds
  would otherwise drop the rest silently).

Checked: missing file, not a PLY / malformed header, data shorter than the header says, trailing data, a size
that does not fit the header's counts (a wrong vertex or face count: the message gives what the header declares,
what the file holds and which count would fit), vertex index out of range (names the face), non-finite vertex
position (names the vertex), 0 vertices or 0 faces, corner counts other than 3 or 4, mixed corner counts (names
the face).

Writing (:func:`write_mesh`, :func:`write_vertex_ply`): the header is plyfile's, the data one fixed-stride
little-endian block per element; atomic (:func:`viewseg.core.io.atomic_write`). :func:`write_mesh` writes
exactly Replica's layout: position, normal, colour[, alpha] as ``float``/``uchar``, faces as
``list uchar int vertex_indices``[, ``int object_id``].
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Sequence

import numpy as np
from plyfile import PlyData, PlyElement, PlyElementParseError, PlyHeaderParseError, PlyListProperty, PlyProperty

from .io import FileFormatError, atomic_write
from .mesh import Mesh, vertex_normals

_FACE_LIST_NAMES = ("vertex_indices", "vertex_index")
#: The header must end within this many bytes (Replica's are ~300 bytes).
_MAX_HEADER_BYTES = 1 << 20


# ----------------------------------------------------------------------------------------------- header


def _parse_header(f: BinaryIO, path: Path) -> PlyData:
    """plyfile's header parse, with our messages; leaves ``f`` at the first data byte."""
    head = f.read(_MAX_HEADER_BYTES)
    f.seek(0)
    lines = head.split(b"\n")
    if lines[0].rstrip(b"\r") != b"ply":
        raise FileFormatError(path, "not a PLY file (first line is not 'ply')")
    if not any(line.rstrip(b"\r") == b"end_header" for line in lines[1:-1]):
        where = "file ends" if len(head) < _MAX_HEADER_BYTES else f"the first {_MAX_HEADER_BYTES} bytes end"
        raise FileFormatError(path, f"bad PLY header: {where} before an 'end_header' line")
    try:
        # plyfile has no public header-only reader; _parse_header is what PlyData.read itself calls first.
        return PlyData._parse_header(f)
    except PlyHeaderParseError as e:
        text = lines[e.line - 1].strip().decode("ascii", "replace") if e.line and e.line <= len(lines) else ""
        raise FileFormatError(path, f"bad PLY header: line {e.line} ({text!r}): {e.message}") from None
    except UnicodeDecodeError:
        raise FileFormatError(path, "bad PLY header: not ASCII text") from None
    except ValueError as e:  # e.g. two elements or properties of the same name
        raise FileFormatError(path, f"bad PLY header: {e}") from None


@dataclass
class _Layout:
    """Where the mesh's data sits in the vertex and face elements."""

    vertex: PlyElement
    face: PlyElement
    has_normals: bool
    has_alpha: bool
    indices: PlyListProperty
    has_object_id: bool


def _prop(element: PlyElement, name: str) -> PlyProperty | None:
    return next((p for p in element.properties if p.name == name), None)


def _element(header: PlyData, name: str) -> PlyElement | None:
    return next((e for e in header.elements if e.name == name), None)


def _check_layout(header: PlyData, path: Path) -> _Layout:
    vertex, face = _element(header, "vertex"), _element(header, "face")
    if vertex is None:
        raise FileFormatError(path, "bad PLY header: no 'element vertex'")
    if face is None:
        raise FileFormatError(path, "bad PLY header: no 'element face'")
    for p in vertex.properties:
        if isinstance(p, PlyListProperty):
            raise FileFormatError(path, f"vertex property {p.name!r} is a list; vertex lists are not supported")
    for name in ("x", "y", "z"):
        p = _prop(vertex, name)
        if p is None:
            raise FileFormatError(path, f"vertex element has no {name!r} property")
        if p.val_dtype[0] != "f":
            raise FileFormatError(path, f"vertex property {name!r} must be float or double")
    normals = [_prop(vertex, n) for n in ("nx", "ny", "nz")]
    if any(normals) and not all(normals):
        raise FileFormatError(path, "vertex element has only some of nx, ny, nz")
    for name in ("red", "green", "blue", "alpha"):
        p = _prop(vertex, name)
        if p is None and name != "alpha":
            raise FileFormatError(path, f"vertex element has no {name!r} colour property")
        if p is not None and p.val_dtype != "u1":
            raise FileFormatError(path, f"vertex colour property {name!r} must be uchar")
    lists = [p for p in face.properties if isinstance(p, PlyListProperty)]
    indices = [p for p in lists if p.name in _FACE_LIST_NAMES]
    if len(indices) != 1:
        raise FileFormatError(
            path, "face element needs exactly one list property 'vertex_indices' (or 'vertex_index')"
        )
    if indices[0].val_dtype[0] not in "iu":
        raise FileFormatError(path, f"face list {indices[0].name!r} must hold integers")
    if len(lists) > 1:
        others = ", ".join(p.name for p in lists if p is not indices[0])
        raise FileFormatError(path, f"face element has extra list properties ({others}); not supported")
    object_id = _prop(face, "object_id")
    if object_id is not None and object_id.val_dtype[0] not in "iu":
        raise FileFormatError(path, "face property 'object_id' must be an integer type (int, uint, short, ushort)")
    if vertex.count == 0:
        raise FileFormatError(path, "empty mesh: 0 vertices")
    if face.count == 0:
        raise FileFormatError(path, "empty mesh: 0 faces")
    return _Layout(vertex, face, all(normals), _prop(vertex, "alpha") is not None, indices[0], object_id is not None)


# ----------------------------------------------------------------------------------------------- data


@dataclass
class _FaceStride:
    """A binary face element read with a fixed stride: where it starts and where each face's corner count is."""

    start: int  # file offset of face 0
    stride: int  # bytes per face with ``corners`` corners
    count_offset: int  # offset of the corner count inside a face record
    count_dtype: np.dtype
    corners: int  # face 0's corner count
    data_start: int  # file offset of the first data byte (the end of the header)


def _corner_problem(k: int, i: int, m: int) -> str:
    """The message for face ``i`` having ``m`` corners when face 0 has ``k``."""
    if m in (3, 4) and k in (3, 4):
        return (f"mixed triangles and quads (face 0 has {k} corners, face {i} has {m}); "
                "all faces must have the same corner count")
    return f"face {i} has {m} corners; only triangles (3) or quads (4) are supported"


def _check_corner_counts(counts: np.ndarray, path: Path) -> None:
    """All faces must have the corner count of face 0, and that count must be 3 or 4."""
    if counts.size == 0:
        return
    k = int(counts[0])
    if k not in (3, 4):
        raise FileFormatError(path, _corner_problem(k, 0, k))
    bad = np.flatnonzero(counts != k)
    if bad.size:
        raise FileFormatError(path, _corner_problem(k, int(bad[0]), int(counts[bad[0]])))


def _face_stride(f: BinaryIO, header: PlyData, layout: _Layout, path: Path) -> _FaceStride | None:
    """Peek at face 0's corner count; None when the faces cannot be read with a fixed stride (ASCII, or an
    element with list properties before the faces, whose size is unknown until read)."""
    if header.text:
        return None
    order = header.byte_order
    start, size = f.tell(), os.fstat(f.fileno()).st_size
    data_start = start
    for element in header.elements:
        if element is layout.face:
            break
        if any(isinstance(p, PlyListProperty) for p in element.properties):
            return None
        nbytes = element.count * np.dtype(element.dtype(order)).itemsize
        if start + nbytes > size:  # a file cut short, or a header declaring more rows than there are
            problem = _size_problem(header, layout, data_start, size, 0, require_fit=True)
            raise FileFormatError(path, problem or f"truncated file: {element.count} {element.name!r} rows need "
                                                   f"{nbytes} bytes, only {size - start} left")
        start += nbytes
    count_offset = 0
    for p in layout.face.properties:
        if p is layout.indices:
            break
        count_offset += np.dtype(p.dtype(order)).itemsize
    count_dtype = np.dtype(layout.indices.list_dtype(order)[0])
    f.seek(start + count_offset)
    head = f.read(count_dtype.itemsize)
    if len(head) < count_dtype.itemsize:
        raise FileFormatError(path, "truncated file: data ends before the first face")
    corners = int(np.frombuffer(head, count_dtype)[0])
    if corners not in (3, 4):  # a wrong vertex count in the header also lands here: face 0 starts mid-vertex
        problem = _size_problem(header, layout, data_start, size, corners)
        raise FileFormatError(path, problem or _corner_problem(corners, 0, corners))
    return _FaceStride(start, _face_row_bytes(layout, order, corners), count_offset, count_dtype, corners,
                       data_start)


def _face_row_bytes(layout: _Layout, order: str, corners: int) -> int:
    """Bytes of one binary face record with ``corners`` corners."""
    stride = 0
    for p in layout.face.properties:
        if p is layout.indices:
            count_t, index_t = p.list_dtype(order)
            stride += np.dtype(count_t).itemsize + corners * np.dtype(index_t).itemsize
        else:
            stride += np.dtype(p.dtype(order)).itemsize
    return stride


def _size_problem(header: PlyData, layout: _Layout, data_start: int, size: int, corners: int,
                  require_fit: bool = False) -> str | None:
    """None when the binary data after the header (``size - data_start`` bytes) has the size the header's counts
    give with ``corners`` corners per face (or when that size cannot be known: list properties elsewhere);
    else what the header declares, what the file holds, and which vertex or face count would fit (``corners``
    other than 3 or 4: whichever of 3 and 4 fits). With ``require_fit``, None also when no count fits."""
    order = header.byte_order
    if header.text or any(isinstance(p, PlyListProperty) for e in header.elements if e is not layout.face
                          for p in e.properties):
        return None
    fixed = {e.name: np.dtype(e.dtype(order)).itemsize for e in header.elements if e is not layout.face}
    data, V, F = size - data_start, layout.vertex.count, layout.face.count

    def expected(k: int) -> int:
        return sum(fixed[e.name] * e.count for e in header.elements if e is not layout.face) + F * _face_row_bytes(
            layout, order, k)

    if data == expected(corners):
        return None

    def fits(k: int) -> list[str]:
        vsize, fsize, out = fixed[layout.vertex.name], _face_row_bytes(layout, order, k), []
        for rest, unit, what in ((data - expected(k) + V * vsize, vsize, "vertices"),
                                 (data - expected(k) + F * fsize, fsize, "faces")):
            if rest > 0 and rest % unit == 0:
                out.append(f"{rest // unit} {what}")
        return out

    k = corners if corners in (3, 4) else next((k for k in (4, 3) if fits(k)), 4)
    if require_fit and not fits(k):
        return None
    diff = data - expected(k)
    extra = f"{diff} bytes of trailing data" if diff > 0 else f"{-diff} bytes short"
    hint = f"; that size fits {' or '.join(fits(k))} (a wrong count in the header?)" if fits(k) else ""
    return (f"header and data disagree in size: the header declares {V} vertices ({fixed[layout.vertex.name]} "
            f"bytes each) and {F} faces ({_face_row_bytes(layout, order, k)} bytes each with {k} corners), "
            f"{expected(k)} bytes of data, but the file holds {data} bytes after the header ({extra}){hint}")


def _face_counts_error(f: BinaryIO, fs: _FaceStride, header: PlyData, layout: _Layout,
                       path: Path) -> FileFormatError:
    """The faces did not fit the fixed stride: a file whose size does not fit the header (a wrong count: corner
    counts other than 3 or 4 then are bytes of other records), else the first face whose corner count differs,
    else truncation."""
    num_faces = layout.face.count
    f.seek(fs.start)
    need = num_faces * fs.stride
    buf = f.read(need)
    size = fs.count_dtype.itemsize
    n_full = len(buf) // fs.stride
    rows = np.frombuffer(buf, np.uint8, n_full * fs.stride).reshape(n_full, fs.stride)  # (n_full, stride)
    counts = rows[:, fs.count_offset:fs.count_offset + size].copy().view(fs.count_dtype).reshape(-1)  # (n_full,)
    rest = buf[n_full * fs.stride:]
    if n_full < num_faces and len(rest) >= fs.count_offset + size:  # count of the first partial face
        counts = np.append(counts, np.frombuffer(rest, fs.count_dtype, 1, fs.count_offset))
    if not np.isin(counts, (3, 4)).all():
        problem = _size_problem(header, layout, fs.data_start, os.fstat(f.fileno()).st_size, fs.corners)
        if problem is not None:
            return FileFormatError(path, problem)
    _check_corner_counts(counts.astype(np.int64), path)  # a mixed mesh shows up before the (apparent) truncation
    if n_full < num_faces:
        return FileFormatError(path, f"truncated file: {num_faces} faces need {need} bytes, only {len(buf)} left")
    return FileFormatError(path, "face element does not match its header")


def _element_error(e: PlyElementParseError, path: Path) -> FileFormatError:
    name = e.element.name if e.element is not None else "?"
    row = "" if e.row is None else f", row {e.row}"
    prop = "" if e.prop is None else f", property {e.prop.name!r}"
    if e.message == "early end-of-file":
        count = e.element.count if e.element is not None else "?"
        return FileFormatError(path, f"truncated file: element {name!r} has {count} rows, data ends at row {e.row}")
    if e.message == "malformed input":
        return FileFormatError(path, f"bad ASCII data in element {name!r}{row}{prop}: value is not a number of "
                                     f"the property's type")
    return FileFormatError(path, f"bad data in element {name!r}{row}{prop}: {e.message}")


def _check_ascii_rows(f: BinaryIO, header: PlyData, layout: _Layout, path: Path) -> None:
    """ASCII data is one line per row: other than the header's row count (blank lines aside) is trailing data or
    a truncated file / wrong count (plyfile would stop after the declared rows and drop the rest silently)."""
    lines = [line for line in f.read().split(b"\n") if line.strip()]
    rows = sum(e.count for e in header.elements)
    if len(lines) == rows:
        return
    what = "trailing data" if len(lines) > rows else "truncated file or wrong counts in the header"
    declared = " and ".join(f"{e.count} {e.name!r}" for e in header.elements)
    hint = ""
    if [e.name for e in header.elements] == [layout.vertex.name, layout.face.name]:
        n_fields = len(layout.vertex.properties)
        m = next((k for k, line in enumerate(lines) if len(line.split()) != n_fields), len(lines))
        if 0 < m < len(lines):
            hint = f"; the data looks like {m} vertices and {len(lines) - m} faces (a wrong count in the header?)"
    raise FileFormatError(path, f"{what}: the header declares {declared} rows ({rows} lines of data), the file "
                                f"holds {len(lines)} data lines{hint}")


def _check_binary_end(f: BinaryIO, header: PlyData, layout: _Layout, fs: _FaceStride | None, data_start: int,
                      path: Path) -> None:
    """The binary data read must end the file: bytes after the last element mean a wrong count in the header."""
    end, size = f.tell(), os.fstat(f.fileno()).st_size
    if end >= size:
        return
    problem = None if fs is None else _size_problem(header, layout, data_start, size, fs.corners)
    last = header.elements[-1]
    raise FileFormatError(path, problem or f"{size - end} bytes of trailing data after the last element "
                                           f"({last.count} {last.name!r} rows declared; a wrong count in the header?)")


def _read_data(f: BinaryIO, path: Path, header: PlyData, layout: _Layout, fs: _FaceStride | None) -> PlyData:
    known = {} if fs is None else {layout.face.name: {layout.indices.name: fs.corners}}
    f.seek(0)
    try:
        with warnings.catch_warnings():  # plyfile's ASCII reader warns about empty lists (valid PLY)
            warnings.filterwarnings("ignore", "loadtxt: input contained no data", UserWarning)
            return PlyData.read(f, mmap="c", known_list_len=known)
    except PlyElementParseError as e:
        if fs is not None and e.element is not None and e.element.name == layout.face.name:
            raise _face_counts_error(f, fs, header, layout, path) from None
        raise _element_error(e, path) from None
    except UnicodeDecodeError:
        raise FileFormatError(path, "bad ASCII data: non-ASCII bytes after the header") from None


def _face_indices(face: np.ndarray, layout: _Layout, path: Path) -> np.ndarray:
    """(F, 3|4) int64 from a fixed-stride field, or from plyfile's per-face arrays (ASCII, generic binary)."""
    col = face[layout.indices.name]
    if col.dtype != object:
        return col.astype(np.int64)
    counts = np.fromiter((len(c) for c in col), np.int64, len(col))
    _check_corner_counts(counts, path)
    return np.stack(col).astype(np.int64)


def _build_mesh(vertex: np.ndarray, face: np.ndarray, layout: _Layout, path: Path) -> Mesh:
    vertices = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(np.float32)  # (N, 3)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise FileFormatError(
            path, f"vertex {i} has a non-finite position {vertices[i].tolist()} ({int(bad.sum())} such vertices)"
        )
    normals = None
    if layout.has_normals:
        normals = np.stack([vertex["nx"], vertex["ny"], vertex["nz"]], axis=1).astype(np.float32)  # (N, 3)
    colors = np.stack([vertex["red"], vertex["green"], vertex["blue"]], axis=1).astype(np.uint8)  # (N, 3)
    alpha = vertex["alpha"].astype(np.uint8) if layout.has_alpha else None  # (N,)

    faces = _face_indices(face, layout, path)  # (F, 3|4)
    n = vertices.shape[0]
    bad = ((faces < 0) | (faces >= n)).any(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise FileFormatError(
            path, f"face {i} has vertex index out of range {faces[i].tolist()} but the mesh has {n} vertices "
            f"({int(bad.sum())} such faces)"
        )
    object_ids = face["object_id"].astype(np.int64) if layout.has_object_id else None  # (F,)
    return Mesh(vertices=vertices, colors=colors, faces=faces, normals=normals, alpha=alpha,
                   object_ids=object_ids)


def read_mesh(path: str | os.PathLike) -> Mesh:
    """Read a Replica-style PLY mesh (see the module docstring for what is accepted).

    Returns float32 vertices/normals, uint8 colours/alpha, int64 faces (F, 3|4) and int64 object ids (or None
    when the face element has no ``object_id``).

    Raises:
        FileFormatError: the file is missing, not a PLY, malformed, truncated or inconsistent.
    """
    path = Path(path)
    if not path.exists():
        raise FileFormatError(path, "file not found")
    if not path.is_file():
        raise FileFormatError(path, "not a regular file")
    with open(path, "rb") as f:
        header = _parse_header(f, path)
        data_start = f.tell()
        layout = _check_layout(header, path)
        if header.text:
            _check_ascii_rows(f, header, layout, path)
            f.seek(data_start)
        fs = _face_stride(f, header, layout, path)
        data = _read_data(f, path, header, layout, fs)
        if not header.text:
            _check_binary_end(f, header, layout, fs, data_start, path)
        # np.asarray: plain views of plyfile's (memory-mapped) records; _build_mesh copies what it keeps
        vertex = np.asarray(data[layout.vertex.name].data)
        face = np.asarray(data[layout.face.name].data)
        return _build_mesh(vertex, face, layout, path)


# ----------------------------------------------------------------------------------------------- writing


def _uint8_array(a, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if a.dtype != np.uint8 and (a.dtype.kind not in "iu" or a.min() < 0 or a.max() > 255):
        raise ValueError(f"{name} must be uint8 (integers 0..255), got {a.dtype}")
    return a.astype(np.uint8)


def _checked_faces(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] == 0:
        raise ValueError(f"vertices must be (N, 3) with N > 0, got shape {vertices.shape}")
    if not np.isfinite(vertices).all():
        raise ValueError("vertices contains non-finite values")
    n = vertices.shape[0]
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] not in (3, 4) or faces.shape[0] == 0 or faces.dtype.kind not in "iu":
        raise ValueError(f"faces must be integer (F, 3|4) with F > 0, got {faces.dtype} {faces.shape}")
    if faces.min() < 0 or faces.max() >= n:
        raise ValueError(f"faces has vertex indices outside [0, {n})")
    return vertices, faces


def _checked_object_ids(object_ids, num_faces: int) -> np.ndarray:
    object_ids = np.asarray(object_ids)
    if object_ids.shape != (num_faces,) or object_ids.dtype.kind not in "iu":
        raise ValueError(f"object_ids must be integer ({num_faces},), got {object_ids.dtype} {object_ids.shape}")
    info = np.iinfo(np.int32)
    if object_ids.min() < info.min or object_ids.max() > info.max:
        raise ValueError("object_ids must fit in a 32-bit int")
    return object_ids


def _write(path: str | os.PathLike, elements: Sequence[tuple[PlyElement, np.ndarray]],
           comments: Sequence[str] = ()) -> None:
    """plyfile's binary little-endian header, then each element's fixed-stride records, atomically."""
    header = PlyData([e for e, _ in elements], text=False, byte_order="<", comments=list(comments)).header
    with atomic_write(path) as out:
        out.write(header.encode("ascii") + b"\n")
        for _, records in elements:
            out.write(records.tobytes())


def write_mesh(path: str | os.PathLike, vertices: np.ndarray, colors: np.ndarray, faces: np.ndarray, *,
               normals: np.ndarray | None = None, alpha: np.ndarray | None = None,
               object_ids: np.ndarray | None = None) -> None:
    """Write a mesh the way Replica's files look, atomically.

    Layout: ``format binary_little_endian 1.0``; vertex ``float x y z nx ny nz, uchar red green blue``
    (+ ``uchar alpha`` when ``alpha`` is given); face ``list uchar int vertex_indices`` (+ ``int object_id``
    when ``object_ids`` is given); no comments. Without ``normals``, area-weighted vertex normals are written.

    Raises:
        ValueError: malformed arrays (shapes, dtypes, indices out of range, non-finite vertices).
    """
    vertices, faces = _checked_faces(vertices, faces)
    n, (f, k) = vertices.shape[0], faces.shape
    colors = _uint8_array(colors, (n, 3), "colors")
    alpha = None if alpha is None else _uint8_array(alpha, (n,), "alpha")
    if normals is None:
        normals = vertex_normals(vertices, faces)
    elif np.shape(normals) != (n, 3):
        raise ValueError(f"normals must have shape {(n, 3)}, got {np.shape(normals)}")
    normals = np.asarray(normals)
    object_ids = None if object_ids is None else _checked_object_ids(object_ids, f)

    names = ["x", "y", "z", "nx", "ny", "nz", "red", "green", "blue"] + (["alpha"] if alpha is not None else [])
    vrec = np.empty(n, np.dtype([(c, "<f4") for c in names[:6]] + [(c, "u1") for c in names[6:]]))
    for i, c in enumerate("xyz"):
        vrec[c] = vertices[:, i]
        vrec["n" + c] = normals[:, i]
    for i, c in enumerate(("red", "green", "blue")):
        vrec[c] = colors[:, i]
    if alpha is not None:
        vrec["alpha"] = alpha
    vprops = [PlyProperty(c, "f4") for c in names[:6]] + [PlyProperty(c, "u1") for c in names[6:]]

    ffields = [("n", "u1"), ("vertex_indices", "<i4", (k,))] + ([("object_id", "<i4")] if object_ids is not None
                                                               else [])
    frec = np.empty(f, np.dtype(ffields))
    frec["n"] = k
    frec["vertex_indices"] = faces
    fprops = [PlyListProperty("vertex_indices", "u1", "i4")]
    if object_ids is not None:
        frec["object_id"] = object_ids
        fprops.append(PlyProperty("object_id", "i4"))
    _write(path, [(PlyElement("vertex", vprops, n), vrec), (PlyElement("face", fprops, f), frec)])


def write_vertex_ply(path: str | os.PathLike, vertex: np.ndarray, comments: Sequence[str] = ()) -> None:
    """Write one ``vertex`` element (a point cloud) from a structured array, atomically.

    ``vertex`` is a 1-D structured array of scalar fields (e.g. ``x y z`` float32, ``red green blue`` uint8);
    each field becomes a property, in order, stored little-endian. ``comments`` go after the format line.
    """
    vertex = np.asarray(vertex)
    if vertex.ndim != 1 or vertex.dtype.names is None or any(vertex.dtype[n].shape for n in vertex.dtype.names):
        raise ValueError(f"vertex must be a 1-D structured array of scalar fields, got {vertex.dtype} {vertex.shape}")
    element = PlyElement.describe(vertex, "vertex")
    _write(path, [(element, vertex.astype(element.dtype("<"), copy=False))], comments)
