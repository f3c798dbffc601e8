"""PLY reader and writer for Replica meshes (``mesh.ply``, ``habitat/mesh_semantic.ply``).

Fast path: every element is read as one numpy structured array (``np.frombuffer``); there is no Python
loop per vertex or face. A face element is read with a fixed stride that assumes every face has the corner
count of face 0; the per-face counts are then checked, so a mixed mesh is reported, never misread.

What :func:`read_ply` accepts (anything else raises :class:`SceneFormatError` naming the file):

- ``format`` ``binary_little_endian``, ``binary_big_endian`` or ``ascii`` (the version word is not checked).
- ``element vertex`` with ``x y z`` (float or double), optional ``nx ny nz`` (all three or none),
  ``red green blue`` (uchar, required), optional ``alpha`` (uchar); other scalar vertex properties are skipped.
- ``element face`` with ``property list <uchar|ushort|int|...> <int|uint|...> vertex_indices`` (or
  ``vertex_index``); every face has 3 corners or every face has 4 (a mixed mesh is an error: this reader never
  triangulates); optional scalar ``object_id`` of any integer type (int, uint, short, ushort, int32, uint16...);
  other scalar face properties are skipped.
- Any other element (scalar or list properties) anywhere in the file is skipped, in binary too.
- Bytes after the last element are ignored (trailing data is tolerated, as plyfile and habitat-sim do).

Checked: missing file, not a PLY / malformed header, data shorter than the header says, vertex index out of
range (names the face), non-finite vertex position (names the vertex), 0 vertices or 0 faces, corner counts
other than 3 or 4.

:func:`write_ply` writes exactly Replica's layout (binary little-endian, position, normal, colour[, alpha],
``list uchar int vertex_indices``[, ``int object_id``]), atomically.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Iterator

import numpy as np

from .errors import SceneFormatError
from .types import Mesh

#: PLY scalar type name -> numpy type code (byte order added per file).
_PLY_TYPES: dict[str, str] = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4",
    "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}
_FORMATS = {"binary_little_endian": "<", "binary_big_endian": ">", "ascii": "ascii"}
_FACE_LIST_NAMES = ("vertex_indices", "vertex_index")
_MAX_HEADER_LINES = 10_000
_MAX_HEADER_LINE = 4096


# ----------------------------------------------------------------------------------------------- header


@dataclass
class _Property:
    name: str
    type: str  # numpy type code without byte order, e.g. "f4"
    count_type: str | None = None  # list properties only: type of the length prefix

    @property
    def is_list(self) -> bool:
        return self.count_type is not None


@dataclass
class _Element:
    name: str
    count: int
    properties: list[_Property]

    def prop(self, name: str) -> _Property | None:
        return next((p for p in self.properties if p.name == name), None)


@dataclass
class _Header:
    format: str  # "<", ">" or "ascii"
    elements: list[_Element]

    def element(self, name: str) -> _Element | None:
        return next((e for e in self.elements if e.name == name), None)


def _read_header(f: BinaryIO, path: Path) -> _Header:
    """Parse the header; leave ``f`` at the first data byte."""
    first = f.readline(_MAX_HEADER_LINE).rstrip(b"\r\n")
    if first != b"ply":
        raise SceneFormatError(path, "not a PLY file (first line is not 'ply')")
    fmt: str | None = None
    elements: list[_Element] = []
    for lineno in range(2, _MAX_HEADER_LINES):
        raw = f.readline(_MAX_HEADER_LINE)
        if not raw:
            raise SceneFormatError(path, "bad PLY header: file ends before 'end_header'")
        if not raw.endswith(b"\n"):
            raise SceneFormatError(path, f"bad PLY header: line {lineno} is unterminated or too long")
        try:
            line = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise SceneFormatError(path, f"bad PLY header: line {lineno} is not ASCII text") from None
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        key = words[0]
        if key == "end_header":
            break
        if key == "format":
            if len(words) != 3 or words[1] not in _FORMATS:
                raise SceneFormatError(path, f"bad PLY header: unsupported format line {line!r}")
            if fmt is not None:
                raise SceneFormatError(path, "bad PLY header: two 'format' lines")
            fmt = _FORMATS[words[1]]
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise SceneFormatError(path, f"bad PLY header: malformed element line {line!r}")
            if any(e.name == words[1] for e in elements):
                raise SceneFormatError(path, f"bad PLY header: element {words[1]!r} declared twice")
            elements.append(_Element(words[1], int(words[2]), []))
        elif key == "property":
            if not elements:
                raise SceneFormatError(path, f"bad PLY header: property before any element ({line!r})")
            if len(words) == 3 and words[1] in _PLY_TYPES:
                prop = _Property(words[2], _PLY_TYPES[words[1]])
            elif len(words) == 5 and words[1] == "list" and words[2] in _PLY_TYPES and words[3] in _PLY_TYPES:
                if _PLY_TYPES[words[2]][0] not in "iu":
                    raise SceneFormatError(path, f"bad PLY header: list length type must be an integer ({line!r})")
                prop = _Property(words[4], _PLY_TYPES[words[3]], _PLY_TYPES[words[2]])
            else:
                raise SceneFormatError(path, f"bad PLY header: unsupported property line {line!r}")
            element = elements[-1]
            if element.prop(prop.name) is not None:
                raise SceneFormatError(
                    path, f"bad PLY header: property {prop.name!r} of {element.name!r} declared twice"
                )
            element.properties.append(prop)
        else:
            raise SceneFormatError(path, f"bad PLY header: unknown keyword {key!r} on line {lineno}")
    else:
        raise SceneFormatError(path, f"bad PLY header: no 'end_header' in the first {_MAX_HEADER_LINES} lines")
    if fmt is None:
        raise SceneFormatError(path, "bad PLY header: no 'format' line")
    return _Header(fmt, elements)


@dataclass
class _Layout:
    """Where the mesh's data sits in the vertex and face elements."""

    vertex: _Element
    face: _Element
    has_normals: bool
    has_alpha: bool
    indices: _Property
    object_id: _Property | None


