"""``viewseg-compare``: one table from several evaluations (viewseg-eval, viewseg-baselines report folders).

Each argument is a report folder holding ``metrics.json`` (``NAME=DIR`` names its row; default: the model name
saved in the report). Rows must come from the same pairs: reports with other pair counts or label sets are refused,
since their numbers are not comparable.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from viewseg.core.config import add_config_arguments
from viewseg.eval.evaluate import EvalResult
from viewseg.eval.metrics import DepthMetrics, SemanticMetrics, markdown_table
from viewseg.eval.robustness import DEPTH_FIELDS, SEMANTIC_FIELDS
from viewseg.core.io import atomic_write


@dataclass(frozen=True)
class Report:
    """One saved evaluation."""

    name: str
    path: Path
    num_pairs: int
    label_set: str
    camera_noise_deg: float
    semantic: SemanticMetrics
    depth: DepthMetrics


class ReportError(ValueError):
    """A report folder that cannot be read or compared (the message names it)."""


def read_report(spec: str) -> Report:
    """``DIR`` or ``NAME=DIR`` -> the :class:`Report` of ``DIR/metrics.json``."""
    name, sep, folder = spec.partition("=")
    if not sep:
        name, folder = "", spec
    path = Path(folder) / "metrics.json"
    if not path.is_file():
        raise ReportError(f"{path}: no metrics.json (write one with viewseg-eval or viewseg-baselines)")
    try:
        doc = json.loads(path.read_text())
        res = EvalResult.from_dict(doc)
        return Report(name or doc.get("model") or Path(folder).name, path, res.num_pairs, res.label_set,
                      res.camera_noise_deg, res.semantic, res.depth)
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ReportError(f"{path}: not a viewseg metrics report ({type(e).__name__}: {e})") from e


def compare(reports: list[Report]) -> tuple[str, str]:
    """(markdown, csv) of the reports, in the given order; ReportError when they are not comparable."""
    if not reports:
        raise ReportError("no reports given")
    ref = reports[0]
    for r in reports[1:]:
        if (r.num_pairs, r.label_set) != (ref.num_pairs, ref.label_set):
            raise ReportError(f"{r.path}: {r.num_pairs} pairs of label set {r.label_set}, but {ref.path} has "
                              f"{ref.num_pairs} pairs of {ref.label_set}: not comparable")
    names = [r.name for r in reports]
    if len(set(names)) != len(names):
        raise ReportError(f"two rows share a name in {names}; name them NAME=DIR")
    md = markdown_table({r.name: (r.semantic, r.depth) for r in reports}, compact=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["model", "camera_noise_deg", "num_pairs", *SEMANTIC_FIELDS, *(f"depth_{f}" for f in DEPTH_FIELDS)])
    for r in reports:
        vals = [getattr(r.semantic, f) for f in SEMANTIC_FIELDS] + [getattr(r.depth, f) for f in DEPTH_FIELDS]
        w.writerow([r.name, r.camera_noise_deg, r.num_pairs, *("" if v != v else v for v in vals)])
    return md, buf.getvalue()


@dataclass
class CompareOptions:
    """How viewseg-compare writes its table; every field is one option."""

    title: str = "Novel-view semantics and depth"
    """Heading of the markdown file."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="viewseg-compare",
        description="One table (markdown + CSV) of several evaluations of the same pairs, in the paper's column "
                    "order: pass the report folders of viewseg-eval / viewseg-baselines (each holds metrics.json).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog="example:\n  viewseg-compare pretrained=results/pretrain finetuned=results/finetune "
               "results/baselines/cloudseg results/baselines/oracle --out results/table.md",
    )
    p.add_argument("reports", nargs="+", metavar="[NAME=]DIR", help="report folders, one table row each")
    p.add_argument("--out", type=Path, default=None, help="write the markdown table here (and the CSV beside it)")
    add_config_arguments(p, CompareOptions, {"--title": "title"})
    return p


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 on success, 1 for a report that cannot be read or compared (one line naming it)."""
    args = build_parser().parse_args(argv)
    try:
        reports = [read_report(s) for s in args.reports]
        md, table_csv = compare(reports)
    except ReportError as e:  # an unreadable or mismatched report: bad data
        print(f"viewseg-compare: {e}", file=sys.stderr)
        return 1
    print(md)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        head = f"# {args.title}\n\n{reports[0].num_pairs} pairs, label set {reports[0].label_set}.\n\n"
        with atomic_write(args.out) as f:
            f.write((head + md).encode())
        with atomic_write(args.out.with_suffix(".csv")) as f:
            f.write(table_csv.encode())
        print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
