"""Model quality on held-out rooms nobody tuned on: the paper's four findings, each with a 95% bootstrap interval.

    python benchmarks/quality.py --seed S [--out DIR] [--budget full|smoke] [--preset cpu-quality]
        [--finetune-preset PRESET] [--pretrain-steps P] [--finetune-steps F] [--train-seeds K] [--ablations]
    make quality SEED=S [QUALITY_ARGS="--finetune-steps 300"]

The stages (each resumable: a rerun skips what is done):

1. rooms from ``--seed`` (``viewseg-synth``) in two domains, as the paper's Hypersim -> Replica: pre-training rooms
   (:data:`SOURCE_TYPES`), and rooms of the other types split into fine-tuning and held-out test rooms;
2. rendering (``viewseg-render``);
3. the 2D network (``viewseg-train-2d`` on the pre-training and fine-tuning rooms): the initialisation of ViewSeg's
   encoder, CloudSeg's labels and depth, the target-view oracle;
4. ViewSeg pre-trained (``--preset``), then fine-tuned from it twice (``--finetune-preset``, default
   ``<preset>-finetune`` when there is one) on the fine-tuning rooms: with exact and with 10-deg noisy source cameras;
5. every evaluation on the test rooms' pairs at one resolution with the same metrics
   (:func:`viewseg.eval.evaluate.evaluate`), kept in ``eval/<row>.npz`` + ``eval/<row>.json`` and reused while its
   checkpoint file and settings are unchanged.

The findings (:data:`FINDINGS`), each ``a - b`` over the test pairs with a paired percentile-bootstrap 95% interval
(:mod:`viewseg.eval.bootstrap`), its direction and whether the interval excludes 0:

1. fine-tuned vs pre-trained only (clean cameras);
2. noise-trained vs pre-trained only, both with 10-deg source-camera noise: the paper's noisy-camera table (its
   supplement: the Hypersim model without fine-tuning vs fine-tuned on noisy Replica, both tested with noise);
3. ViewSeg (fine-tuned) vs CloudSeg;
4. 4 source views vs 1 (the fine-tuned model given only the first source view of each pair).

Noise-trained vs clean-trained, both at 10 deg, is reported the same way as a row of its own (:data:`COMPARISONS`),
not a finding: the paper does not claim it. The intervals cover the test pairs, not the training: ``--train-seeds K``
repeats both fine-tunings with ``optim.seed`` 1 .. K-1, and each comparison then takes the runs' means, with an
interval drawn over the runs as well as the pairs (:func:`viewseg.eval.bootstrap.run_bootstrap`).

Output folder (``--out``, default ``outputs/quality/seed<S>``): ``results.md`` and ``results.json`` (every metric
row, the findings, the reported comparisons, the settings and the time), ``timings.json`` (each stage's seconds,
summed over the invocations on the folder), ``robustness.png`` (clean- and noise-trained at :data:`LEVELS`),
``figures/`` (the paper's panels for the first test pairs), plus ``scenes/``, ``dataset/``, ``runs/`` and ``eval/``.
With other ``--pretrain-steps`` / ``--finetune-steps`` than the budget's, the runs, rows and outputs carry the
counts (``runs/finetune-p300-f600``, ``results-p300-f600.md``: :func:`length_tags`) beside the default ones.
``--device`` (default auto: CUDA when there is one) is where every training and evaluation runs. Measured results:
``docs/quality.md``; the recipe's levers: ``docs/experiments.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path

#: The four findings: (key, title, model a, model b); the paper's direction is a > b in mIoU.
FINDINGS = (
    ("finetune", "fine-tuned vs pre-trained only", "finetuned", "pretrained"),
    ("noise-paper", "noise-trained vs pre-trained only, at 10 deg noise (the paper's noisy-camera table)",
     "noise10@10", "pretrained@10"),
    ("cloudseg", "ViewSeg vs CloudSeg", "finetuned", "cloudseg"),
    ("views", "4 source views vs 1", "finetuned", "finetuned-1view"),
)
#: Comparisons reported as the findings are, but not findings: the paper claims nothing about them.
COMPARISONS = (
    ("noise", "noise-trained vs clean-trained, at 10 deg noise", "noise10@10", "finetuned@10"),
)
LEVELS = (0.0, 2.5, 5.0, 7.5, 10.0)
#: The rows that the findings take from the fine-tuned runs, evaluated again for every further training seed
#: (``--train-seeds``) as ``<row>-seed<k>``: (row, run, source-camera noise in degrees, max source views).
SEEDED_ROWS = (("finetuned", "finetune", 0.0, None), ("finetuned-1view", "finetune", 0.0, 1),
               ("finetuned@10", "finetune", 10.0, None), ("noise10@10", "finetune-noise10", 10.0, None))

#: The two domains (the paper: Hypersim for pre-training, Replica for fine-tuning and test): pre-training rooms are
#: of these types; fine-tuning and test rooms of the others, whose objects (kitchen, dining and bathroom fixtures)
#: the pre-training rooms mostly lack.
SOURCE_TYPES = ("bedroom", "living_room", "office")
TARGET_TYPES = ("kitchen", "dining_room", "bathroom")

#: ``--ablations``: pre-training runs of ablation_steps each, one lever changed from the preset (name, --set
#: overrides, whether the encoder starts from the 2D network).
ABLATIONS = (
    ("preset", [], True),
    ("no encoder init", [], False),
    ("batch norm frozen", ["model.freeze_encoder_bn=true"], True),
    ("relu density", ["model.density_activation=relu"], True),
    ("constant lr", ["optim.warmup_steps=0", "optim.lr_schedule=constant"], True),
    ("256 rays, 32+32 samples", ["data.rays_per_image=256", "model.n_coarse=32", "model.n_fine=32"], True),
    ("+ depth loss 0.1", ["model.depth_weight=0.1"], True),
    ("semantic weight 1.0", ["model.semantic_weight=1.0"], True),
    ("no source-view rays", ["data.source_rays_per_image=0"], True),
    ("samples over 0.1-10 m", ["model.far=10"], True),
    ("no semantic skip", ["model.semantic_skip=false", "model.semantic_skip_pool=mean"], True),
    ("mean skip pool", ["model.semantic_skip_pool=mean"], True),
)


@dataclass(frozen=True)
class Budget:
    """Sizes of one benchmark run."""

    pretrain_rooms: int
    finetune_rooms: int
    test_rooms: int
    views: int
    """Rendered views per room (each room then has about this many source-target pairs)."""
    render_width: int
    render_height: int
    seg2d_steps: int
    pretrain_steps: int
    finetune_steps: int
    test_pairs_per_room: int
    eval_width: int
    eval_height: int
    figures: int
    ablation_steps: int


BUDGETS = {
    # the benchmark: 3 test rooms x 20 pairs; 12 fine-tuning rooms, as the paper's 12 Replica training scenes (why
    # these sizes, and what they cost: docs/experiments.md, docs/quality.md)
    "full": Budget(6, 12, 3, 40, 320, 240, seg2d_steps=1500, pretrain_steps=300, finetune_steps=600,
                   test_pairs_per_room=20, eval_width=64, eval_height=48, figures=4, ablation_steps=300),
    # the test suite's run: tiny sizes, minutes
    "smoke": Budget(1, 1, 1, 12, 128, 96, seg2d_steps=2, pretrain_steps=2, finetune_steps=2,
                    test_pairs_per_room=3, eval_width=32, eval_height=16, figures=1, ablation_steps=2),
}


def _bin(name: str) -> str:
    here = Path(sys.executable).parent / name
    return str(here) if here.exists() else name


@contextmanager
def timed(out: Path, stage: str):
    """Add the seconds spent in the block, also when it fails or is interrupted, to ``stage`` in
    ``out/timings.json`` ({stage: seconds}, in first-run order): summed over every invocation on this output folder,
    so that a benchmark run in several invocations (it resumes) reports its whole time."""
    from viewseg.core.io import read_json, write_json

    t = time.perf_counter()
    try:
        yield
    finally:
        path = out / "timings.json"
        done = read_json(path) if path.is_file() else {}
        done[stage] = done.get(stage, 0.0) + time.perf_counter() - t
        write_json(path, done)


def _run(cmd: list[str], log, out: Path, stage: str) -> None:
    """Run a command (failing on a non-zero exit), its time added to ``stage`` (:func:`timed`)."""
    log("$ " + " ".join(cmd))
    with timed(out, stage):
        subprocess.run(cmd, check=True)


def _num_rooms(seed: int, b: Budget) -> int:
    """Rooms to generate so that there are enough of each domain (the generator cycles the room types)."""
    from viewseg.scenes.synth.generate import room_type_for

    n, src, tgt = 0, 0, 0
    while src < b.pretrain_rooms or tgt < b.finetune_rooms + b.test_rooms:
        t = room_type_for(seed, n)
        src, tgt, n = src + (t in SOURCE_TYPES), tgt + (t in TARGET_TYPES), n + 1
    return n


def _rooms(out: Path, b: Budget) -> tuple[list[str], list[str], list[str]]:
    """(pre-training, fine-tuning, test) room names, from the generator's index ``scenes/scenes.json``: the test
    rooms are the first target-domain rooms, so that they do not depend on the number of fine-tuning rooms."""
    records = json.loads((out / "scenes" / "scenes.json").read_text())["scenes"]
    src = [r["name"] for r in records if r["room_type"] in SOURCE_TYPES][:b.pretrain_rooms]
    tgt = [r["name"] for r in records if r["room_type"] in TARGET_TYPES]
    return src, tgt[b.test_rooms:b.test_rooms + b.finetune_rooms], tgt[:b.test_rooms]


def prepare_data(out: Path, seed: int, b: Budget, log) -> None:
    """Rooms from the seed, rendered with the default trajectory and pair selection (both resumable)."""
    n = _num_rooms(seed, b)
    if not (out / "scenes" / "scenes.json").is_file() or not all(
            (out / "scenes" / f"synth_{i:03d}").is_dir() for i in range(n)):
        _run([_bin("viewseg-synth"), "--out", str(out / "scenes"), "--num-scenes", str(n), "--seed", str(seed),
              "--quiet"], log, out, "rooms")
    used = [str(out / "scenes" / name) for rooms in _rooms(out, b) for name in rooms]  # not the unused rooms
    _run([_bin("viewseg-render"), *used, "--out", str(out / "dataset"), "--width", str(b.render_width),
          "--height", str(b.render_height), "--views", str(b.views), "--workers", "2"], log, out, "rendering")


def train_seg2d(out: Path, b: Budget, preset: str, log, device: str = "auto") -> Path:
    """The 2D network (baselines, and the initialisation of ViewSeg's encoder) on the pre-training and fine-tuning
    rooms, with the ViewSeg encoder's architecture and training resolution."""
    from viewseg.train.config import preset as get_preset

    pre, ft, _ = _rooms(out, b)
    p = get_preset(preset)
    run = out / "runs" / "seg2d"
    _run([_bin("viewseg-train-2d"), "--data", str(out / "dataset"), "--scenes", *pre, *ft, "--out", str(run),
          "--steps", str(b.seg2d_steps), "--backbone", p.model.backbone, "--width", str(p.data.width),
          "--height", str(p.data.height), "--set", f"device={device}", "--no-progress", "--resume"], log, out,
         "2D network")
    return run


def length_tags(b: Budget, base: Budget) -> tuple[str, str]:
    """(pre-training tag, fine-tuning tag): ``""`` at ``base``'s step counts (the named budget's), else the counts
    that differ, ``-p<P>`` and ``-p<P>`` or ``-p<P>-f<F>``. They suffix the names of the runs, the evaluation rows
    and the outputs of a benchmark run with other ``--pretrain-steps`` / ``--finetune-steps``, so that it sits
    beside the default one in the same folder and replaces none of its files."""
    p = "" if b.pretrain_steps == base.pretrain_steps else f"-p{b.pretrain_steps}"
    f = p if b.finetune_steps == base.finetune_steps else f"-p{b.pretrain_steps}-f{b.finetune_steps}"
    return p, f


def run_names(b: Budget, base: Budget, seeds: int = 1) -> dict[str, str]:
    """Folder names under ``runs/`` of the benchmark's trainings. At ``base``'s step counts (the named budget's):
    ``seg2d``, ``pretrain``, ``finetune``, ``finetune-noise10``. With other ``--pretrain-steps`` or
    ``--finetune-steps`` the names carry the counts (:func:`length_tags`: ``pretrain-p400``,
    ``finetune-p400-f600``, ...), so a rerun with other lengths trains new runs on their own schedules next to the
    old ones instead of resuming them. With ``seeds`` = K > 1 the fine-tunings of training seeds 1 .. K-1 are
    ``finetune-seed<k>`` and ``finetune-noise10-seed<k>`` (keys as names, before any length tag)."""
    p, f = length_tags(b, base)
    names = {"seg2d": "seg2d", "pretrain": f"pretrain{p}"}
    for k in range(seeds):
        for run in ("finetune", "finetune-noise10"):
            names[seeded(run, k)] = seeded(f"{run}{f}", k)
    return names


def seeded(name: str, k: int) -> str:
    """The name of a fine-tuned run or row (``finetune``, ``noise10@10``, ...) for training seed ``k``: itself for
    seed 0 (the benchmark's default run), else ``<name>-seed<k>``."""
    return name if k == 0 else f"{name}-seed{k}"


def default_finetune_preset(preset: str) -> str:
    """The fine-tunings' preset for pre-training preset ``preset``: ``<preset>-finetune`` when there is one (e.g.
    cpu-quality-finetune), else ``preset`` itself."""
    from viewseg.train.config import PRESETS

    return f"{preset}-finetune" if f"{preset}-finetune" in PRESETS else preset


def pretrain(out: Path, b: Budget, preset: str, log, paths: dict[str, Path], device: str = "auto",
             sets: Sequence[str] = ()) -> None:
    """The 2D network, then ViewSeg pre-trained with ``preset`` and the ``--set`` overrides ``sets`` (encoder from
    the 2D network) into ``paths["pretrain"]`` (both resumable)."""
    train_seg2d(out, b, preset, log, device)
    _run([_bin("viewseg-train"), "--data", str(out / "dataset"), *_common(device), "--preset", preset, "--scenes",
          *_rooms(out, b)[0], "--out", str(paths["pretrain"]), "--steps", str(b.pretrain_steps),
          "--init-encoder-from", str(paths["seg2d"]), *(x for kv in sets for x in ("--set", kv))], log, out,
         "pre-training" + ("" if paths["pretrain"].name == "pretrain" else f" {paths['pretrain'].name}"))


def finetune(out: Path, b: Budget, finetune_preset: str, log, init: Path, run: Path, noise: str,
             sets: list[str] = (), device: str = "auto") -> None:
    """One fine-tuning on the fine-tuning rooms from the pre-trained run ``init`` into ``run`` (resumable), with
    ``noise`` degrees of source-camera noise and the ``--set`` overrides ``sets``."""
    _run([_bin("viewseg-train"), "--data", str(out / "dataset"), *_common(device), "--preset", finetune_preset,
          "--scenes", *_rooms(out, b)[1], "--out", str(run), "--steps", str(b.finetune_steps), "--init-from",
          str(init), "--camera-noise-deg", noise, *(x for kv in sets for x in ("--set", kv))], log, out,
         f"fine-tuning {run.name}")


def command_line(script: str, argv: list[str] | None) -> str:
    """The command that ran ``benchmarks/<script>`` with ``argv`` (default the process's), as a shell runs it."""
    return shlex.join(["python", f"benchmarks/{script}", *(argv if argv is not None else sys.argv[1:])])


def _common(device: str) -> list[str]:
    return ["--set", f"device={device}", "--no-progress", "--resume"]


def train_all(out: Path, b: Budget, preset: str, log, device: str = "auto",
              names: dict[str, str] | None = None, finetune_preset: str | None = None,
              seeds: int = 1) -> dict[str, Path]:
    """:func:`pretrain`, then two fine-tunings from it with ``finetune_preset`` (default:
    :func:`default_finetune_preset`), on ``device`` (auto: CUDA when there is one), into ``runs/<names[...]>``
    (:func:`run_names`; default: the budget's names). With ``seeds`` = K > 1 both fine-tunings are repeated with
    ``optim.seed`` 1 .. K-1 (other batches and noise draws, the same pre-trained start)."""
    names = names or run_names(b, b, seeds)
    finetune_preset = finetune_preset or default_finetune_preset(preset)
    paths = {k: out / "runs" / v for k, v in names.items()}
    pretrain(out, b, preset, log, paths, device)
    for k in range(seeds):
        for run, noise in (("finetune", "0"), ("finetune-noise10", "10")):
            key = seeded(run, k)
            finetune(out, b, finetune_preset, log, paths["pretrain"], paths[key], noise,
                     [f"optim.seed={k}"] if k else [], device)
    return paths


class Evaluator:
    """Evaluations on the test rooms' first ``test_pairs_per_room`` pairs each, kept in ``eval/<name>.npz`` (the
    per-pair counts) + ``eval/<name>.json`` (the metrics and what they were made from) and reused on a rerun that
    evaluates the same checkpoint file the same way."""

    def __init__(self, out: Path, b: Budget, runs: dict[str, Path], log, device: str = "auto"):
        from viewseg.model import prepare_device

        self.device = prepare_device(device)  # torch.device; auto: CUDA when there is one
        self.out, self.b, self.runs, self.log = out, b, runs, log
        self.results: dict = {}

    def dataset(self, run_cfg: dict, max_sources=None):
        from viewseg.eval.evaluate import eval_dataset

        b = self.b
        ds = eval_dataset(self.out / "dataset", run_cfg, scenes=_rooms(self.out, b)[2],
                          size=(b.eval_width, b.eval_height), max_sources=max_sources)
        count: dict[int, int] = {}
        keep = []
        for item in ds.items:  # (scene index, target, sources), scene by scene
            if count.get(item[0], 0) < b.test_pairs_per_room:
                keep.append(item)
                count[item[0]] = count.get(item[0], 0) + 1
        ds.items = keep
        return ds

    def key(self, run: Path, **options) -> dict:
        """What an evaluation row depends on: the checkpoint file (path, size and modification time, so a retrained
        or resumed run is evaluated again), the test pairs, the device type (inference may run in bf16 on a GPU)
        and the row's options. A checkpoint inside the output folder is named by its path relative to it, so that
        a moved or copied folder (with the files' times kept, as ``cp -a`` does) reuses its rows."""
        from viewseg.model.checkpoint import resolve_checkpoint

        ckpt = resolve_checkpoint(run).resolve()
        st = ckpt.stat()
        b = self.b
        here = self.out.resolve()
        name = ckpt.relative_to(here).as_posix() if ckpt.is_relative_to(here) else str(ckpt)
        return {"checkpoint": name, "bytes": st.st_size, "mtime_ns": st.st_mtime_ns,
                "test_rooms": _rooms(self.out, b)[2], "pairs_per_room": b.test_pairs_per_room,
                "size": [b.eval_width, b.eval_height], "device": self.device.type, **options}

    def row(self, name: str, make, key: dict, stem: str | None = None):
        """The EvalResult of ``make() -> (EvalResult, stuff_ids)``, or the saved one if it was made with the same
        ``key`` (:meth:`key`); kept as ``results[name]``, saved as ``eval/<stem>.*`` (default: ``name``)."""
        from viewseg.core.io import write_json
        from viewseg.eval.bootstrap import load_pairs, save_pairs
        from viewseg.eval.evaluate import EvalResult

        stem = stem or name
        path, meta = self.out / "eval" / f"{stem}.npz", self.out / "eval" / f"{stem}.json"
        doc = json.loads(meta.read_text()) if path.is_file() and meta.is_file() else None
        if doc is not None and doc.get("key") != key:
            self.log(f"{stem}: the saved evaluation is of another checkpoint or settings; evaluating again")
            doc = None
        if doc is not None:
            res = EvalResult.from_dict(doc)
            res.per_pair = load_pairs(path, stuff_ids=doc["stuff_ids"])
        else:
            with timed(self.out, f"evaluation {stem}"):
                res, stuff = make()
            path.parent.mkdir(parents=True, exist_ok=True)
            save_pairs(path, res.per_pair)
            write_json(meta, {**res.to_dict(), "stuff_ids": sorted(stuff), "key": key})
        self.results[name] = res
        self.log(f"{stem}: mIoU {res.semantic.miou:.2f}, IoU^T {res.semantic.iou_things:.2f}, "
                 f"depth L1 {res.depth.l1:.3f} m ({res.num_pairs} pairs)")
        return res

    def viewseg(self, name: str, run: Path, noise_deg: float = 0.0, max_sources=None, save=None,
                stem: str | None = None):
        from viewseg.eval.evaluate import evaluate, load_model
        from viewseg.trajectories.noise import CameraNoise

        def make():
            model, cfg = load_model(run, self.device)
            ds = self.dataset(cfg, max_sources)
            noise = CameraNoise(rotation_deg=noise_deg) if noise_deg > 0 else None
            return evaluate(model, ds, noise, save_dir=save, progress=False), ds.label_set.stuff_ids
        return self.row(name, make, self.key(run, noise_deg=noise_deg, max_sources=max_sources), stem)

    def baseline(self, variant: str):
        from viewseg.eval.baselines import evaluate_baselines
        from viewseg.eval.evaluate import load_model

        def make():
            _, cfg = load_model(self.runs["seg2d"])
            ds = self.dataset(cfg)
            res = evaluate_baselines(self.runs["seg2d"], ds, [variant], device=self.device,
                                     progress=False)[variant]
            return res, ds.label_set.stuff_ids
        return self.row(variant, make, self.key(self.runs["seg2d"], baseline=variant))


def evaluate_all(ev: Evaluator, tags: tuple[str, str] = ("", ""), seeds: int = 1) -> dict:
    """Every row of the benchmark: name -> EvalResult. The rows of the pre-trained model are saved as
    ``eval/<name><tags[0]>``, those of the fine-tuned ones as ``eval/<name><tags[1]>`` (:func:`length_tags`), the
    baselines' (which depend on the 2D network only) as ``eval/<name>``. With ``seeds`` = K > 1, the
    :data:`SEEDED_ROWS` of training seeds 1 .. K-1 as well (``finetuned-seed1``, ...)."""
    def row(name: str, run: str, *args, **kwargs):  # the row of runs[run], saved under its length tag
        tag = tags[0] if run == "pretrain" else tags[1]
        return ev.viewseg(name, ev.runs[run], *args, stem=name + tag, **kwargs)

    row("pretrained", "pretrain")
    row("pretrained@10", "pretrain", 10.0)
    row("finetuned", "finetune", save=ev.out / "predictions" / f"finetuned{tags[1]}")
    row("finetuned-1view", "finetune", max_sources=1)
    for level in LEVELS[1:]:
        row(f"finetuned@{level:g}", "finetune", level)
    for level in LEVELS:
        row(f"noise10@{level:g}", "finetune-noise10", level)
    for k in range(1, seeds):
        for name, run, noise, views in SEEDED_ROWS:
            row(seeded(name, k), seeded(run, k), noise, max_sources=views)
    for v in ("cloudseg", "oracle"):
        ev.baseline(v)
    results = dict(ev.results)
    results["finetuned@0"] = results["finetuned"]
    return results


def run_ablations(ev: Evaluator, preset: str, num_resamples: int, seed: int) -> str:
    """Pre-train one run per :data:`ABLATIONS` entry for ``ablation_steps`` and compare each with the preset's
    (mIoU and depth L1 differences with paired bootstrap intervals); returns the markdown of ``ablations.md``."""
    from viewseg.eval.bootstrap import paired_bootstrap
    from viewseg.labelmaps import get_label_set

    b, out = ev.b, ev.out
    pre = _rooms(out, b)[0]
    rows = {}
    for name, sets, init in ABLATIONS:
        # the step count is in the name: a rerun with other --ablation-steps trains afresh, not on from these
        slug = f"ablation{b.ablation_steps}-" + "".join(c if c.isalnum() else "-" for c in name).strip("-")
        cmd = [_bin("viewseg-train"), "--data", str(out / "dataset"), "--preset", preset, "--set",
               f"device={ev.device}", "--no-progress", "--resume", "--scenes", *pre, "--out", str(out / "runs" / slug),
               "--steps", str(b.ablation_steps)]
        if init:
            cmd += ["--init-encoder-from", str(ev.runs["seg2d"])]
        for kv in sets:
            cmd += ["--set", kv]
        _run(cmd, ev.log, out, f"ablation {slug}")
        rows[name] = ev.viewseg(slug, out / "runs" / slug)
    ref = rows["preset"]
    stuff = get_label_set(ref.label_set).stuff_ids
    lines = [f"# Ablations of {preset}: pre-training only, {b.ablation_steps} steps each, on the test pairs", "",
             "| run | mIoU | IoU^T | depth L1 (m) | d mIoU vs preset [95% CI] | d L1 vs preset [95% CI] |",
             "|---|---|---|---|---|---|"]
    for name, res in rows.items():
        cells = ["", ""]
        if name != "preset":
            m = paired_bootstrap(res.per_pair, ref.per_pair, lambda s, d: s.compute(stuff).miou, "mIoU",
                                 num_resamples, seed=seed)
            d = paired_bootstrap(res.per_pair, ref.per_pair, lambda s, d: d.compute().l1, "L1", num_resamples,
                                 seed=seed)
            cells = [f"{m.estimate:+.2f} [{m.low:+.2f}, {m.high:+.2f}]", f"{d.estimate:+.3f} [{d.low:+.3f}, "
                     f"{d.high:+.3f}]"]
        lines.append(f"| {name} | {res.semantic.miou:.2f} | {res.semantic.iou_things:.2f} | {res.depth.l1:.3f} | "
                     f"{cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def findings(results: dict, num_resamples: int, seed: int, seeds: int = 1, table=FINDINGS,
             claimed: bool = True) -> list[dict]:
    """The comparisons of ``table`` (:data:`FINDINGS`, or :data:`COMPARISONS` with ``claimed`` false) for mIoU (and
    depth L1 alongside), each with its paired bootstrap interval; a claimed one (a finding) also says whether it
    goes the paper's direction. With
    ``seeds`` = K > 1 a fine-tuned model's side is the mean of its K training runs (:data:`SEEDED_ROWS`) and the
    interval covers the runs as well as the pairs (:func:`viewseg.eval.bootstrap.run_bootstrap`; the 4- and
    1-view rows of one run are drawn together)."""
    from viewseg.eval.bootstrap import run_bootstrap
    from viewseg.labelmaps import get_label_set

    run_of = {name: run for name, run, _, _ in SEEDED_ROWS}
    stuff = get_label_set(results["finetuned"].label_set).stuff_ids
    out = []
    for key, title, a, b in table:
        ra, rb = ([results[seeded(x, k)].per_pair for k in range(seeds if x in run_of else 1)] for x in (a, b))
        same = a in run_of and run_of.get(b) == run_of[a]
        miou = run_bootstrap(ra, rb, lambda s, d: s.compute(stuff).miou, "mIoU", num_resamples, seed=seed,
                             paired_runs=same)
        l1 = run_bootstrap(ra, rb, lambda s, d: d.compute().l1, "depth L1 (m)", num_resamples, seed=seed,
                           paired_runs=same)
        out.append({"finding": key, "title": title, "a": a, "b": b, "miou": miou.to_dict(), "l1": l1.to_dict(),
                    **({"paper_direction": miou.sign > 0} if claimed else {}),
                    "significant": miou.excludes_zero})
    return out


def time_by_stage(timings: dict[str, float]) -> list[str]:
    """Markdown table of ``timings.json`` (:func:`timed`) in minutes: every stage in first-run order, the
    evaluation rows summed into one line, and the total."""
    evals = {k: v for k, v in timings.items() if k.startswith("evaluation ")}
    lines = ["| stage | min |", "|---|---|"]
    for stage, seconds in timings.items():
        if stage in evals:
            if stage == next(iter(evals)):
                lines.append(f"| evaluations ({len(evals)} rows) | {sum(evals.values()) / 60:.1f} |")
        else:
            lines.append(f"| {stage} | {seconds / 60:.1f} |")
    lines.append(f"| total | {sum(timings.values()) / 60:.1f} |")
    return lines


def seed_table(results: dict, seeds: int) -> list[str]:
    """Markdown lines of the fine-tuned rows of each training seed, their mean and range (none for one seed)."""
    if seeds <= 1:
        return []
    names = [name for name, _, _, _ in SEEDED_ROWS]
    lines = [f"## Training runs ({seeds} fine-tunings of each kind, `optim.seed` 0 .. {seeds - 1}, from the one "
             "pre-trained run; mIoU, depth L1 in m)", "",
             "| optim.seed | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    vals = [[results[seeded(n, k)] for n in names] for k in range(seeds)]
    for k, row in enumerate(vals):
        lines.append(f"| {k} | " + " | ".join(f"{r.semantic.miou:.2f} / {r.depth.l1:.3f}" for r in row) + " |")
    for what, f in (("mean", lambda xs: sum(xs) / len(xs)), ("max - min", lambda xs: max(xs) - min(xs))):
        cells = [f"{f([v[j].semantic.miou for v in vals]):.2f} / {f([v[j].depth.l1 for v in vals]):.3f}"
                 for j in range(len(names))]
        lines.append(f"| {what} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def write_outputs(out: Path, results: dict, found: list[dict], settings: dict, b: Budget, tag: str = "",
                  reported: list[dict] = ()) -> None:
    """``results<tag>.md``, ``results<tag>.json`` and ``robustness<tag>.png`` (``tag``: the fine-tuning tag of
    :func:`length_tags`, ``""`` at the budget's step counts): the rows, the findings ``found`` and the reported
    comparisons ``reported`` (:func:`findings` of :data:`FINDINGS` and of :data:`COMPARISONS`)."""
    from viewseg.core.io import write_json, write_text
    from viewseg.eval.metrics import markdown_table
    from viewseg.eval.robustness import RobustnessResult, RobustnessRow, StudySettings, plot_study

    rows = {k: v for k, v in results.items() if k != "finetuned@0"}
    write_json(out / f"results{tag}.json", {"settings": settings, "findings": found, "comparisons": list(reported),
                                            "rows": {k: v.to_dict() for k, v in rows.items()}})
    oracle = results["oracle"].semantic.miou
    lines = [f"# Quality benchmark, seed {settings['seed']}", "",
             f"{settings['total_time_min']:.1f} min in the stages of all invocations on this folder (this "
             f"invocation {settings['wall_time_min']:.1f} min wall time) on {settings['machine']}, device "
             f"{settings['device']}; {results['finetuned'].num_pairs} test pairs from rooms "
             f"{', '.join(settings['test_rooms'])} at {b.eval_width}x{b.eval_height} "
             f"({settings['label_set']}); 2D network {b.seg2d_steps} steps, ViewSeg {b.pretrain_steps} "
             f"pre-training ({settings['preset']}) + {b.finetune_steps} fine-tuning steps "
             f"({settings['finetune_preset']}); command: `{settings['command']}`", "",
             markdown_table({k: (v.semantic, v.depth) for k, v in rows.items()}), "",
             *seed_table(results, settings["train_seeds"]),
             "## Findings (a - b, paired bootstrap 95% interval over test pairs"
             + (f"; a fine-tuned side is the mean of its {settings['train_seeds']} training runs, which the "
                f"interval draws too" if settings["train_seeds"] > 1 else "") + ")", "",
             "| finding | a | b | d mIoU [95% CI] | paper's direction | CI excludes 0 | d depth L1 (m) [95% CI] |",
             "|---|---|---|---|---|---|---|"]
    for f in [*found, *reported]:
        m, d = f["miou"], f["l1"]
        title, direction = (f["title"], "yes" if f["paper_direction"] else "no") if "paper_direction" in f else (
            f"reported: {f['title']}", "no claim")
        lines.append(f"| {title} | {f['a']} | {f['b']} | {m['difference']:+.2f} [{m['low']:+.2f}, "
                     f"{m['high']:+.2f}] | {direction} | {'yes' if f['significant'] else 'no'} | "
                     f"{d['difference']:+.3f} [{d['low']:+.3f}, {d['high']:+.3f}] |")
    seeds = settings["train_seeds"]
    ft = sum(results[seeded("finetuned", k)].semantic.miou for k in range(seeds)) / seeds
    ratio = f"{100 * ft / oracle:.0f}%" if oracle > 0 else "undefined"
    lines += ["", f"Fine-tuned ViewSeg mIoU{f' (mean of {seeds} runs)' if seeds > 1 else ''} / oracle mIoU: "
                  f"{ft:.2f} / {oracle:.2f} = {ratio} (the paper on Replica: 30.2 / 56.2 = 54%).", "",
              "## Time by stage (summed over every invocation on this output folder: timings.json)", "",
              *time_by_stage(settings["stage_seconds"])]
    write_text(out / f"results{tag}.md", "\n".join(lines) + "\n")
    study = RobustnessResult(
        rows=[RobustnessRow.of(m, str(m), a, results[f"{key}@{a:g}"]) for m, key in
              (("clean-trained", "finetuned"), ("noise-trained (10 deg)", "noise10")) for a in LEVELS],
        models=["clean-trained", "noise-trained (10 deg)"], levels=list(LEVELS),
        settings=StudySettings(str(out / "dataset"), settings["test_rooms"], None, b.eval_width, b.eval_height,
                               None, 0, 0.0))
    plot_study(study, out / f"robustness{tag}.png")


def with_steps(ap: argparse.ArgumentParser, args, b: Budget, opts: tuple[str, ...]) -> Budget:
    """``b`` with each ``--<opt>-steps`` given on the command line as its ``<opt>_steps``; ``ap.error`` for a
    count below 1."""
    for opt in opts:
        steps = getattr(args, f"{opt}_steps")
        if steps is not None:
            if steps < 1:
                ap.error(f"--{opt}-steps must be >= 1, got {steps}")
            b = replace(b, **{f"{opt}_steps": steps})
    return b


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0, help="seed of the generated rooms (any integer; default 0)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default outputs/quality/seed<S>)")
    ap.add_argument("--budget", choices=sorted(BUDGETS), default="full",
                    help="sizes: full (the benchmark; its times: docs/quality.md) or smoke (the tests' run)")
    ap.add_argument("--preset", default="cpu-quality", help="training preset of ViewSeg's pre-training (and of the "
                    "--ablations runs)")
    ap.add_argument("--finetune-preset", default=None, metavar="PRESET",
                    help="training preset of the two fine-tunings, which start from the pre-trained run "
                         "(--init-from), so its model must match --preset's; default: the preset named "
                         "<--preset>-finetune when there is one, else --preset (cpu-quality-finetune: cpu-quality "
                         "with a depth loss of weight 0.3 and the semantic weight raised to 0.3)")
    ap.add_argument("--device", default="auto",
                    help="where every training and evaluation runs: auto (CUDA when there is one, else the CPU), "
                         "cpu, cuda or cuda:N; evaluations made on another device type are made again")
    ap.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples per interval")
    ap.add_argument("--ablations", action="store_true",
                    help="afterwards, one pre-training run per lever of the preset (ABLATIONS, ablation_steps "
                         "each) compared with the preset's own: ablations.md")
    ap.add_argument("--ablations-only", action="store_true",
                    help="only the data, the 2D network and the --ablations runs (skips the benchmark's own "
                         "pre-training, fine-tuning and table)")
    ap.add_argument("--ablation-steps", type=int, default=None, metavar="N",
                    help="pre-training steps of each ablation run (default: the budget's, "
                         f"{BUDGETS['full'].ablation_steps} for full)")
    for opt, what in (("pretrain", "ViewSeg pre-training"), ("finetune", "each of the two fine-tunings")):
        ap.add_argument(f"--{opt}-steps", type=int, default=None, metavar="N",
                        help=f"steps of {what} (default: the budget's, {getattr(BUDGETS['full'], opt + '_steps')} "
                             f"for full); other counts train runs of their own, runs/{opt}-p<P>"
                             f"{'-f<F>' if opt == 'finetune' else ''}, and write results-p<P>[-f<F>].md/.json, "
                             f"robustness-..., figures-... and eval/<row>-p<P>[-f<F>].*, beside the default "
                             f"run's, which stay as they are")
    ap.add_argument("--train-seeds", type=int, default=1, metavar="K",
                    help="fine-tune K times, clean and noise-trained alike, with optim.seed 0 .. K-1 from the one "
                         "pre-trained run (runs/finetune-seed<k>, eval/<row>-seed<k>): the findings then compare "
                         "the runs' means and their intervals cover the training runs as well as the test pairs. "
                         "Each further seed adds two fine-tunings and 4 evaluation rows. Default 1: the "
                         "benchmark's own run")
    args = ap.parse_args(argv)
    if args.train_seeds < 1:
        ap.error(f"--train-seeds must be >= 1, got {args.train_seeds}")
    out = args.out or Path("outputs") / "quality" / f"seed{args.seed}"
    from viewseg.core.config import ConfigError
    from viewseg.train.config import preset

    args.finetune_preset = args.finetune_preset or default_finetune_preset(args.preset)
    for name in (args.preset, args.finetune_preset):
        try:
            preset(name)  # ConfigError naming the presets for an unknown one
        except ConfigError as e:
            ap.error(str(e))
    base = b = BUDGETS[args.budget]
    from viewseg.model.runtime import DEVICE_NAMES, is_device_name

    if not is_device_name(args.device):
        ap.error(f"--device must be {DEVICE_NAMES}, got {args.device!r}")
    b = with_steps(ap, args, b, ("ablation", "pretrain", "finetune"))
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log = lambda m: print(f"[quality {time.perf_counter() - t0:7.0f} s] {m}", flush=True)  # noqa: E731
    prepare_data(out, args.seed, b, log)
    if args.ablations_only:
        seg2d = train_seg2d(out, b, args.preset, log, args.device)
        return _ablations(Evaluator(out, b, {"seg2d": seg2d}, log, args.device), args, t0)
    tags = length_tags(b, base)
    seeds = args.train_seeds
    runs = train_all(out, b, args.preset, log, args.device, run_names(b, base, seeds), args.finetune_preset, seeds)
    ev = Evaluator(out, b, runs, log, args.device)
    results = evaluate_all(ev, tags, seeds)
    tag = tags[1]
    if b.figures:
        _run([_bin("viewseg-figures"), str(out / "predictions" / f"finetuned{tag}"), str(out / "dataset"), "--out",
              str(out / f"figures{tag}"), "--max", str(b.figures), "--no-progress"], log, out, f"figures{tag}")
    found = findings(results, args.resamples, args.seed, seeds)
    reported = findings(results, args.resamples, args.seed, seeds, COMPARISONS, claimed=False)
    wall = (time.perf_counter() - t0) / 60
    from viewseg.core.io import read_json

    stages = read_json(out / "timings.json")  # every stage's seconds, all invocations
    settings = {"seed": args.seed, "budget": args.budget, **asdict(b), "preset": args.preset,
                "finetune_preset": args.finetune_preset, "train_seeds": seeds,
                "test_rooms": _rooms(out, b)[2], "pretrain_rooms": _rooms(out, b)[0],
                "finetune_rooms": _rooms(out, b)[1], "label_set": results["finetuned"].label_set,
                "runs": {k: str(v.relative_to(out)) for k, v in runs.items()},
                "wall_time_min": wall, "total_time_min": sum(stages.values()) / 60, "stage_seconds": stages,
                "machine": f"{os.uname().nodename} ({os.cpu_count()} cores)",
                "device": str(ev.device),
                "command": command_line("quality.py", argv)}
    write_outputs(out, results, found, settings, b, tag, reported)
    print((out / f"results{tag}.md").read_text())
    print(f"quality: {wall:.1f} min wall time in this invocation, {settings['total_time_min']:.1f} min in the "
          f"stages of all invocations on {out} (timings.json); results in {out}")
    return _ablations(ev, args, t0) if args.ablations else 0


def _ablations(ev: Evaluator, args, t0: float) -> int:
    from viewseg.core.io import write_text

    text = run_ablations(ev, args.preset, args.resamples, args.seed)
    text += (f"\n{(time.perf_counter() - t0) / 60:.1f} min wall time in all "
             f"({'data, 2D network and ablations' if args.ablations_only else 'the benchmark included'}), "
             f"seed {args.seed}, {os.uname().nodename} ({os.cpu_count()} cores).\n")
    write_text(ev.out / "ablations.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
