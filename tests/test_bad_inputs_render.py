"""Bad inputs to viewseg-render, and resume after a kill: one-line errors, the right exit status, nothing damaged.

:data:`TRIALS` is the table: each row builds its world in ``tmp_path`` (setup), runs ``viewseg.render.cli.main``
in process at 32x24 with 6 views (2 sources per target), and states the exit status (2 usage, 1 bad data, 0 success) and the message
fragments expected on stderr. Every row also checks the ``--out`` folder against a snapshot taken before the run:
unchanged for a failure (no partial scene on a fresh ``--out``), or exactly the files it should hold (byte for
byte those of an uninterrupted render) for a resume. :func:`test_render_killed_at_any_write_resumes_to_the_same_files`
kills a render with SIGKILL in the middle of file writes (:mod:`killpoints`) and resumes it;
:func:`test_a_second_render_is_refused` starts a second render (a second process) while a first one writes.
"""

from __future__ import annotations

import json
import pickle
import re
import shutil
import socket
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest

from viewseg.core.camera import Intrinsics
from viewseg.core.io import is_temp_file
from viewseg.render import cli
from viewseg.render.dataset import RenderConfig, render_scene
from viewseg.scenes import SceneFormatError
from viewseg.trajectories.circle import CircleConfig
from viewseg.trajectories.pairs import PairConfig

import killpoints

SMALL = ("--width", "32", "--height", "24", "--views", "6", "--sources", "2")  # 6 views of the second room: 2
SMALL_CFG = RenderConfig(width=32, height=24, circle=CircleConfig(num_views=6), pairs=PairConfig(num_sources=2))


def tree(root: Path) -> dict[str, bytes | None]:
    """Every file (its bytes) and folder (None) under ``root``, by relative path; {} when absent."""
    if not root.exists():
        return {}
    if not root.is_dir():
        return {".": root.read_bytes()}
    return {str(p.relative_to(root)): None if p.is_dir() else p.read_bytes() for p in sorted(root.rglob("*"))}


def run_cli(argv: list, capsys) -> tuple[int, str]:
    """``viewseg-render argv`` in process: (exit status, stderr)."""
    try:
        status = cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse (2) and find_scenes (1, its message) exit
        status = e.code if isinstance(e.code, int) else 1
        if not isinstance(e.code, int):
            print(e.code, file=sys.stderr)
    return status, capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- the world


@dataclass
class World:
    """One row's files: ``tmp`` holds ``out`` (the --out folder) and copies of scenes; ``ref`` holds uninterrupted
    renders of the tiny scenes (one per scene, and their index)."""

    tmp: Path
    scene: Path
    """The first tiny scene (rendered from its own path, so its output equals the reference's)."""
    other: Path
    """The second tiny scene."""
    ref: Path
    names: dict[str, str] = field(default_factory=dict)

    @property
    def out(self) -> Path:
        return self.tmp / "out"

    def copy_scene(self, name: str, src: Path | None = None) -> Path:
        dst = self.tmp / "scenes" / name
        shutil.copytree(src or self.scene, dst)
        self.names[name] = str(dst)
        return dst

    def copy_render(self, scene: Path) -> None:
        """The reference render of ``scene`` into ``out``, listed in ``out/index.json``."""
        shutil.copytree(self.ref / scene.name, self.out / scene.name)
        (self.out / "index.json").write_text(json.dumps({"scenes": [scene.name]}, indent=1) + "\n")

    def partial_render(self, scene: Path, views: int) -> None:
        """A render of ``scene`` into ``out`` stopped after ``views`` views, as a kill leaves it."""
        from viewseg.render import make_renderer

        with make_renderer("pyrender") as inner, pytest.raises(KeyboardInterrupt):
            render_scene(scene, self.out / scene.name, SMALL_CFG, renderer=killpoints.DyingRenderer(inner, views), progress=False)


