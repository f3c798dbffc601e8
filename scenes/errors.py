"""The one exception type for bad scene input."""

from __future__ import annotations

from pathlib import Path


class SceneFormatError(ValueError):
    """A scene file is missing, malformed or inconsistent.

    The message always names the file and the problem, e.g.
    ``room_0/habitat/mesh_semantic.ply: face 12 has vertex index 99 but the mesh has 40 vertices``.
    Picklable (it crosses from a render worker process to the parent).
    """

    def __init__(self, path: str | Path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):  # the default would call SceneFormatError(message) and fail: __init__ takes two args
        return type(self), (self.path, self.problem)
