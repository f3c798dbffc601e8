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
from dataclasses import dataclass, field
from pathlib import Path

from viewseg.core.config import add_config_arguments
from viewseg.core.lock import FolderLockedError, hold_folder
from viewseg.scenes.synth import ROOM_TYPES, SceneRecord, generate_dataset


@dataclass
class SynthOptions:
    """What viewseg-synth generates; every field is one option."""

    num_scenes: int = 10
    """Number of rooms to generate."""
    seed: int = 0
    """Dataset seed; scene i depends only on (seed, i), so runs are byte-identical."""
    faces: int | None = field(default=None, metadata={"metavar": "TARGET"})
    """Subdivide surfaces until every room has at least TARGET quads (e.g. 1000000 for benchmarks); None = about
    3.5 cm cells, 100-300 k quads per room."""
    room_types: list[str] | None = field(default=None, metadata={"choices": ROOM_TYPES, "metavar": "TYPE"})
    """Only these room types, cycled over the scenes; None = all."""
    preview: bool = True
    """Write OUT/synth_XXX/preview.png (top-down cutaway and a corner view, RGB and classes)."""
    quiet: bool = False
    """No progress bar and no summary table."""


#: The options of viewseg-synth generated from :class:`SynthOptions`.
FLAGS = {"--num-scenes": "num_scenes", "--seed": "seed", "--faces": "faces", "--room-types": "room_types",
         "--[no-]preview": "preview", "--quiet": "quiet"}

#: The values each numeric option accepts: option -> (test, the rule in words); None always passes.
LIMITS = {"--num-scenes": (lambda v: v >= 1, "a positive integer"), "--seed": (lambda v: v >= 0, "an integer >= 0"),
          "--faces": (lambda v: v >= 1, "a positive integer")}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-synth",
        description="Generate procedural indoor rooms in Replica's on-disk format (Z-up, metres, quad meshes with "
                    "vertex colours and per-face instance ids), plus an index file OUT/scenes.json.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True,
                   help="output folder; scene i is written to OUT/synth_{i:03d}/ (created, existing files replaced)")
    add_config_arguments(p, SynthOptions, FLAGS)
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The parsed command line; a usage error (exit status 2, one line naming the option) for a value out of
    range."""
    p = build_parser()
    args = p.parse_args(argv)
    for flag, (ok, rule) in LIMITS.items():
        value = getattr(args, flag[2:].replace("-", "_"))
        if value is not None and not ok(value):
            p.error(f"{flag} must be {rule}, got {value}")
    return args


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
    args = parse_args(argv)
    try:
        with hold_folder(args.out, "scenes folder"):  # one writer per scenes folder
            records = generate_dataset(args.out, args.num_scenes, args.seed, faces_target=args.faces,
                                       room_types=tuple(args.room_types) if args.room_types else None,
                                       preview=args.preview, progress=not args.quiet)
    except FolderLockedError as e:
        print(f"viewseg-synth: {e}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(summary_table(records))
        print(f"wrote {args.out / 'scenes.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
