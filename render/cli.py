"""``viewseg-render``: render Replica-format scenes into a training dataset (see :mod:`viewseg.render.dataset`).

Exit status: 0 when every scene is rendered (or was already complete), 1 when a scene could not be rendered (bad
scene files, an output folder holding something else, a crashed worker: each reported on one line and the other
scenes rendered all the same), 2 for bad options (the message names the option). Every message is one line
``viewseg-render: <message>`` on stderr. ``OUT/index.json`` (``index-shardIofN.json`` with ``--shard``) lists the
complete scenes of every run into OUT: a run adds its scenes to the entries already there.

One writer per output: a run holds the lock (:mod:`viewseg.core.lock`) of its index file and of every scene folder
it renders from start to end, so a second render into the same OUT (or of the same scene) is refused with exit
status 2 and one line naming the first; ``--shard`` jobs of disjoint scenes run side by side. Worker processes
take no lock (the scene they write is locked by this process). Two scenes of one name (``a/room``, ``b/room``)
would share ``OUT/room``: refused before anything is rendered.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from contextlib import ExitStack
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from viewseg.core.config import ConfigError, add_config_arguments, add_set_arguments, config_from_args
from viewseg.core.io import is_temp_file, output_folder_problem, write_json
from viewseg.core.lock import FolderLockedError, hold_folder
from viewseg.data import layout
from viewseg.data.writer import DatasetError
from viewseg.render.dataset import RenderConfig, SceneRenderResult, render_scene

PROG = "viewseg-render"


def find_scenes(paths: list[str]) -> list[Path]:
    """Scene folders from the command line: a scene folder itself (has habitat/mesh_semantic.ply), or a folder
    whose direct subfolders are scenes (e.g. the output of viewseg-synth). Sorted, duplicates removed."""
    found: list[Path] = []
    for p in map(Path, paths):
        if (p / "habitat" / "mesh_semantic.ply").exists():
            found.append(p)
        elif p.is_dir() and (subs := sorted(s for s in p.iterdir() if (s / "habitat" / "mesh_semantic.ply").exists())):
            found.extend(subs)
        else:
            raise SystemExit(f"{PROG}: {p}: not a scene folder (no habitat/mesh_semantic.ply) "
                             "and no scene folders inside it")
    return sorted(dict.fromkeys(p.resolve() for p in found))


def same_name_problem(scenes: list[Path], out: Path) -> str | None:
    """The first two scene folders of one name (both would be written to ``out/<name>``), or None."""
    seen: dict[str, Path] = {}
    for s in scenes:
        if s.name in seen:
            return (f"scenes {seen[s.name]} and {s} would both be written to {out / s.name} (one output folder per "
                    f"scene name); render them into different --out folders or rename one")
        seen[s.name] = s
    return None


def parse_shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shard takes I/N (e.g. 0/4), got {text!r}") from None
    if not (n >= 1 and 0 <= i < n):
        raise argparse.ArgumentTypeError(f"--shard I/N needs 0 <= I < N, got {text!r}")
    return i, n


CONFIG_FLAGS = {
    "--label-set": "label_set", "--views": "circle.num_views", "--width": "width", "--height": "height",
    "--hfov": "hfov_deg", "--fx": "fx", "--fy": "fy", "--cx": "cx", "--cy": "cy", "--camera-height": "circle.height",
    "--radius": "circle.radius", "--look": "circle.look", "--pitch-jitter": "circle.pitch_jitter_deg",
    "--yaw-jitter": "circle.yaw_jitter_deg", "--pairs-per-scene": "pairs.num_targets", "--sources": "pairs.num_sources",
    "--min-overlap": "pairs.min_overlap", "--min-translation": "pairs.min_translation",
    "--min-rotation": "pairs.min_rotation_deg", "--seed": ("circle.seed", "pairs.seed"), "--backend": "backend",
    "--float-depth": "float_depth", "--semantic-nerf": "semantic_nerf",
}
"""The options of ``viewseg-render`` generated from :class:`RenderConfig` fields (every other key: ``--set``)."""


class _Parser(argparse.ArgumentParser):
    """argparse with the command's one-line errors: ``viewseg-render: <message>`` and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Render RGB, exact instance and class labels and planar depth along a circling-agent "
                    "trajectory for each scene, pick source-target pairs as the ViewSeg paper does, and write a "
                    "dataset folder per scene (OUT/<scene>/). Rerunning resumes an interrupted render.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("scenes", nargs="+", metavar="SCENE_DIR",
                   help="Replica-format scene folders, or folders holding them (e.g. viewseg-synth's --out)")
    p.add_argument("--out", required=True, type=Path, help="dataset folder; one subfolder per scene")
    add_config_arguments(p, RenderConfig, CONFIG_FLAGS)
    p.add_argument("--workers", type=int, default=1, help="worker processes (one scene each at a time)")
    p.add_argument("--shard", type=parse_shard, default=(0, 1), metavar="I/N",
                   help="render only scenes I, I+N, I+2N, ... of the sorted list (for job arrays)")
    add_set_arguments(p, "circle.pitch_deg=-5", defaults=RenderConfig())
    return p