def _check_layout(header: _Header, path: Path) -> _Layout:
    vertex, face = header.element("vertex"), header.element("face")
    if vertex is None:
        raise SceneFormatError(path, "bad PLY header: no 'element vertex'")
    if face is None:
        raise SceneFormatError(path, "bad PLY header: no 'element face'")
    for p in vertex.properties:
        if p.is_list:
            raise SceneFormatError(path, f"vertex property {p.name!r} is a list; vertex lists are not supported")
    for name in ("x", "y", "z"):
        p = vertex.prop(name)
        if p is None:
            raise SceneFormatError(path, f"vertex element has no {name!r} property")
        if p.type[0] != "f":
            raise SceneFormatError(path, f"vertex property {name!r} must be float or double")
    normals = [vertex.prop(n) for n in ("nx", "ny", "nz")]
    if any(normals) and not all(normals):
        raise SceneFormatError(path, "vertex element has only some of nx, ny, nz")
    for name in ("red", "green", "blue", "alpha"):
        p = vertex.prop(name)
        if p is None and name != "alpha":
            raise SceneFormatError(path, f"vertex element has no {name!r} colour property")
        if p is not None and p.type != "u1":
            raise SceneFormatError(path, f"vertex colour property {name!r} must be uchar")
    lists = [p for p in face.properties if p.is_list]
    indices = [p for p in lists if p.name in _FACE_LIST_NAMES]
    if len(indices) != 1:
        raise SceneFormatError(
            path, "face element needs exactly one list property 'vertex_indices' (or 'vertex_index')"
        )
    if indices[0].type[0] not in "iu":
        raise SceneFormatError(path, f"face list {indices[0].name!r} must hold integers")
    if len(lists) > 1:
        others = ", ".join(p.name for p in lists if p is not indices[0])
        raise SceneFormatError(path, f"face element has extra list properties ({others}); not supported")
    object_id = face.prop("object_id")
    if object_id is not None and object_id.type[0] not in "iu":
        raise SceneFormatError(path, "face property 'object_id' must be an integer type (int, uint, short, ushort)")
    if vertex.count == 0:
        raise SceneFormatError(path, "empty mesh: 0 vertices")
    if face.count == 0:
        raise SceneFormatError(path, "empty mesh: 0 faces")
    return _Layout(vertex, face, all(normals), vertex.prop("alpha") is not None, indices[0], object_id)