def edit_ply_header(path: Path, element: str, delta: int) -> None:
    """Change the count of ``element`` in a PLY header by ``delta`` (the data stays as it is)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n")
    head = re.sub(rb"element %s (\d+)" % element.encode(),
                  lambda m: b"element %s %d" % (element.encode(), int(m.group(1)) + delta), data[:end], count=1)
    path.write_bytes(head + data[end:])


def truncated_ply_scene(w: World, name: str) -> Path:
    scene = w.copy_scene(name)
    ply = scene / "habitat" / "mesh_semantic.ply"
    ply.write_bytes(ply.read_bytes()[:100_000])
    return scene


def bad_json_scene(w: World, name: str) -> Path:
    scene = w.copy_scene(name)
    (scene / "habitat" / "info_semantic.json").write_text('{"classes": [')
    return scene


def replace_content(w: World, scene: Path) -> None:
    """Put the other room's files at ``scene``'s path."""
    for rel in ("habitat/mesh_semantic.ply", "habitat/info_semantic.json", "mesh.ply"):
        shutil.copyfile(w.other / rel, scene / rel)


# ---------------------------------------------------------------------------------------------- setups


def nothing(w: World) -> None:
    pass


def out_is_a_file(w: World) -> None:
    w.out.write_text("a file\n")


def ply_face_count(delta: int):
    def setup(w: World) -> None:
        edit_ply_header(w.copy_scene("room") / "habitat" / "mesh_semantic.ply", "face", delta)
    return setup


def ply_vertex_count(delta: int):
    def setup(w: World) -> None:
        edit_ply_header(w.copy_scene("room") / "habitat" / "mesh_semantic.ply", "vertex", delta)
    return setup


def good_and_two_bad(w: World) -> None:
    truncated_ply_scene(w, "bad1")
    bad_json_scene(w, "bad2")


def partial_then_replaced(w: World) -> None:
    room = w.copy_scene("room")
    w.partial_render(room, 2)
    replace_content(w, room)


def complete_then_replaced(w: World) -> None:
    room = w.copy_scene("room")
    assert cli.main([str(room), "--out", str(w.out), *SMALL]) == 0
    replace_content(w, room)


def partial_with_truncated_png(w: World) -> None:
    w.partial_render(w.scene, 4)
    png = w.out / w.scene.name / "rgb" / "000001.png"
    png.write_bytes(png.read_bytes()[: png.stat().st_size // 2])


def partial_with_stale_temp_files(w: World) -> None:
    w.partial_render(w.scene, 3)
    for rel in ("semantic/.000004.png.a1B2c3D4.tmp", "depth/.000002.png.x_9y8z7w.tmp", ".manifest.json.Abcdefgh.tmp"):
        (w.out / w.scene.name / rel).write_bytes(b"half a file")


def other_rendered(w: World) -> None:
    w.copy_render(w.other)


def other_rendered_and_bad_scene(w: World) -> None:
    w.copy_render(w.other)
    truncated_ply_scene(w, "bad1")


def two_rooms_of_one_name(w: World) -> None:
    """``a/room`` (the first tiny scene) and ``b/room`` (the second): both would go to ``OUT/room``."""
    for parent, src in (("a", w.scene), ("b", w.other)):
        shutil.copytree(src, w.tmp / parent / "room")
        w.names[f"{parent}_room"] = str(w.tmp / parent / "room")


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def stale_scene_lock(w: World) -> None:
    """The lock file of ``OUT/<scene>`` as a render killed while writing it leaves it (its holder's pid is dead)."""
    w.out.mkdir()
    record = {"pid": dead_pid(), "host": socket.gethostname(), "command": "viewseg-render killed",
              "started": "2026-12-24 04:00:00 UTC"}
    (w.out / f".{w.scene.name}.lock").write_text(json.dumps(record) + "\n")


# ---------------------------------------------------------------------------------------------- checks


def unchanged(w: World, before: dict, after: dict) -> None:
    """A failure: --out exactly as it was (absent stays absent: no partial scene, no index)."""
    assert after == before


def assert_reference(w: World, scene: Path, after: dict) -> None:
    """``out/<scene>`` holds exactly the files of an uninterrupted render, byte for byte (no temp files)."""
    ref = tree(w.ref / scene.name)
    got = {k[len(scene.name) + 1:]: v for k, v in after.items() if k.startswith(scene.name + "/")}
    assert sorted(got) == sorted(ref)
    assert [k for k in ref if got[k] != ref[k]] == []


def index_of(after: dict) -> list[str]:
    return json.loads(after["index.json"])["scenes"]


def good_rendered_bad_absent(w: World, before: dict, after: dict) -> None:
    assert_reference(w, w.scene, after)
    assert {k.split("/")[0] for k in after} == {w.scene.name, "index.json"}  # no folder for bad1 / bad2
    assert index_of(after) == [w.scene.name]


def resumed_to_reference(w: World, before: dict, after: dict) -> None:
    assert_reference(w, w.scene, after)
    assert not [k for k in after if is_temp_file(k)]
    assert index_of(after) == [w.scene.name]


def lock_taken_over(w: World, before: dict, after: dict) -> None:
    assert f".{w.scene.name}.lock" in before
    assert {k.split("/")[0] for k in after} == {w.scene.name, "index.json"}  # the lock file is gone
    resumed_to_reference(w, before, after)


def merged_index(w: World, before: dict, after: dict) -> None:
    assert_reference(w, w.scene, after)
    assert {k: v for k, v in after.items() if k.startswith(w.other.name)} == \
           {k: v for k, v in before.items() if k.startswith(w.other.name)}
    assert index_of(after) == sorted([w.scene.name, w.other.name])


# ---------------------------------------------------------------------------------------------- the table


@dataclass(frozen=True)
class Trial:
    id: str
    setup: Callable[[World], None]
    """Builds the row's files in its tmp_path (scene copies are named by their folder name for ``argv``)."""
    argv: tuple[str, ...]
    """Arguments; ``{scene}``, ``{other}``, ``{out}`` and the names of scene copies (``{room}``, ``{bad1}``)
    are filled in from the row's :class:`World`."""
    status: int
    message: tuple[str, ...]
    """Fragments of stderr (same templates as argv); every message line starts with ``viewseg-render: ``."""
    check: Callable[[World, dict, dict], None] = unchanged
    """(world, --out before, --out after)."""


FRESH = ("{scene}", "--out", "{out}", *SMALL)
PLY = "{room}/habitat/mesh_semantic.ply"

TRIALS = [
    # 1. scenes failing in worker processes are each reported; the good one renders
    Trial("workers-2-good-and-two-bad-scenes", good_and_two_bad,
          ("{scene}", "{bad1}", "{bad2}", "--out", "{out}", *SMALL, "--workers", "2"), 1,
          ("{bad1}/habitat/mesh_semantic.ply: truncated file", "{bad2}/habitat/info_semantic.json: malformed JSON"),
          good_rendered_bad_absent),
    # 2. bad option values: usage errors naming the option
    Trial("views-0", nothing, (*FRESH, "--views", "0"), 2, ("--views: num_views must be >= 1, got 0",)),
    Trial("views-negative", nothing, (*FRESH, "--views", "-3"), 2, ("--views: num_views must be >= 1, got -3",)),
    Trial("sources-0", nothing, (*FRESH, "--sources", "0"), 2, ("--sources: num_sources must be >= 1, got 0",)),
    Trial("radius-negative", nothing, (*FRESH, "--radius", "-1"), 2, ("--radius: radius must be positive",)),
    Trial("pairs-per-scene-0", nothing, (*FRESH, "--pairs-per-scene", "0"), 2,
          ("--pairs-per-scene: num_targets must be >= 1",)),
    Trial("workers-0", nothing, (*FRESH, "--workers", "0"), 2, ("--workers must be >= 1, got 0",)),
    Trial("views-not-a-number", nothing, (*FRESH, "--views", "six"), 2, ("argument --views: invalid int value",)),
    Trial("out-is-a-file", out_is_a_file, FRESH, 2, ("--out {out}: exists and is not a folder",)),
    Trial("out-under-a-file", out_is_a_file, ("{scene}", "--out", "{out}/sub", *SMALL), 2,
          ("--out {out}/sub: {out} exists and is not a folder",)),
    Trial("not-a-scene-folder", nothing, ("{out}-nothing", "--out", "{out}", *SMALL), 1,
          ("{out}-nothing: not a scene folder",)),
    # 5. intrinsics checked up front
    Trial("fx-negative", nothing, (*FRESH, "--fx", "-50"), 2, ("--fx: fx must be a finite focal length > 0", "-50")),
    Trial("fx-0", nothing, (*FRESH, "--fx", "0"), 2, ("--fx: fx must be a finite focal length > 0",)),
    Trial("fx-nan", nothing, (*FRESH, "--fx", "nan"), 2, ("--fx: fx must be a finite focal length > 0", "nan")),
    Trial("fy-inf", nothing, (*FRESH, "--fx", "30", "--fy", "inf"), 2, ("--fy: fy must be a finite focal length",)),
    Trial("cx-outside", nothing, (*FRESH, "--cx", "100"), 2, ("--cx: cx must be inside the image", "100")),
    Trial("cy-negative-by-set", nothing, (*FRESH, "--set", "cy=-1"), 2, ("--set cy: cy must be inside the image",)),
    Trial("width-0", nothing, ("{scene}", "--out", "{out}", "--width", "0"), 2,
          ("--width: width must be a positive integer",)),
    # 6. inconsistent PLY headers: bad data naming the file, no partial scene
    Trial("ply-fewer-faces-declared", ply_face_count(-5), ("{room}", "--out", "{out}", *SMALL), 1,
          (PLY + ": header and data disagree in size", "trailing data", "fits")),
    Trial("ply-more-vertices-declared", ply_vertex_count(+1), ("{room}", "--out", "{out}", *SMALL), 1,
          (PLY + ": header and data disagree in size", "the header declares", "fits")),
    Trial("ply-fewer-vertices-declared", ply_vertex_count(-1), ("{room}", "--out", "{out}", *SMALL), 1,
          (PLY + ": header and data disagree in size", "vertices (a wrong count in the header?)")),
    # 4. resume against other content at the same scene path
    Trial("resume-partial-after-scene-replaced", partial_then_replaced, ("{room}", "--out", "{out}", *SMALL), 1,
          ("{out}/room: holds a render of other content of the scene folder {room}",
           "habitat/info_semantic.json, habitat/mesh_semantic.ply changed")),
    Trial("resume-complete-after-scene-replaced", complete_then_replaced, ("{room}", "--out", "{out}", *SMALL), 1,
          ("{out}/room: holds a render of other content of the scene folder {room}",)),
    # 7. a truncated view file is rendered again
    Trial("resume-with-truncated-png", partial_with_truncated_png, FRESH, 0, (), resumed_to_reference),
    # 10. temp files of a killed run are removed, never output
    Trial("resume-with-stale-temp-files", partial_with_stale_temp_files, FRESH, 0, (), resumed_to_reference),
    # 9. the index keeps the scenes of earlier runs
    Trial("index-merged-with-earlier-run", other_rendered, FRESH, 0, (), merged_index),
    Trial("index-kept-by-a-failed-run", other_rendered_and_bad_scene, ("{bad1}", "--out", "{out}", *SMALL), 1,
          ("{bad1}/habitat/mesh_semantic.ply: truncated file",)),
    # 11. one output folder per scene name, with or without workers, checked before anything is rendered
    Trial("two-scenes-of-one-name", two_rooms_of_one_name, ("{a_room}", "{b_room}", "--out", "{out}", *SMALL), 2,
          ("scenes {a_room} and {b_room} would both be written to {out}/room",)),
    Trial("workers-2-two-scenes-of-one-name", two_rooms_of_one_name,
          ("{a_room}", "{b_room}", "--out", "{out}", *SMALL, "--workers", "2"), 2,
          ("scenes {a_room} and {b_room} would both be written to {out}/room",)),
    # 12. the lock a killed render left is taken over (a second live writer: test_a_second_render_is_refused)
    Trial("stale-lock-of-a-killed-render", stale_scene_lock, FRESH, 0, (), lock_taken_over),
]


@pytest.fixture(scope="module")
def reference(tiny_scenes_dir, tmp_path_factory) -> Path:
    """Uninterrupted renders of both tiny scenes at SMALL (OUT/<scene>/ and OUT/index.json)."""
    ref = tmp_path_factory.mktemp("reference")
    assert cli.main([str(tiny_scenes_dir), "--out", str(ref), *SMALL]) == 0
    return ref


@pytest.mark.parametrize("trial", TRIALS, ids=[t.id for t in TRIALS])
def test_bad_input(trial: Trial, tiny_scenes_dir, reference, tmp_path, capsys):
    scene, other = sorted(p for p in tiny_scenes_dir.iterdir() if p.is_dir())
    w = World(tmp_path, scene, other, reference)
    trial.setup(w)
    names = {"scene": str(scene), "other": str(other), "out": str(w.out), **w.names}
    capsys.readouterr()
    before = tree(w.out)
    status, err = run_cli([a.format_map(names) for a in trial.argv], capsys)
    after = tree(w.out)
    assert status == trial.status, err
    messages = [line for line in err.splitlines() if line.startswith("viewseg-render: ")]
    for fragment in trial.message:
        assert any(fragment.format_map(names) in m for m in messages), (fragment.format_map(names), err)
    assert "Traceback" not in err
    assert bool(messages) == (trial.status != 0), err
    trial.check(w, before, after)


# ---------------------------------------------------------------------------------------------- more than a row


def crash_on_scene_named_crash(scene, out, cfg, progress):
    """Stands in for ``cli._render_one`` (only ever run in a worker process, where ``cli._render_one`` is the real
    one): the process dies, as on a segfault, on the scene named 'crash'."""
    import os

    if scene.name == "crash":
        os._exit(3)
    return cli._render_one(scene, out, cfg, progress)


def test_a_crashed_worker_loses_no_other_scene(tiny_scene_dir, reference, tmp_path, capsys, monkeypatch):
    """A worker process that dies breaks the pool: the scenes not finished are rendered again one process each,
    the crash is reported for its own scene, and the others render."""
    crash = tmp_path / "scenes" / "crash"
    shutil.copytree(tiny_scene_dir, crash)
    monkeypatch.setattr(cli, "_render_one", crash_on_scene_named_crash)
    out = tmp_path / "out"
    status, err = run_cli([tiny_scene_dir, crash, "--out", out, *SMALL, "--workers", "2"], capsys)
    assert status == 1, err
    assert f"viewseg-render: {crash.resolve()}: the worker process rendering it died" in err
    w = World(tmp_path, tiny_scene_dir, tiny_scene_dir, reference)
    after = tree(out)
    assert_reference(w, tiny_scene_dir, after)
    assert index_of(after) == [tiny_scene_dir.name]


def test_scene_format_error_survives_pickling():
    e = pickle.loads(pickle.dumps(SceneFormatError("room/habitat/mesh_semantic.ply", "truncated file")))
    assert isinstance(e, SceneFormatError) and str(e) == "room/habitat/mesh_semantic.ply: truncated file"
    assert e.path == Path("room/habitat/mesh_semantic.ply") and e.problem == "truncated file"


@pytest.mark.parametrize("args, fragment", [
    ((32, 24, -50.0, 50.0, 16.0, 12.0), "fx must be a finite focal length > 0 (pixels), got -50.0"),
    ((32, 24, 50.0, float("nan"), 16.0, 12.0), "fy must be a finite focal length > 0 (pixels), got nan"),
    ((32, 24, 50.0, 50.0, 32.5, 12.0), "cx must be inside the image, 0 <= cx <= width (32), got 32.5"),
    ((32, 24, 50.0, 50.0, 16.0, -0.1), "cy must be inside the image"),
    ((0, 24, 50.0, 50.0, 0.0, 12.0), "width must be a positive integer (pixels), got 0"),
    ((32, 24.5, 50.0, 50.0, 16.0, 12.0), "height must be a positive integer (pixels), got 24.5"),
], ids=["fx-negative", "fy-nan", "cx-outside", "cy-negative", "width-0", "height-not-integer"])
def test_intrinsics_reject_nonsense(args, fragment):
    with pytest.raises(ValueError) as e:
        Intrinsics(*args)
    assert fragment in str(e.value)


def test_a_second_render_is_refused(tiny_scene_dir, reference, tmp_path):
    """Two real processes: the first is stopped in its first file write, holding its locks; a second render into
    the same --out (another trajectory) exits 2 with one line naming the first, and leaves --out as it was; the
    first then ends with the files of an uninterrupted render."""
    out = tmp_path / "out"
    first = killpoints.start_paused("viewseg.render.cli", [tiny_scene_dir, "--out", out, *SMALL], 1, tmp_path / "m")
    first.wait_paused()
    before = tree(out)
    second = subprocess.run([sys.executable, "-m", "viewseg.render.cli", str(tiny_scene_dir), "--out", str(out),
                             *SMALL, "--yaw-jitter", "25", "--seed", "3"], capture_output=True, text=True, timeout=300)
    lines = [ln for ln in second.stderr.splitlines() if ln.startswith("viewseg-render: ")]
    assert second.returncode == 2 and len(lines) == 1 and "Traceback" not in second.stderr, second.stderr
    assert f"being written by pid {first.pid} on host {socket.gethostname()}, started " in lines[0], lines[0]
    assert tree(out) == before
    res = first.go()
    assert res.returncode == 0, res.stderr[-2000:]
    after = tree(out)
    assert_reference(World(tmp_path, tiny_scene_dir, tiny_scene_dir, reference), tiny_scene_dir, after)
    assert {k.split("/")[0] for k in after} == {tiny_scene_dir.name, "index.json"}  # no lock file left
    assert index_of(after) == [tiny_scene_dir.name]


# ---------------------------------------------------------------------------------------------- kill at any write


def test_render_killed_at_any_write_resumes_to_the_same_files(tiny_scene_dir, tmp_path):
    """SIGKILL in the middle of the first write, of a view file and of the contact sheet (the write before the
    final manifest and the index); each rerun ends with the files of an uninterrupted render, byte for byte."""
    args = [tiny_scene_dir, *SMALL, "--float-depth"]
    whole = tmp_path / "whole"
    n = killpoints.count_writes("viewseg.render.cli", [*args, "--out", whole])
    assert n == 3 + 6 * 5 + 5  # manifest, cameras, info; 6 views x 5 files; pairs, transforms, sheet, manifest, index
    expected = tree(whole)
    for kill_at in sorted({1, n // 2, n - 2}):
        out = tmp_path / f"killed-at-{kill_at}"
        res = killpoints.run("viewseg.render.cli", [*args, "--out", out], kill_at)
        assert res.returncode == -9, res.stderr[-2000:]
        assert [p for p in out.rglob("*") if is_temp_file(p)], "the kill left no temp file behind"
        assert cli.main([str(a) for a in [*args, "--out", out]]) == 0
        got = tree(out)
        assert sorted(got) == sorted(expected), kill_at
        assert [k for k in expected if got[k] != expected[k]] == [], kill_at
