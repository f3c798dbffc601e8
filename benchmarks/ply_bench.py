"""PLY read (and write) speed on one ~2-million-face Replica-layout scene, every reader on the same file.

Rows:
  plyfile PlyData.read            plyfile's generic path: list properties parsed face by face in Python
  plyfile known_list_len          plyfile's fixed-stride path: memory-mapped, every face checked to have 4 corners
  viewseg core.ply.read_mesh      our reader (plyfile's fixed-stride path + validation + int64/float32 arrays)
  old codec (--old-python)        the numpy codec this replaced (``viewseg.scenes.ply.read_ply`` of an older tree),
                                  run by that tree's interpreter on the same file, in the same session

Every plyfile row copies each property into a NumPy array, so a memory map is not timed as if it were read. The
file is read once before timing (warm page cache). The scene is generated once into a temporary folder
(``habitat/mesh_semantic.ply``: quads with ``object_id``), or given with ``--ply``. Prints a markdown table.

    python benchmarks/ply_bench.py [--faces 2000000] [--repeats 3] [--generic-repeats 1] [--ply FILE]
                                   [--old-python /path/to/old/.venv/bin/python]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np

#: Run by ``--old-python``: the old codec's read (and write) times on argv[1], argv[2] repeats, as JSON.
OLD_CODEC = """
import json, os, sys, tempfile, time
from viewseg.scenes.ply import read_ply, write_ply
path, repeats = sys.argv[1], int(sys.argv[2])
read, write = [], []
for _ in range(repeats):
    t = time.perf_counter(); mesh = read_ply(path); read.append(time.perf_counter() - t)
with tempfile.TemporaryDirectory() as tmp:
    for _ in range(repeats):
        t = time.perf_counter(); write_ply(os.path.join(tmp, "m.ply"), mesh); write.append(time.perf_counter() - t)
print(json.dumps({"read": read, "write": write}))
"""


def timed(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def materialise(data) -> None:
    """Copy every property of every element of a PlyData into memory (lists: one (F, K) array if fixed)."""
    for element in data.elements:
        for p in element.properties:
            col = element.data[p.name]
            np.stack(col) if col.dtype == object else np.array(col)


def old_codec_times(python: str, path: Path, repeats: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    res = subprocess.run([python, "-c", OLD_CODEC, str(path), str(repeats)], capture_output=True, text=True,
                         cwd=tempfile.gettempdir(), env=env, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def row(name: str, times: list[float], baseline: float | None) -> str:
    best = min(times)
    ratio = f"{best / baseline:.2f}x" if baseline else "-"
    return f"| {name} | {len(times)} | {best:.3f} | {np.median(times):.3f} | {ratio} |"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--faces", type=int, default=2_000_000, help="quads of the generated scene")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3, help="timed reads per fast row")
    ap.add_argument("--generic-repeats", type=int, default=1, help="timed reads of plyfile's slow generic path")
    ap.add_argument("--ply", type=Path, default=None, help="benchmark this file instead of a generated scene")
    ap.add_argument("--old-python", default=None, help="interpreter of a tree that still has viewseg.scenes.ply")
    args = ap.parse_args(argv)

    import plyfile

    from viewseg.core.ply import read_mesh, write_mesh

    with tempfile.TemporaryDirectory() as tmp:
        path = args.ply
        if path is None:
            from viewseg.scenes import write_replica_scene
            from viewseg.scenes.synth.generate import generate_scene

            t = time.perf_counter()
            write_replica_scene(Path(tmp) / "scene", generate_scene(args.seed, 0, faces_target=args.faces))
            print(f"(generated the scene in {time.perf_counter() - t:.1f} s)")
            path = Path(tmp) / "scene" / "habitat" / "mesh_semantic.ply"
        mesh = read_mesh(path)  # warms the page cache
        k = mesh.faces.shape[1]
        known = {"face": {"vertex_indices": k, "vertex_index": k}}

        times = {
            "generic": timed(lambda: materialise(plyfile.PlyData.read(str(path))), args.generic_repeats),
            "known": timed(lambda: materialise(plyfile.PlyData.read(str(path), known_list_len=known)), args.repeats),
            "ours": timed(lambda: read_mesh(path), args.repeats),
        }
        out = Path(tmp) / "written.ply"
        kw = dict(normals=mesh.normals, alpha=mesh.alpha, object_ids=mesh.object_ids)
        times["ours_write"] = timed(lambda: write_mesh(out, mesh.vertices, mesh.colors, mesh.faces, **kw),
                                    args.repeats)
        old = old_codec_times(args.old_python, path, args.repeats) if args.old_python else None
        size = path.stat().st_size

    base = min(old["read"]) if old else None
    print(f"# ply_bench: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), "
          f"plyfile {metadata.version('plyfile')}, numpy {np.__version__}")
    print(f"file: {path.name}, {size / 1e6:.1f} MB, {len(mesh.vertices):,} vertices, {len(mesh.faces):,} faces "
          f"of {k} corners{', object_id' if mesh.object_ids is not None else ''}")
    print("| reader | runs | best (s) | median (s) | best / old codec |")
    print("|---|---|---|---|---|")
    print(row("plyfile PlyData.read (generic, per face)", times["generic"], base))
    print(row(f"plyfile known_list_len={k} (fixed stride, mmap)", times["known"], base))
    print(row("viewseg core.ply.read_mesh", times["ours"], base))
    if old:
        print(row("old codec viewseg.scenes.ply.read_ply", old["read"], base))
    print("\n| writer | runs | best (s) | median (s) | best / old codec |")
    print("|---|---|---|---|---|")
    wbase = min(old["write"]) if old else None
    print(row("viewseg core.ply.write_mesh", times["ours_write"], wbase))
    if old:
        print(row("old codec viewseg.scenes.ply.write_ply", old["write"], wbase))


if __name__ == "__main__":
    main()
