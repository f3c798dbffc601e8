"""Noisy-camera robustness studies: every model at every source-camera noise level, one table and one plot.

The paper's experiment (supplementary, "Noisy Camera Experiment"): source cameras perturbed by up to 10 deg about
each axis; a model trained with exact cameras loses accuracy, one trained with noisy cameras recovers it.
:func:`run_study` evaluates each checkpoint at each level with :func:`viewseg.eval.evaluate.evaluate`; the noise of
a pair is keyed by ``"scene:target"`` and the study's seed, so every model sees the *same* perturbed cameras at a
given level (and the draws of two levels differ only in scale: the angles are ``a * u`` with the same ``u``).

Study folder::

    robustness.md     mIoU and depth L1 per model (rows) and noise level (columns), then every metric in long form
    robustness.csv    long form: one row per (model, noise level), every semantic and depth metric
    robustness.json   the same, plus the study's settings
    robustness.png    mIoU and depth L1 against the noise level, one line per model
    runs/<model>/noise<A>/metrics.json   one evaluation each; reused when the settings and the checkpoint file
                                         (path, size, modification time) match (resumable)
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from viewseg.eval.metrics import DepthMetrics, SemanticMetrics, format_metric, json_ready, markdown_table
from viewseg.core.io import atomic_write
from viewseg.trajectories.noise import CameraNoise

#: The paper's levels: exact cameras up to its 10 deg.
DEFAULT_LEVELS: tuple[float, ...] = (0.0, 2.5, 5.0, 7.5, 10.0)

#: CSV / JSON columns of a row: (column name, SemanticMetrics or DepthMetrics field).
SEMANTIC_FIELDS = ("miou", "fwiou", "macc", "pacc", "iou_things", "iou_stuff")
DEPTH_FIELDS = ("l1", "rel", "delta1", "delta2", "delta3")


@dataclass(frozen=True)
class StudySettings:
    """What an evaluation of the study depends on (a saved result is reused only when all of it matches)."""

    dataset: str
    scenes: list[str] | None
    max_pairs: int | None
    width: int | None
    height: int | None
    label_set: str | None
    noise_seed: int
    translation_m: float
    inference: str = "fast"


@dataclass(frozen=True)
class RobustnessRow:
    """One model at one noise level."""

    model: str
    checkpoint: str
    noise_deg: float
    num_pairs: int
    semantic: SemanticMetrics
    depth: DepthMetrics

    @classmethod
    def of(cls, model: str, checkpoint: str, noise_deg: float, result) -> "RobustnessRow":
        """The row of one :class:`~viewseg.eval.evaluate.EvalResult`."""
        return cls(model, checkpoint, noise_deg, result.num_pairs, result.semantic, result.depth)

    def flat(self) -> dict:
        """The CSV row: model, noise_deg, num_pairs, then every semantic and depth field."""
        out = {"model": self.model, "noise_deg": self.noise_deg, "num_pairs": self.num_pairs}
        out.update({f: getattr(self.semantic, f) for f in SEMANTIC_FIELDS})
        out.update({f"depth_{f}": getattr(self.depth, f) for f in DEPTH_FIELDS})
        return out


@dataclass(frozen=True)
class RobustnessResult:
    """Every row of a study, models in the given order, levels ascending."""

    rows: list[RobustnessRow]
    models: list[str]
    levels: list[float]
    settings: StudySettings

    def get(self, model: str, level: float) -> RobustnessRow:
        for r in self.rows:
            if r.model == model and r.noise_deg == level:
                return r
        raise KeyError((model, level))


def parse_levels(text: str) -> list[float]:
    """``"0,2.5,5"`` -> ``[0.0, 2.5, 5.0]`` (sorted, unique); ValueError naming the bad entry."""
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"noise level {part!r} is not a number (expected e.g. 0,2.5,5,7.5,10)") from None
        if problem := CameraNoise.problem(v, names={"rotation_deg": "noise level"}):
            raise ValueError(problem)
        out.append(v)
    if not out:
        raise ValueError("no noise levels given")
    return sorted(set(out))


def parse_models(specs: Sequence[str]) -> dict[str, str]:
    """``["runs/ft", "noisy=runs/ft_noise"]`` -> ``{"ft": "runs/ft", "noisy": "runs/ft_noise"}``.

    A model's name is ``NAME=`` when given, else the run folder's name (or the checkpoint file's stem).
    """
    out: dict[str, str] = {}
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep:
            path = spec
            p = Path(spec)
            name = p.parent.parent.name if p.suffix == ".ckpt" and p.parent.name == "checkpoints" else (
                p.stem if p.suffix == ".ckpt" else p.name)
        if not name:
            raise ValueError(f"{spec!r}: empty model name")
        if name in out:
            raise ValueError(f"model name {name!r} given twice (name them NAME=PATH)")
        out[name] = path
    return out


def _level_dir(out_dir: Path, model: str, level: float) -> Path:
    return out_dir / "runs" / model / f"noise{level:g}"


def _checkpoint_id(path: Path) -> str:
    """The checkpoint's resolved path, size and modification time: a retrained checkpoint is evaluated again."""
    st = path.stat()
    return f"{path.resolve()}:{st.st_size}:{st.st_mtime_ns}"


def _load_saved(path: Path, settings: StudySettings, checkpoint: str) -> dict | None:
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if doc.get("study_settings") != asdict(settings) or doc.get("checkpoint") != checkpoint:
        return None
    return doc


def run_study(
    checkpoints: Mapping[str, str | Path],
    dataset: str | Path,
    levels: Sequence[float] = DEFAULT_LEVELS,
    out_dir: str | Path = "robustness",
    scenes: Sequence[str] | None = None,
    max_pairs: int | None = None,
    size: tuple[int, int] | None = None,
    label_set: str | None = None,
    noise_seed: int = 0,
    translation_m: float = 0.0,
    device: str = "cpu",
    inference: str = "fast",
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> RobustnessResult:
    """Evaluate every checkpoint at every level, write the study folder (module docstring) and return it.

    Args:
        checkpoints: ``{model name: checkpoint file or run folder}``, in table order.
        size: (width, height) of the evaluation; default each run's training resolution.
        inference: ViewSeg's whole-image rendering, ``fast`` or ``exact`` (:func:`viewseg.eval.evaluate.load_model`).
    """
    from viewseg.eval.evaluate import EvalResult, eval_dataset, evaluate, load_model, write_report
    from viewseg.model.checkpoint import resolve_checkpoint

    out = Path(out_dir)
    settings = StudySettings(str(Path(dataset).resolve()), list(scenes) if scenes else None, max_pairs,
                             size[0] if size else None, size[1] if size else None, label_set, int(noise_seed),
                             float(translation_m), inference)
    levels = sorted(float(a) for a in levels)
    rows: list[RobustnessRow] = []
    for name, ckpt in checkpoints.items():
        ckpt_path = resolve_checkpoint(ckpt)
        model = run_cfg = ds = None
        for level in levels:
            level_dir = _level_dir(out, name, level)
            doc = _load_saved(level_dir / "metrics.json", settings, _checkpoint_id(ckpt_path))
            if doc is None:
                if model is None:
                    model, run_cfg = load_model(ckpt_path, device, inference=inference)
                    ds = eval_dataset(dataset, run_cfg, scenes, label_set, size, max_pairs)
                log(f"robustness: {name} at {level:g} deg ({len(ds)} pairs)")
                noise = CameraNoise(level, translation_m if level > 0 else 0.0, noise_seed)
                res = evaluate(model, ds, noise, progress=progress)
                extra = {"study_settings": asdict(settings), "checkpoint": _checkpoint_id(ckpt_path)}
                write_report(res, level_dir, name, extra=extra)
            else:
                log(f"robustness: {name} at {level:g} deg: reusing {level_dir / 'metrics.json'}")
                res = EvalResult.from_dict(doc)
            rows.append(RobustnessRow.of(name, str(ckpt_path), level, res))
    result = RobustnessResult(rows, list(checkpoints), levels, settings)
    write_study(result, out)
    return result


# ---------------------------------------------------------------------------------------------- outputs


def pivot_table(result: RobustnessResult, field: str, depth: bool = False) -> str:
    """Markdown: models as rows, noise levels as columns, one metric in the cells."""
    head = "| model | " + " | ".join(f"{a:g} deg" for a in result.levels) + " |"
    lines = [head, "|" + "---|" * (len(result.levels) + 1)]
    for m in result.models:
        cells = [format_metric(getattr(result.get(m, a).depth if depth else result.get(m, a).semantic, field))
                 for a in result.levels]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def study_markdown(result: RobustnessResult) -> str:
    """The text of ``robustness.md``."""
    s = result.settings
    n = result.rows[0].num_pairs if result.rows else 0
    parts = [
        "# Noisy-camera robustness",
        "",
        f"Source cameras perturbed by angles from U[-a, a] deg about each camera's X, Y, Z axes (target exact); "
        f"noise seed {s.noise_seed}, the same draws for every model; {n} pairs of {s.dataset}"
        + (f" (scenes {', '.join(s.scenes)})" if s.scenes else "") + ".",
        "",
        "## mIoU (%)",
        "",
        pivot_table(result, "miou"),
        "",
        "## Depth L1 (m)",
        "",
        pivot_table(result, "l1", depth=True),
        "",
        "## All metrics",
        "",
        markdown_table({f"{r.model} @ {r.noise_deg:g} deg": (r.semantic, r.depth) for r in result.rows},
                       compact=True),
    ]
    return "\n".join(parts)


def study_csv(result: RobustnessResult) -> str:
    """The text of ``robustness.csv`` (long form)."""
    buf = io.StringIO()
    rows = [r.flat() for r in result.rows]
    w = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["model", "noise_deg"], lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if isinstance(v, float) and v != v else v) for k, v in r.items()})
    return buf.getvalue()


