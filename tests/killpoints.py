"""Kill a command with SIGKILL in the middle of its N-th atomic file write (tests of resume after a kill).

Every writer of the project ends a file with ``os.fsync`` before the rename (:func:`viewseg.core.io.atomic_write`).
The driver below runs a module as ``python -m`` would, with ``os.fsync`` wrapped: at the N-th call it cuts the
temporary file to half its size (a write cut short) and kills its own process, so the temporary file stays behind
and the destination is never renamed into place. With N = 0 it only counts, and prints the count on exit.
:func:`start_paused` instead stops the command at its N-th write until a file appears (a writer caught in the
middle of its work, for the tests of a second writer).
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


PAUSE_DRIVER = r"""
import os, pathlib, runpy, sys, time
n, count, real = int(sys.argv[1]), [0], os.fsync
paused, go = pathlib.Path(sys.argv[2]), pathlib.Path(sys.argv[3])
def fsync(fd):
    count[0] += 1
    if count[0] == n:
        paused.touch()
        while not go.exists():
            time.sleep(0.05)
    real(fd)
os.fsync = fsync
sys.argv = sys.argv[4:]
runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
"""


class Paused:
    """A command (:func:`start_paused`) stopped in its N-th write until :meth:`go`."""

    def __init__(self, proc: subprocess.Popen, paused, go):
        self.proc, self.paused, self.go_file = proc, paused, go

    @property
    def pid(self) -> int:
        return self.proc.pid

    def wait_paused(self, timeout: float = 300) -> None:
        """Until the command reaches its N-th write (AssertionError with its stderr when it ends first)."""
        import time

        end = time.monotonic() + timeout
        while not self.paused.exists():
            if self.proc.poll() is not None or time.monotonic() > end:
                self.proc.kill()
                raise AssertionError(f"never reached the write: {self.proc.communicate()[1][-2000:]}")
            time.sleep(0.05)

    def go(self, timeout: float = 600) -> subprocess.CompletedProcess:
        """Let it go on; its result once it ends."""
        self.go_file.touch()
        out, err = self.proc.communicate(timeout=timeout)
        return subprocess.CompletedProcess(self.proc.args, self.proc.returncode, out, err)


def start_paused(module: str, args: list[str], pause_at: int, marks) -> Paused:
    """``python -m module *args`` in the background, stopped before the rename of its ``pause_at``-th file write
    until :meth:`Paused.go`; ``marks`` is a folder (outside the command's outputs) for the two signal files."""
    from pathlib import Path

    marks = Path(marks)
    marks.mkdir(parents=True, exist_ok=True)
    paused, go = marks / "paused", marks / "go"
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    proc = subprocess.Popen([sys.executable, "-c", PAUSE_DRIVER, str(pause_at), str(paused), str(go), module,
                             *map(str, args)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return Paused(proc, paused, go)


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
