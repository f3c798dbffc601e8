"""One writer per output folder (:mod:`viewseg.core.lock`): the lock file beside the folder, the holder named, a
dead holder's lock taken over, nothing left behind. Two real processes: tests/test_bad_inputs_render.py and
tests/test_bad_inputs_train.py."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest

from viewseg.core.lock import FolderLockedError, hold_folder, lock_path


def test_the_lock_lives_beside_the_folder_and_names_its_holder(tmp_path):
    folder = tmp_path / "new" / "deeper" / "out"
    with hold_folder(folder, "run folder") as path:
        assert path == lock_path(folder) == tmp_path / "new" / "deeper" / ".out.lock"
        assert not folder.exists()  # nothing inside (or of) the folder itself
        record = json.loads(path.read_text())
        assert record["pid"] == os.getpid() and record["host"] == socket.gethostname()
        with pytest.raises(FolderLockedError) as e, hold_folder(folder, "run folder"):
            pass
        assert str(e.value).startswith(f"{folder}: run folder being written by pid {os.getpid()} on host "
                                       f"{socket.gethostname()}, started {record['started']}: ")
    assert list(tmp_path.iterdir()) == []  # the lock file and the parents made for it are gone


def test_a_released_lock_is_free_and_the_holders_folder_stays(tmp_path):
    folder = tmp_path / "out"
    with hold_folder(folder):
        folder.mkdir()
        (folder / "a.txt").write_text("output\n")
    with hold_folder(folder):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_dead_holders_lock_is_taken_over_with_one_line(tmp_path):
    folder = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom viewseg.core.lock import hold_folder\n"
                             f"with hold_folder({str(folder)!r}):\n    print('held', flush=True); time.sleep(60)"],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "held\n"
    with pytest.raises(FolderLockedError, match=f"being written by pid {proc.pid} on host"), hold_folder(folder):
        pass
    proc.kill()  # SIGKILL: the kernel releases the lock, the file stays
    proc.wait()
    assert json.loads(lock_path(folder).read_text())["pid"] == proc.pid
    logged: list[str] = []
    with hold_folder(folder, log=logged.append):
        assert json.loads(lock_path(folder).read_text())["pid"] == os.getpid()
    assert len(logged) == 1, logged
    assert logged[0].startswith(f"{folder}: took over the lock left by pid {proc.pid} on host "
                                f"{socket.gethostname()}, started ")
    assert logged[0].endswith(", which is no longer running")
    assert not lock_path(folder).exists()