def plot_study(result: RobustnessResult, path: str | Path) -> Path:
    """``robustness.png``: mIoU (left) and depth L1 (right) against the noise level, one line per model."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.6), dpi=120)
    FigureCanvasAgg(fig)
    ax_iou, ax_l1 = fig.subplots(1, 2)
    for m in result.models:
        rs = [result.get(m, a) for a in result.levels]
        ax_iou.plot(result.levels, [r.semantic.miou for r in rs], marker="o", label=m)
        ax_l1.plot(result.levels, [r.depth.l1 for r in rs], marker="o", label=m)
    for ax, title, unit in ((ax_iou, "mIoU", "%"), (ax_l1, "depth L1", "m")):
        ax.set_xlabel("source-camera noise a (deg per axis)")
        ax.set_ylabel(f"{title} ({unit})")
        ax.set_title(f"{title} vs camera noise")
        ax.set_xticks(result.levels)
        ax.grid(alpha=0.3)
    ax_iou.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    with atomic_write(path) as f:
        f.write(buf.getvalue())
    return path


def write_study(result: RobustnessResult, out_dir: str | Path) -> dict[str, Path]:
    """Write robustness.md / .csv / .json / .png into ``out_dir`` (atomically); returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / "robustness.md", "csv": out / "robustness.csv", "json": out / "robustness.json",
             "png": out / "robustness.png"}
    doc = {"settings": asdict(result.settings), "models": result.models, "levels": result.levels,
           "rows": [{**r.flat(), "checkpoint": r.checkpoint} for r in result.rows]}
    doc = json_ready(doc)
    for key, text in (("md", study_markdown(result)), ("csv", study_csv(result)),
                      ("json", json.dumps(doc, indent=1) + "\n")):
        with atomic_write(paths[key]) as f:
            f.write(text.encode())
    plot_study(result, paths["png"])
    return paths