# ----------------------------------------------------------------------------------------------- data


def _scalar_dtype(element: _Element, order: str) -> np.dtype:
    return np.dtype([(p.name, order + p.type) for p in element.properties])


def _face_dtype(element: _Element, order: str, corners: int) -> np.dtype:
    """Fixed-stride record of a face element whose list property has ``corners`` items."""
    fields = []
    for p in element.properties:
        if p.is_list:
            fields.append(("__count", order + p.count_type))
            fields.append((p.name, order + p.type, (corners,)))
        else:
            fields.append((p.name, order + p.type))
    return np.dtype(fields)


def _check_corner_counts(counts: np.ndarray, path: Path) -> None:
    """All faces must have the corner count of face 0, and that count must be 3 or 4."""
    if counts.size == 0:
        return
    k = int(counts[0])
    if k not in (3, 4):
        raise SceneFormatError(path, f"face 0 has {k} corners; only triangles (3) or quads (4) are supported")
    bad = np.flatnonzero(counts != k)
    if bad.size:
        i, m = int(bad[0]), int(counts[bad[0]])
        if m in (3, 4):
            raise SceneFormatError(
                path, f"mixed triangles and quads (face 0 has {k} corners, face {i} has {m}); "
                "all faces must have the same corner count"
            )
        raise SceneFormatError(path, f"face {i} has {m} corners; only triangles (3) or quads (4) are supported")


def _read_exact(f: BinaryIO, nbytes: int, path: Path, what: str) -> bytes:
    buf = f.read(nbytes)
    if len(buf) < nbytes:
        raise SceneFormatError(path, f"truncated file: {what} needs {nbytes} bytes, only {len(buf)} left")
    return buf


def _skip_binary_element(f: BinaryIO, element: _Element, order: str, size: int, path: Path) -> None:
    if not any(p.is_list for p in element.properties):
        f.seek(element.count * _scalar_dtype(element, order).itemsize, os.SEEK_CUR)
    else:  # rare, small elements only: walk row by row
        for _ in range(element.count):
            for p in element.properties:
                if p.is_list:
                    ct = np.dtype(order + p.count_type)
                    n = int(np.frombuffer(_read_exact(f, ct.itemsize, path, f"element {element.name!r}"), ct)[0])
                    f.seek(n * np.dtype(p.type).itemsize, os.SEEK_CUR)
                else:
                    f.seek(np.dtype(p.type).itemsize, os.SEEK_CUR)
    if f.tell() > size:
        raise SceneFormatError(path, f"truncated file: data ends inside element {element.name!r}")


