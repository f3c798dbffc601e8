"""One writer per output folder: an exclusive lock held while a command writes the folder.

A folder ``F`` is locked through the file ``F.parent/.F.name.lock``, beside the folder and not inside it, so the
folder holds exactly the command's outputs (listings, digests and byte-for-byte comparisons of it never see the
lock; only where the parent cannot be written is the file ``F/.F.name.lock``). The lock is
``fcntl.flock(LOCK_EX | LOCK_NB)`` on that file, which the kernel releases when the holder exits in any way,
``kill -9`` included. The file records the holder as JSON (pid, host, command, start time; one
``write`` into the locked file: replacing the file would replace the locked inode, so not
:func:`viewseg.core.io.atomic_write`). A second writer gets :class:`FolderLockedError` naming the holder. A lock
file left by a killed holder no longer carries a kernel lock: it is taken over, with one log line naming the dead
holder. On release the holder deletes the lock file (while still holding the lock; an acquirer checks that the
file it locked is still the one at the path), and the parent folders it created for the file when they are empty.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shlex
import socket
import sys
import time
from pathlib import Path
from typing import Callable, Iterator


class FolderLockedError(RuntimeError):
    """An output folder another live process is writing; the message names the folder and the holder."""


def lock_path(folder: str | os.PathLike) -> Path:
    """The lock file of ``folder``: ``.NAME.lock`` in its parent folder; inside ``folder`` only when the parent
    cannot be written but the folder exists and can (e.g. ``--out .`` under a read-only parent)."""
    folder = Path(os.path.abspath(folder))
    nearest = next((p for p in folder.parents if p.exists()), None)
    if nearest is not None and not os.access(nearest, os.W_OK | os.X_OK) and folder.is_dir() \
            and os.access(folder, os.W_OK | os.X_OK):
        return folder / f".{folder.name}.lock"
    return folder.parent / f".{folder.name}.lock"


def _record() -> dict:
    argv = [Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python", *sys.argv[1:]]
    return {"pid": os.getpid(), "host": socket.gethostname(), "command": shlex.join(argv),
            "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())}


def _read_record(fd: int) -> dict | None:
    try:
        doc = json.loads(os.pread(fd, 65536, 0).decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def describe_holder(record: dict | None) -> str:
    """``pid 123 on host h, started 2026-12-24 04:10:00 UTC: viewseg-render ...`` (the command cut at 160)."""
    if not record:
        return "a process that has not written its record yet"
    command = str(record.get("command", "?"))
    command = command if len(command) <= 160 else command[:157] + "..."
    return (f"pid {record.get('pid', '?')} on host {record.get('host', '?')}, started {record.get('started', '?')}: "
            f"{command}")


def _stderr(message: str) -> None:
    print(message, file=sys.stderr)


@contextlib.contextmanager
def hold_folder(folder: str | os.PathLike, what: str = "output folder",
                log: Callable[[str], None] = _stderr) -> Iterator[Path]:
    """Hold the exclusive lock of ``folder`` (which need not exist) for the ``with`` block; yields the lock file.

    Raises:
        FolderLockedError: ``"<folder>: <what> being written by pid P on host H, started T: COMMAND; wait for it
            to end or choose another folder"`` when another live process holds it.
    """
    folder = Path(folder)
    path = lock_path(folder)
    created = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd = _acquire(path, folder, what)
    except BaseException:
        _remove_empty(created)
        raise
    try:
        stale = _read_record(fd)
        if stale and stale.get("pid") != os.getpid():
            log(f"{folder}: took over the lock left by {describe_holder(stale)}, which is no longer running")
        data = (json.dumps(_record()) + "\n").encode("utf-8")
        os.ftruncate(fd, 0)
        os.pwrite(fd, data, 0)
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()  # still locked: a process waiting on this inode sees it gone and retries on a new file
        os.close(fd)
        _remove_empty(created)


def _acquire(path: Path, folder: Path, what: str) -> int:
    """A descriptor of ``path`` holding its flock, the file still being the one at ``path``."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = None
            for _ in range(20):  # the holder writes its record right after locking
                if holder := _read_record(fd):
                    break
                time.sleep(0.01)
            os.close(fd)
            raise FolderLockedError(f"{folder}: {what} being written by {describe_holder(holder)}; wait for it to "
                                    f"end or choose another folder") from None
        except BaseException:
            os.close(fd)
            raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the holder released and deleted it between our open and flock: lock the new file


def _remove_empty(folders: list[Path]) -> None:
    for p in folders:  # deepest first
        try:
            p.rmdir()
        except OSError:
            return
