"""``viewseg-render``: render Replica-format scenes into a training dataset (see :mod:`viewseg.render.dataset`)."""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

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


def build_parser() -> argparse.ArgumentParser:
    from viewseg.labelmaps import LABEL_SET_NAMES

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
    p.add_argument("--label-set", default="nyu40", choices=LABEL_SET_NAMES, help="label set of semantic/ PNGs")
    p.add_argument("--views", type=int, default=60, help="views per scene along the circling trajectory")
    p.add_argument("--width", type=int, default=1024, help="image width in pixels")
    p.add_argument("--height", type=int, default=768, help="image height in pixels")
    p.add_argument("--hfov", type=float, default=60.0, help="horizontal field of view in degrees")
    p.add_argument("--fx", type=float, default=None, help="focal length in pixels (overrides --hfov)")
    p.add_argument("--fy", type=float, default=None, help="vertical focal length in pixels (default: fx)")
    p.add_argument("--cx", type=float, default=None, help="principal point x in pixels (default: width/2)")
    p.add_argument("--cy", type=float, default=None, help="principal point y in pixels (default: height/2)")
    p.add_argument("--camera-height", type=float, default=1.5, help="camera height above the floor in metres")
    p.add_argument("--radius", type=float, default=None, help="circle radius in metres (default: largest in free space)")
    p.add_argument("--look", default="center", choices=("center", "outward", "along"),
                   help="where cameras look: at the scene centre, away from it, or along the path")
    p.add_argument("--pitch-jitter", type=float, default=0.0, help="uniform pitch jitter in +- degrees")
    p.add_argument("--yaw-jitter", type=float, default=0.0, help="uniform yaw jitter in +- degrees")
    p.add_argument("--pairs-per-scene", type=int, default=None, help="targets per scene (default: every eligible view)")
    p.add_argument("--sources", type=int, default=4, help="source views per target")
    p.add_argument("--min-overlap", type=float, default=0.10, help="minimum view-frustum overlap of a source")
    p.add_argument("--min-translation", type=float, default=0.5, help="a source must be further than this (metres)")
    p.add_argument("--min-rotation", type=float, default=30.0, help="a source must be rotated at least this (degrees)")
    p.add_argument("--seed", type=int, default=0, help="seed of trajectory jitter and pair choice")
    p.add_argument("--backend", default="pyrender", choices=("pyrender", "raycast"),
                   help="pyrender: exact EGL rasteriser (GPU or Mesa llvmpipe); raycast: Open3D reference")
    p.add_argument("--float-depth", action="store_true", help="also write float32 depth (depth_float/*.npy)")
    p.add_argument("--semantic-nerf", action="store_true", help="also write Semantic-NeRF's layout (semantic_nerf/)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (one scene each at a time)")
    p.add_argument("--shard", type=parse_shard, default=(0, 1), metavar="I/N",
                   help="render only scenes I, I+N, I+2N, ... of the sorted list (for job arrays)")
    return p


def config_from_args(args) -> RenderConfig:
    from viewseg.trajectories.circle import CircleConfig
    from viewseg.trajectories.pairs import PairConfig

    return RenderConfig(
        label_set=args.label_set, width=args.width, height=args.height, hfov_deg=args.hfov,
        fx=args.fx, fy=args.fy, cx=args.cx, cy=args.cy, backend=args.backend,
        float_depth=args.float_depth, semantic_nerf=args.semantic_nerf,
        circle=CircleConfig(num_views=args.views, height=args.camera_height, radius=args.radius, look=args.look,
                            pitch_jitter_deg=args.pitch_jitter, yaw_jitter_deg=args.yaw_jitter, seed=args.seed),
        pairs=PairConfig(min_overlap=args.min_overlap, min_translation=args.min_translation,
                         min_rotation_deg=args.min_rotation, num_sources=args.sources,
                         num_targets=args.pairs_per_scene, seed=args.seed),
    )


def _render_one(scene: Path, out: Path, cfg: RenderConfig, progress: bool) -> SceneRenderResult:
    return render_scene(scene, out / scene.name, cfg, progress=progress)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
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
