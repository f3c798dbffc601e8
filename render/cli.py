"""``viewseg-render``: render Replica-format scenes into a training dataset (see :mod:`viewseg.render.dataset`)."""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from viewseg.core.config import ConfigError, add_config_arguments, add_set_arguments, config_from_args
from viewseg.render.dataset import RenderConfig, SceneRenderResult, render_scene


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
            raise SystemExit(f"viewseg-render: {p}: not a scene folder (no habitat/mesh_semantic.ply) "
                             "and no scene folders inside it")
    return sorted(dict.fromkeys(p.resolve() for p in found))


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-render",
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


def _render_one(scene: Path, out: Path, cfg: RenderConfig, progress: bool) -> SceneRenderResult:
    return render_scene(scene, out / scene.name, cfg, progress=progress)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        cfg = config_from_args(RenderConfig(), args)
    except ConfigError as e:
        print(f"viewseg-render: {e}", file=sys.stderr)
        return 2
    scenes = find_scenes(args.scenes)
    i, n = args.shard
    scenes = scenes[i::n]
    if not scenes:
        print(f"viewseg-render: shard {i}/{n} has no scenes", file=sys.stderr)
        return 0
    from tqdm import tqdm

    args.out.mkdir(parents=True, exist_ok=True)
    results: list[SceneRenderResult] = []
    failures: list[tuple[Path, BaseException]] = []
    bar = tqdm(total=len(scenes), desc="scenes", unit="scene")
    if args.workers <= 1:
        for s in scenes:
            try:
                results.append(_render_one(s, args.out, cfg, True))
            except (ValueError, OSError) as e:
                failures.append((s, e))
            bar.update()
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool:
            futs = {pool.submit(_render_one, s, args.out, cfg, False): s for s in scenes}
            for fut in as_completed(futs):
                try:
                    results.append(fut.result())
                except (ValueError, OSError) as e:
                    failures.append((futs[fut], e))
                bar.update()
    bar.close()
    for r in sorted(results, key=lambda r: r.scene):
        print(f"{r.scene}: {r.num_views} views ({r.rendered} rendered now), {r.num_pairs} pairs -> {r.out_dir}")
    index = args.out / f"index-shard{i}of{n}.json" if n > 1 else args.out / "index.json"
    index.write_text(json.dumps({"scenes": sorted(r.scene for r in results)}, indent=1) + "\n")
    for s, e in failures:
        print(f"viewseg-render: {s}: {e}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