# ---------------------------------------------------------------------------------------------- checks of options


def _given(flag: str, argv: list[str]) -> bool:
    return any(a == flag or a.startswith(flag + "=") for a in argv)


def option_message(message: str, argv: list[str], overrides: list[str]) -> str:
    """A config error message with the option that caused it named first: ``--views: num_views must be >= 1,
    got 0`` for an option given in ``argv``, ``--set cx: ...`` for a ``--set`` key; else the message as it is."""
    prefix, sep, rest = message.partition(": ")
    if not sep:
        return message
    flags = {key: flag for flag, keys in CONFIG_FLAGS.items() for key in ((keys,) if isinstance(keys, str) else keys)}
    set_keys = [text.partition("=")[0].strip() for text in overrides]
    for key in dict.fromkeys([*flags, *set_keys]):
        parent, _, name = key.rpartition(".")
        if not (prefix == key or (prefix == (parent or RenderConfig.__name__)
                                  and re.match(rf"{re.escape(name)}\b", rest))):
            continue
        if key in set_keys:  # applied last: it wins over the option
            return f"--set {key}: {rest}"
        if key in flags and _given(flags[key], argv):
            return f"{flags[key]}: {rest}"
    return message


# ---------------------------------------------------------------------------------------------- index of scenes


def index_path(out: Path, shard: tuple[int, int]) -> Path:
    i, n = shard
    return out / f"index-shard{i}of{n}.json" if n > 1 else out / "index.json"


def read_index(path: Path) -> list[str]:
    """The scene names of an index file (``{"scenes": [name, ...]}``); [] when absent; DatasetError naming the file
    when it is something else."""
    if not path.exists():
        return []
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(f"{path}: unreadable scene index ({e}); delete it to rebuild it") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("scenes"), list) or not all(
            isinstance(name, str) for name in doc["scenes"]):
        raise DatasetError(f'{path}: not a scene index (expected {{"scenes": [names]}}); delete it to rebuild it')
    return doc["scenes"]


def _is_complete(scene_out: Path) -> bool:
    try:
        return json.loads((scene_out / layout.MANIFEST).read_text()).get("state") == "complete"
    except (OSError, ValueError, AttributeError):
        return False


def update_index(path: Path, old: list[str], rendered: list[str]) -> list[str]:
    """Write ``path`` with the scenes of ``old`` and ``rendered`` whose folders are complete, sorted, atomically
    (only when that changes it: a failed run leaves it as it was; no empty index where there was none); returns
    the names."""
    names = sorted(name for name in set(old) | set(rendered) if _is_complete(path.parent / name))
    if names != old or (names and not path.exists()):  # else it says what it should already
        for tmp in path.parent.glob(f".{path.name}.*.tmp"):  # a killed run's; only this index file's own
            if is_temp_file(tmp):
                tmp.unlink(missing_ok=True)
        write_json(path, {"scenes": names})
    return names


# ---------------------------------------------------------------------------------------------- rendering


@dataclass
class SceneOutcome:
    """What became of one scene: its result, or the one-line reason it could not be rendered."""

    scene: Path
    result: SceneRenderResult | None = None
    error: str | None = None


def describe_failure(scene: Path, e: BaseException) -> str:
    """One line naming the scene (unless the message does) and the problem; the type for unexpected errors."""
    text = " ".join(str(e).split()) or type(e).__name__
    if not isinstance(e, (ValueError, OSError)):
        text = f"{type(e).__name__}: {text}"
    return text if str(scene) in text else f"{scene}: {text}"


