"""The one exception type for bad scene input."""

from __future__ import annotations

from viewseg.core.io import FileFormatError


class SceneFormatError(FileFormatError):
    """A scene file is missing, malformed or inconsistent.

    The message always names the file and the problem, e.g.
    ``room_0/habitat/mesh_semantic.ply: face 12 has vertex index 99 but the mesh has 40 vertices``.
    Picklable (it crosses from a render worker process to the parent), with ``path`` and ``problem`` as
    :class:`~viewseg.core.io.FileFormatError`, of which it is the scenes stage's kind.
    """