def _read_binary(f: BinaryIO, header: _Header, layout: _Layout, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Return (vertex records, face records); face records have a ``__count`` field."""
    order = header.format
    size = os.fstat(f.fileno()).st_size
    vertex_rec = face_rec = None
    for element in header.elements:
        if element is layout.vertex:
            dtype = _scalar_dtype(element, order)
            buf = _read_exact(f, element.count * dtype.itemsize, path, f"{element.count} vertices")
            vertex_rec = np.frombuffer(buf, dtype)
        elif element is layout.face:
            # Peek at face 0's corner count, then read every face with that stride and verify the counts.
            start = f.tell()
            offset = 0
            for p in element.properties:
                if p.is_list:
                    break
                offset += np.dtype(p.type).itemsize
            ct = np.dtype(order + layout.indices.count_type)
            f.seek(start + offset)
            head = f.read(ct.itemsize)
            if len(head) < ct.itemsize:
                raise SceneFormatError(path, "truncated file: data ends before the first face")
            corners = int(np.frombuffer(head, ct)[0])
            if corners not in (3, 4):
                raise SceneFormatError(
                    path, f"face 0 has {corners} corners; only triangles (3) or quads (4) are supported"
                )
            f.seek(start)
            dtype = _face_dtype(element, order, corners)
            nbytes = element.count * dtype.itemsize
            buf = f.read(nbytes)
            n_full = len(buf) // dtype.itemsize
            rec = np.frombuffer(buf, dtype, count=n_full)
            counts = rec["__count"]
            rest = buf[n_full * dtype.itemsize:]
            if n_full < element.count and len(rest) >= offset + ct.itemsize:  # count of the first partial face
                counts = np.append(counts, np.frombuffer(rest[offset:offset + ct.itemsize], ct))
            _check_corner_counts(counts, path)  # a mixed mesh shows up before the (apparent) truncation
            if n_full < element.count:
                raise SceneFormatError(
                    path, f"truncated file: {element.count} faces need {nbytes} bytes, only {len(buf)} left"
                )
            face_rec = rec
        else:
            _skip_binary_element(f, element, order, size, path)
    return vertex_rec, face_rec


def _ascii_values(tokens: list[str], path: Path, where: str) -> np.ndarray:
    try:
        return np.array(tokens, dtype=np.float64)
    except ValueError:
        for t in tokens:
            try:
                float(t)
            except ValueError:
                raise SceneFormatError(path, f"bad ASCII data in {where}: {t!r} is not a number") from None
        raise


def _read_ascii(f: BinaryIO, header: _Header, layout: _Layout, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """ASCII data as a whitespace-separated token stream; returns records shaped like the binary path's."""
    try:
        tokens = f.read().decode("ascii").split()
    except UnicodeDecodeError:
        raise SceneFormatError(path, "bad ASCII data: non-ASCII bytes after the header") from None
    pos = 0
    vertex_rec = face_rec = None

    def take(n: int, what: str) -> list[str]:
        nonlocal pos
        if pos + n > len(tokens):
            raise SceneFormatError(path, f"truncated file: {what} needs {n} values, only {len(tokens) - pos} left")
        out = tokens[pos:pos + n]
        pos += n
        return out

    def to_records(values: np.ndarray, dtype: np.dtype, element: _Element) -> np.ndarray:
        rec = np.zeros(values.shape[0], dtype)
        col = 0
        for name in dtype.names:
            field = dtype.fields[name][0]
            width = int(np.prod(field.shape)) if field.shape else 1
            v = values[:, col:col + width].reshape((-1,) + field.shape)
            if field.base.kind in "iu" and not np.all(v == np.round(v)):
                raise SceneFormatError(path, f"bad ASCII data in element {element.name!r}: non-integer {name!r}")
            rec[name] = v
            col += width
        return rec

    for element in header.elements:
        if element is layout.vertex:
            dtype = _scalar_dtype(element, "=")
            width = len(element.properties)
            values = _ascii_values(take(element.count * width, f"{element.count} vertices"), path, "vertex element")
            vertex_rec = to_records(values.reshape(element.count, width), dtype, element)
        elif element is layout.face:
            list_at = next(i for i, p in enumerate(element.properties) if p.is_list)
            if pos + list_at >= len(tokens):
                raise SceneFormatError(path, "truncated file: data ends before the first face")
            corners = int(_ascii_values([tokens[pos + list_at]], path, "face element")[0])
            if corners not in (3, 4):
                raise SceneFormatError(
                    path, f"face 0 has {corners} corners; only triangles (3) or quads (4) are supported"
                )
            dtype = _face_dtype(element, "=", corners)
            width = len(element.properties) + corners
            n_full = min(element.count, (len(tokens) - pos) // width)
            values = _ascii_values(tokens[pos:pos + n_full * width], path, "face element").reshape(n_full, width)
            counts = values[:, list_at]
            partial = pos + n_full * width + list_at  # count of the first partial face, if any
            if n_full < element.count and partial < len(tokens):
                counts = np.append(counts, _ascii_values([tokens[partial]], path, "face element"))
            _check_corner_counts(counts, path)
            take(element.count * width, f"{element.count} faces")
            face_rec = to_records(values, dtype, element)
        else:
            for _ in range(element.count):
                for p in element.properties:
                    what = f"element {element.name!r}"
                    n = int(_ascii_values(take(1, what), path, what)[0]) if p.is_list else 1
                    take(n, what)
    return vertex_rec, face_rec


def _build_mesh(vertex: np.ndarray, face: np.ndarray, layout: _Layout, path: Path) -> Mesh:
    vertices = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(np.float32)  # (N, 3)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SceneFormatError(
            path, f"vertex {i} has a non-finite position {vertices[i].tolist()} ({int(bad.sum())} such vertices)"
        )
    normals = None
    if layout.has_normals:
        normals = np.stack([vertex["nx"], vertex["ny"], vertex["nz"]], axis=1).astype(np.float32)  # (N, 3)
    colors = np.stack([vertex["red"], vertex["green"], vertex["blue"]], axis=1).astype(np.uint8)  # (N, 3)
    alpha = vertex["alpha"].astype(np.uint8) if layout.has_alpha else None  # (N,)

    faces = face[layout.indices.name].astype(np.int64)  # (F, 3|4)
    n = vertices.shape[0]
    bad = ((faces < 0) | (faces >= n)).any(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SceneFormatError(
            path, f"face {i} has vertex index out of range {faces[i].tolist()} but the mesh has {n} vertices "
            f"({int(bad.sum())} such faces)"
        )
    object_ids = face["object_id"].astype(np.int64) if layout.object_id is not None else None  # (F,)
    return Mesh(vertices=vertices, colors=colors, faces=faces, normals=normals, alpha=alpha, object_ids=object_ids)


def read_ply(path: str | os.PathLike) -> Mesh:
    """Read a Replica-style PLY mesh (see the module docstring for what is accepted).

    Returns a :class:`Mesh` with float32 vertices/normals, uint8 colours/alpha, int64 faces (F, 3|4) and
    int64 object ids (or None when the face element has no ``object_id``).

    Raises:
        SceneFormatError: the file is missing, not a PLY, malformed, truncated or inconsistent.
    """
    path = Path(path)
    if not path.exists():
        raise SceneFormatError(path, "file not found")
    if not path.is_file():
        raise SceneFormatError(path, "not a regular file")
    with open(path, "rb") as f:
        header = _read_header(f, path)
        layout = _check_layout(header, path)
        if header.format == "ascii":
            vertex, face = _read_ascii(f, header, layout, path)
        else:
            vertex, face = _read_binary(f, header, layout, path)
    return _build_mesh(vertex, face, layout, path)


# ----------------------------------------------------------------------------------------------- writing


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for binary writing; move it onto ``path`` only on success.

    The temporary file lives in the destination folder (so ``os.replace`` is atomic), is fsync'ed before the
    rename, and is removed if anything raises; the destination is then left as it was (absent or old content).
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


def _write_block(f: BinaryIO, data: bytes) -> None:
    """Single place where file content is written (tests break it to simulate a crash mid-write)."""
    f.write(data)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3) float32; vertices on no face (or degenerate ones) get 0."""
    mesh = Mesh(vertices=vertices, colors=np.zeros((len(vertices), 3), np.uint8), faces=faces)
    tris, _ = mesh.triangles()  # (T, 3)
    v = np.asarray(vertices, np.float64)
    fn = np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]])  # (T, 3), |fn| = 2 * area
    acc = np.zeros_like(v)
    for corner in range(3):
        np.add.at(acc, tris[:, corner], fn)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0).astype(np.float32)


def _checked_for_writing(mesh: Mesh) -> tuple[np.ndarray, ...]:
    """Validate a mesh before writing; raises ValueError (a caller bug, not bad input data)."""
    vertices = np.asarray(mesh.vertices)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] == 0:
        raise ValueError(f"mesh.vertices must be (N, 3) with N > 0, got shape {vertices.shape}")
    if not np.isfinite(vertices).all():
        raise ValueError("mesh.vertices contains non-finite values")
    n = vertices.shape[0]
    faces = np.asarray(mesh.faces)
    if faces.ndim != 2 or faces.shape[1] not in (3, 4) or faces.shape[0] == 0 or faces.dtype.kind not in "iu":
        raise ValueError(f"mesh.faces must be integer (F, 3|4) with F > 0, got {faces.dtype} {faces.shape}")
    if faces.min() < 0 or faces.max() >= n:
        raise ValueError(f"mesh.faces has vertex indices outside [0, {n})")

    def uint8_array(a, shape, name):
        a = np.asarray(a)
        if a.shape != shape:
            raise ValueError(f"mesh.{name} must have shape {shape}, got {a.shape}")
        if a.dtype != np.uint8:
            if a.dtype.kind not in "iu" or a.min() < 0 or a.max() > 255:
                raise ValueError(f"mesh.{name} must be uint8 (integers 0..255), got {a.dtype}")
        return a.astype(np.uint8)

    colors = uint8_array(mesh.colors, (n, 3), "colors")
    alpha = None if mesh.alpha is None else uint8_array(mesh.alpha, (n,), "alpha")
    if mesh.normals is None:
        normals = vertex_normals(vertices, faces)
    else:
        normals = np.asarray(mesh.normals)
        if normals.shape != (n, 3):
            raise ValueError(f"mesh.normals must have shape {(n, 3)}, got {normals.shape}")
    object_ids = None
    if mesh.object_ids is not None:
        object_ids = np.asarray(mesh.object_ids)
        if object_ids.shape != (faces.shape[0],) or object_ids.dtype.kind not in "iu":
            raise ValueError(
                f"mesh.object_ids must be integer ({faces.shape[0]},), got {object_ids.dtype} {object_ids.shape}"
            )
        info = np.iinfo(np.int32)
        if object_ids.min() < info.min or object_ids.max() > info.max:
            raise ValueError("mesh.object_ids must fit in a 32-bit int")
    return vertices, normals, colors, alpha, faces, object_ids


def ply_header(num_vertices: int, num_faces: int, *, alpha: bool = False, object_id: bool = False) -> str:
    """The header :func:`write_ply` writes: Replica's layout, ``\\n`` line endings, no comments."""
    lines = ["ply", "format binary_little_endian 1.0", f"element vertex {num_vertices}"]
    lines += [f"property float {c}" for c in ("x", "y", "z", "nx", "ny", "nz")]
    lines += [f"property uchar {c}" for c in ("red", "green", "blue")]
    if alpha:
        lines.append("property uchar alpha")
    lines += [f"element face {num_faces}", "property list uchar int vertex_indices"]
    if object_id:
        lines.append("property int object_id")
    lines.append("end_header")
    return "\n".join(lines) + "\n"


def write_ply(path: str | os.PathLike, mesh: Mesh) -> None:
    """Write ``mesh`` the way Replica's files look, atomically (temp file + ``os.replace``).

    Layout: ``format binary_little_endian 1.0``; vertex ``float x y z nx ny nz, uchar red green blue``
    (+ ``uchar alpha`` when ``mesh.alpha`` is set); face ``list uchar int vertex_indices`` (+ ``int object_id``
    when ``mesh.object_ids`` is set). When ``mesh.normals`` is None, area-weighted vertex normals are written.

    Raises:
        ValueError: the mesh is malformed (shapes, dtypes, indices out of range, non-finite vertices).
    """
    vertices, normals, colors, alpha, faces, object_ids = _checked_for_writing(mesh)
    n, (f, k) = vertices.shape[0], faces.shape

    vfields = [(c, "<f4") for c in ("x", "y", "z", "nx", "ny", "nz")] + [(c, "u1") for c in ("red", "green", "blue")]
    if alpha is not None:
        vfields.append(("alpha", "u1"))
    vrec = np.empty(n, np.dtype(vfields))
    for i, c in enumerate("xyz"):
        vrec[c] = vertices[:, i]
        vrec["n" + c] = normals[:, i]
    for i, c in enumerate(("red", "green", "blue")):
        vrec[c] = colors[:, i]
    if alpha is not None:
        vrec["alpha"] = alpha

    ffields = [("n", "u1"), ("vertex_indices", "<i4", (k,))]
    if object_ids is not None:
        ffields.append(("object_id", "<i4"))
    frec = np.empty(f, np.dtype(ffields))
    frec["n"] = k
    frec["vertex_indices"] = faces
    if object_ids is not None:
        frec["object_id"] = object_ids

    header = ply_header(n, f, alpha=alpha is not None, object_id=object_ids is not None)
    with atomic_write(path) as out:
        _write_block(out, header.encode("ascii"))
        _write_block(out, vrec.tobytes())
        _write_block(out, frec.tobytes())