def _render_one(scene: Path, out: Path, cfg: RenderConfig, progress: bool) -> SceneOutcome:
    """Render ``scene`` into ``out/<scene name>``; every error becomes the outcome's message (nothing but
    plain data crosses back from a worker process)."""
    try:
        return SceneOutcome(scene, result=render_scene(scene, out / scene.name, cfg, progress=progress))
    except Exception as e:  # noqa: BLE001 -- reported per scene; the other scenes go on
        return SceneOutcome(scene, error=describe_failure(scene, e))


def _render_alone(scene: Path, out: Path, cfg: RenderConfig, ctx) -> SceneOutcome:
    """``scene`` in a process of its own (after a worker died, so that a crash is pinned on its scene)."""
    try:
        with ProcessPoolExecutor(1, mp_context=ctx) as pool:
            return pool.submit(_render_one, scene, out, cfg, False).result()
    except BrokenProcessPool:
        return SceneOutcome(scene, error=f"{scene}: the worker process rendering it died (crashed or was killed, "
                                         f"e.g. out of memory); rerun with --workers 1 to see why")


def render_all(scenes: list[Path], out: Path, cfg: RenderConfig, workers: int) -> list[SceneOutcome]:
    """Every scene's outcome, in the order of ``scenes``; ``workers`` > 1 renders in spawned processes. When a
    worker process dies, the scenes not finished are rendered again one process each, so the others still
    render and the crash is reported for its own scene."""
    from tqdm import tqdm

    outcomes: dict[Path, SceneOutcome] = {}
    with tqdm(total=len(scenes), desc="scenes", unit="scene") as bar:
        if workers <= 1:
            for s in scenes:
                outcomes[s] = _render_one(s, out, cfg, True)
                bar.update()
            return [outcomes[s] for s in scenes]
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(min(workers, len(scenes)), mp_context=ctx) as pool:
            futs = {pool.submit(_render_one, s, out, cfg, False): s for s in scenes}
            for fut in as_completed(futs):
                s = futs[fut]
                try:
                    outcomes[s] = fut.result()
                except BrokenProcessPool:
                    continue  # rendered again below, alone
                except Exception as e:  # noqa: BLE001 -- e.g. an outcome that could not be sent back
                    outcomes[s] = SceneOutcome(s, error=describe_failure(s, e))
                bar.update()
        for s in scenes:
            if s not in outcomes:
                outcomes[s] = _render_alone(s, out, cfg, ctx)
                bar.update()
    return [outcomes[s] for s in scenes]


def _fail(message: str, status: int) -> int:
    print(f"{PROG}: {message}", file=sys.stderr)
    return status


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    args = build_parser().parse_args(argv)
    try:
        cfg = config_from_args(RenderConfig(), args)
    except ConfigError as e:
        return _fail(option_message(str(e), argv, getattr(args, "overrides", [])), 2)
    if args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}", 2)
    if problem := output_folder_problem(args.out):
        return _fail(f"--out {args.out}: {problem}", 2)
    scenes = find_scenes(args.scenes)
    if problem := same_name_problem(scenes, args.out):  # every shard refuses alike: checked before sharding
        return _fail(problem, 2)
    i, n = args.shard
    scenes = scenes[i::n]
    if not scenes:
        return _fail(f"shard {i}/{n} has no scenes", 0)
    index = index_path(args.out, args.shard)
    created_out = not args.out.exists()
    with ExitStack() as locks:
        try:
            locks.enter_context(hold_folder(index, "the scene index of a render into this --out", print))
            for s in scenes:
                locks.enter_context(hold_folder(args.out / s.name, "scene folder", print))
        except FolderLockedError as e:
            return _fail(str(e), 2)
        try:
            old_index = read_index(index)
        except DatasetError as e:
            return _fail(str(e), 1)
        outcomes = render_all(scenes, args.out, cfg, args.workers)
        results = [o.result for o in outcomes if o.result is not None]
        for r in sorted(results, key=lambda r: r.scene):
            print(f"{r.scene}: {r.num_views} views ({r.rendered} rendered now), {r.num_pairs} pairs -> {r.out_dir}")
        if args.out.is_dir():
            update_index(index, old_index, [r.scene for r in results])
    if created_out and args.out.is_dir() and not any(args.out.iterdir()):
        args.out.rmdir()  # nothing rendered into a folder this run made: leave no trace
    failures = [o.error for o in outcomes if o.error is not None]
    for message in failures:
        _fail(message, 1)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
