"""``viewseg-synth``: write procedural rooms as Replica scene folders.

Example::

    viewseg-synth --out outputs/synth --num-scenes 10 --seed 0
    viewseg-synth --out outputs/bench --num-scenes 1 --faces 1000000 --no-preview

Writes ``OUT/synth_000/ ...`` (``mesh.ply``, ``habitat/mesh_semantic.ply``, ``habitat/info_semantic.json``,
``preview.png``) and ``OUT/scenes.json``, then prints one line per room and the totals.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from viewseg.scenes.synth import ROOM_TYPES, SceneRecord, generate_dataset


def _positive(text: str) -> int:
    v = int(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return v


def _seed(text: str) -> int:
    v = int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-synth",
        description="Generate procedural indoor rooms in Replica's on-disk format (Z-up, metres, quad meshes with "
                    "vertex colours and per-face instance ids), plus an index file OUT/scenes.json.",
    )
    p.add_argument("--out", type=Path, required=True,
                   help="output folder; scene i is written to OUT/synth_{i:03d}/ (created, existing files replaced)")
    p.add_argument("--num-scenes", type=_positive, default=10, help="number of rooms to generate (default: 10)")
    p.add_argument("--seed", type=_seed, default=0,
                   help="dataset seed; scene i depends only on (seed, i), so runs are byte-identical (default: 0)")
    p.add_argument("--faces", type=_positive, default=None, metavar="TARGET",
                   help="subdivide surfaces until every room has at least TARGET quads (e.g. 1000000 for "
                        "benchmarks); default: about 3.5 cm cells, 100-300 k quads per room")
    p.add_argument("--room-types", nargs="+", choices=ROOM_TYPES, default=None, metavar="TYPE",
                   help=f"only these room types, cycled over the scenes (choices: {', '.join(ROOM_TYPES)}; "
                        "default: all)")
    p.add_argument("--preview", action=argparse.BooleanOptionalAction, default=True,
                   help="write OUT/synth_XXX/preview.png (top-down cutaway and a corner view, RGB and classes) "
                        "(default: --preview)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary table")
    return p


def summary_table(records: list[SceneRecord]) -> str:
    """Text table: one row per room and a totals row."""
    head = f"{'scene':<10} {'room type':<12} {'size (m)':<18} {'objects':>7} {'classes':>7} {'faces':>10} {'sec':>6}"
    lines = [head, "-" * len(head)]
    for r in records:
        size = "x".join(f"{s:.2f}" for s in r.size)
        lines.append(f"{r.name:<10} {r.room_type:<12} {size:<18} {r.num_objects:>7} {len(r.classes):>7} "
                     f"{r.num_faces:>10,} {r.seconds:>6.1f}")
    classes = sorted({c for r in records for c in r.classes})
    lines.append("-" * len(head))
    lines.append(f"{len(records)} rooms, {sum(r.num_objects for r in records)} objects, {len(classes)} distinct "
                 f"classes, {sum(r.num_faces for r in records):,} faces, {sum(r.seconds for r in records):.1f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    records = generate_dataset(args.out, args.num_scenes, args.seed, faces_target=args.faces,
                               room_types=tuple(args.room_types) if args.room_types else None,
                               preview=args.preview, progress=not args.quiet)
    if not args.quiet:
        print(summary_table(records))
        print(f"wrote {args.out / 'scenes.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
