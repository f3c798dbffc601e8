"""Kill a command with SIGKILL in the middle of its N-th atomic file write (tests of resume after a kill).

Every writer of the project ends a file with ``os.fsync`` before the rename (:func:`viewseg.core.io.atomic_write`).
The driver below runs a module as ``python -m`` would, with ``os.fsync`` wrapped: at the N-th call it cuts the
temporary file to half its size (a write cut short) and kills its own process, so the temporary file stays behind
and the destination is never renamed into place. With N = 0 it only counts, and prints the count on exit.
"""

from __future__ import annotations

import os
import subprocess
import sys

DRIVER = r"""
import atexit, os, runpy, signal, sys
n, count, real = int(sys.argv[1]), [0], os.fsync
def fsync(fd):
    count[0] += 1
    if count[0] == n:
        os.ftruncate(fd, os.fstat(fd).st_size // 2)
        os.kill(os.getpid(), signal.SIGKILL)
    real(fd)
os.fsync = fsync
if n == 0:
    atexit.register(lambda: print(f"KILLPOINTS_WRITES={count[0]}", file=sys.stderr))
sys.argv = sys.argv[2:]
runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
"""


def run(module: str, args: list[str], kill_at: int, timeout: float = 600) -> subprocess.CompletedProcess:
    """``python -m module *args``, killed during its ``kill_at``-th file write (0: not killed)."""
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    return subprocess.run([sys.executable, "-c", DRIVER, str(kill_at), module, *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=timeout)


def count_writes(module: str, args: list[str], timeout: float = 600) -> int:
    """Run the command to the end; the number of atomic file writes it made."""
    res = run(module, args, 0, timeout)
    assert res.returncode == 0, res.stderr[-2000:]
    line = [ln for ln in res.stderr.splitlines() if ln.startswith("KILLPOINTS_WRITES=")][-1]
    return int(line.split("=")[1])


class DyingRenderer:
    """Wraps a renderer and raises KeyboardInterrupt (as a kill would stop it) after ``n`` views, in process."""

    def __init__(self, inner, n: int):
        self.inner, self.n, self.name = inner, n, inner.name
        self.gl_renderer, self.gl_version = inner.gl_renderer, inner.gl_version

    def set_mesh(self, mesh):
        self.inner.set_mesh(mesh)

    def render(self, intr, c2w):
        if self.n == 0:
            raise KeyboardInterrupt("killed")
        self.n -= 1
        return self.inner.render(intr, c2w)

    def close(self):
        pass
