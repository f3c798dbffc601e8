"""Model quality on held-out rooms nobody tuned on: the paper's four findings, each with a 95% bootstrap interval.

    python benchmarks/quality.py --seed S [--out outputs/quality/seedS] [--budget full|smoke] [--preset cpu-quality]
    make quality SEED=S

From ``--seed`` it generates its own rooms (``viewseg-synth``): pre-training rooms, a disjoint fine-tuning set and
held-out test rooms; renders them (``viewseg-render``), trains the 2D network (``viewseg-train-2d``: the encoder's
2D pretraining, CloudSeg's labels and depth, the target-view oracle), pre-trains ViewSeg (encoder initialised from
the 2D network), fine-tunes it on the fine-tuning rooms with exact and with 10-deg noisy source cameras, and
evaluates everything on the test rooms' pairs at the same resolution with the same metrics
(:func:`viewseg.eval.evaluate.evaluate`). Every step is resumable: rerunning the command skips what is done (the
trainers resume their checkpoints, evaluations are kept in ``eval/*.npz``).

The four findings, each as ``a - b`` over the test pairs with a paired percentile-bootstrap 95% interval
(:mod:`viewseg.eval.bootstrap`, 2000 resamples), its direction and whether the interval excludes 0:

1. fine-tuned vs pre-trained only (clean cameras);
2. noise-trained vs clean-trained, both with 10-deg source-camera noise;
3. ViewSeg (fine-tuned) vs CloudSeg;
4. 4 source views vs 1 (the fine-tuned model given only the first source view of each pair).

Output folder: ``results.md`` and ``results.json`` (every metric row, the findings, the settings and the wall
time), ``robustness.png`` (clean- and noise-trained at 0, 2.5, 5, 7.5 and 10 deg), ``figures/`` (the paper's
panels for the first test pairs), plus ``scenes/``, ``dataset/``, ``runs/`` and ``eval/``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

#: The four findings: (key, title, model a, model b); the paper's direction is a > b in mIoU.
FINDINGS = (
    ("finetune", "fine-tuned vs pre-trained only", "finetuned", "pretrained"),
    ("noise", "noise-trained vs clean-trained, at 10 deg noise", "noise10@10", "finetuned@10"),
    ("cloudseg", "ViewSeg vs CloudSeg", "finetuned", "cloudseg"),
    ("views", "4 source views vs 1", "finetuned", "finetuned-1view"),
)
LEVELS = (0.0, 2.5, 5.0, 7.5, 10.0)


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


BUDGETS = {
    # about 60-70 minutes on the 2-core machine; 3 test rooms x 20 pairs
    "full": Budget(6, 3, 3, 40, 320, 240, seg2d_steps=600, pretrain_steps=900, finetune_steps=300,
                   test_pairs_per_room=20, eval_width=64, eval_height=48, figures=4),
    # the test suite's run: tiny sizes, minutes
    "smoke": Budget(1, 1, 1, 12, 128, 96, seg2d_steps=2, pretrain_steps=2, finetune_steps=2,
                    test_pairs_per_room=3, eval_width=32, eval_height=16, figures=1),
}


def _bin(name: str) -> str:
    here = Path(sys.executable).parent / name
    return str(here) if here.exists() else name


def _run(cmd: list[str], log) -> None:
    log("$ " + " ".join(cmd))
    subprocess.run(cmd, check=True)


def _rooms(b: Budget) -> tuple[list[str], list[str], list[str]]:
    names = [f"synth_{i:03d}" for i in range(b.pretrain_rooms + b.finetune_rooms + b.test_rooms)]
    p, f = b.pretrain_rooms, b.pretrain_rooms + b.finetune_rooms
    return names[:p], names[p:f], names[f:]


def prepare_data(out: Path, seed: int, b: Budget, log) -> None:
    """Rooms from the seed, rendered with the default trajectory and pair selection (both resumable)."""
    n = b.pretrain_rooms + b.finetune_rooms + b.test_rooms
    if not all((out / "scenes" / f"synth_{i:03d}").is_dir() for i in range(n)):
        _run([_bin("viewseg-synth"), "--out", str(out / "scenes"), "--num-scenes", str(n), "--seed", str(seed),
              "--quiet"], log)
    _run([_bin("viewseg-render"), str(out / "scenes"), "--out", str(out / "dataset"), "--width", str(b.render_width),
          "--height", str(b.render_height), "--views", str(b.views), "--workers", "2"], log)


def train_all(out: Path, b: Budget, preset: str, log) -> dict[str, Path]:
    """The 2D network, then ViewSeg pre-trained (encoder from the 2D network) and fine-tuned twice."""
    from viewseg.train.config import preset as get_preset

    pre, ft, _ = _rooms(b)
    data, runs = str(out / "dataset"), out / "runs"
    common = ["--no-progress", "--resume"]
    p = get_preset(preset)  # the 2D network gets the ViewSeg encoder's architecture and training resolution
    _run([_bin("viewseg-train-2d"), "--data", data, "--scenes", *pre, *ft, "--out", str(runs / "seg2d"),
          "--steps", str(b.seg2d_steps), "--backbone", p.model.backbone, "--width", str(p.data.width),
          "--height", str(p.data.height), *common], log)
    train = [_bin("viewseg-train"), "--data", data, "--preset", preset, *common]
    _run([*train, "--scenes", *pre, "--out", str(runs / "pretrain"), "--steps", str(b.pretrain_steps),
          "--init-encoder-from", str(runs / "seg2d")], log)
    for name, noise in (("finetune", "0"), ("finetune-noise10", "10")):
        _run([*train, "--scenes", *ft, "--out", str(runs / name), "--steps", str(b.finetune_steps),
              "--init-from", str(runs / "pretrain"), "--camera-noise-deg", noise], log)
    return {k: runs / k for k in ("seg2d", "pretrain", "finetune", "finetune-noise10")}


def evaluate_all(out: Path, b: Budget, runs: dict[str, Path], log) -> dict:
    """Every evaluated row: name -> EvalResult (per-pair counts kept in eval/<name>.npz for resuming)."""
    import torch

    from viewseg.eval.baselines import evaluate_baselines
    from viewseg.eval.bootstrap import load_pairs, save_pairs
    from viewseg.core.io import write_json
    from viewseg.eval.evaluate import EvalResult, eval_dataset, evaluate, load_model
    from viewseg.model import prepare_device
    from viewseg.trajectories.noise import CameraNoise

    prepare_device("cpu")
    torch.manual_seed(0)
    _, _, test = _rooms(b)
    size = (b.eval_width, b.eval_height)
    results: dict[str, EvalResult] = {}
    cache = out / "eval"

    def dataset_for(run_cfg: dict, max_sources=None):
        ds = eval_dataset(out / "dataset", run_cfg, scenes=test, size=size, max_sources=max_sources)
        keep = []  # the first test_pairs_per_room pairs of each test room
        for i, item in enumerate(ds.items):
            if sum(1 for j in keep if ds.items[j][0] == item[0]) < b.test_pairs_per_room:
                keep.append(i)
        ds.items = [ds.items[i] for i in keep]
        return ds

    def cached(name: str, make) -> None:
        path = cache / f"{name}.npz"
        meta = cache / f"{name}.json"
        if path.is_file() and meta.is_file():
            res = EvalResult.from_dict(json.loads(meta.read_text()))
            res.per_pair = load_pairs(path, stuff_ids=json.loads(meta.read_text())["stuff_ids"])
        else:
            res, stuff = make()
            cache.mkdir(parents=True, exist_ok=True)
            save_pairs(path, res.per_pair)
            write_json(meta, {**res.to_dict(), "stuff_ids": sorted(stuff)})
        results[name] = res
        log(f"{name}: mIoU {res.semantic.miou:.2f}, IoU^T {res.semantic.iou_things:.2f}, "
            f"depth L1 {res.depth.l1:.3f} m ({res.num_pairs} pairs)")

    def viewseg_eval(run: str, noise_deg: float = 0.0, max_sources=None, save=None):
        def make():
            model, cfg = load_model(runs[run])
            ds = dataset_for(cfg, max_sources)
            noise = CameraNoise(rotation_deg=noise_deg) if noise_deg > 0 else None
            return evaluate(model, ds, noise, save_dir=save, progress=False), ds.label_set.stuff_ids
        return make

    cached("pretrained", viewseg_eval("pretrain"))
    cached("finetuned", viewseg_eval("finetune", save=out / "predictions" / "finetuned"))
    cached("finetuned-1view", viewseg_eval("finetune", max_sources=1))
    for level in LEVELS[1:]:
        cached(f"finetuned@{level:g}", viewseg_eval("finetune", level))
    for level in LEVELS:
        cached(f"noise10@{level:g}", viewseg_eval("finetune-noise10", level))

    def baseline(variant: str):
        def make():
            _, cfg = load_model(runs["seg2d"])
            ds = dataset_for(cfg)
            return evaluate_baselines(runs["seg2d"], ds, [variant], progress=False)[variant], ds.label_set.stuff_ids
        return make

    for v in ("cloudseg", "oracle"):
        cached(v, baseline(v))
    results["finetuned@0"] = results["finetuned"]
    return results


def findings(results: dict, num_resamples: int, seed: int) -> list[dict]:
    """The four findings for mIoU (and depth L1 alongside), each with its paired bootstrap interval."""
    from viewseg.eval.bootstrap import paired_bootstrap
    from viewseg.labelmaps import get_label_set

    stuff = get_label_set(results["finetuned"].label_set).stuff_ids
    out = []
    for key, title, a, b in FINDINGS:
        miou = paired_bootstrap(results[a].per_pair, results[b].per_pair, lambda s, d: s.compute(stuff).miou,
                                "mIoU", num_resamples, seed=seed)
        l1 = paired_bootstrap(results[a].per_pair, results[b].per_pair, lambda s, d: d.compute().l1,
                              "depth L1 (m)", num_resamples, seed=seed)
        out.append({"finding": key, "title": title, "a": a, "b": b, "miou": miou.to_dict(), "l1": l1.to_dict(),
                    "paper_direction": miou.sign > 0, "significant": miou.excludes_zero})
    return out


def write_outputs(out: Path, results: dict, found: list[dict], settings: dict, b: Budget) -> None:
    from viewseg.core.io import write_json, write_text
    from viewseg.eval.metrics import markdown_table
    from viewseg.eval.robustness import RobustnessResult, RobustnessRow, StudySettings, plot_study

    rows = {k: v for k, v in results.items() if k != "finetuned@0"}
    write_json(out / "results.json", {"settings": settings, "findings": found,
                                      "rows": {k: v.to_dict() for k, v in rows.items()}})
    oracle = results["oracle"].semantic.miou
    lines = [f"# Quality benchmark, seed {settings['seed']}", "",
             f"{settings['wall_time_min']:.1f} min wall time on {settings['machine']}; {results['finetuned'].num_pairs}"
             f" test pairs from rooms {', '.join(settings['test_rooms'])} at {b.eval_width}x{b.eval_height} "
             f"({settings['label_set']}); command: `{settings['command']}`", "",
             markdown_table({k: (v.semantic, v.depth) for k, v in rows.items()}), "",
             "## Findings (a - b, paired bootstrap 95% interval over test pairs)", "",
             "| finding | a | b | d mIoU [95% CI] | paper's direction | CI excludes 0 | d depth L1 (m) [95% CI] |",
             "|---|---|---|---|---|---|---|"]
    for f in found:
        m, d = f["miou"], f["l1"]
        lines.append(f"| {f['title']} | {f['a']} | {f['b']} | {m['difference']:+.2f} [{m['low']:+.2f}, "
                     f"{m['high']:+.2f}] | {'yes' if f['paper_direction'] else 'no'} | "
                     f"{'yes' if f['significant'] else 'no'} | {d['difference']:+.3f} [{d['low']:+.3f}, "
                     f"{d['high']:+.3f}] |")
    ft = results["finetuned"]
    ratio = f"{100 * ft.semantic.miou / oracle:.0f}%" if oracle > 0 else "undefined"
    lines += ["", f"Fine-tuned ViewSeg mIoU / oracle mIoU: {ft.semantic.miou:.2f} / {oracle:.2f} = {ratio} "
                  f"(the paper on Replica: 30.2 / 56.2 = 54%)."]
    write_text(out / "results.md", "\n".join(lines) + "\n")
    study = RobustnessResult(
        rows=[RobustnessRow.of(m, str(m), a, results[f"{key}@{a:g}"]) for m, key in
              (("clean-trained", "finetuned"), ("noise-trained (10 deg)", "noise10")) for a in LEVELS],
        models=["clean-trained", "noise-trained (10 deg)"], levels=list(LEVELS),
        settings=StudySettings(str(out / "dataset"), settings["test_rooms"], None, b.eval_width, b.eval_height,
                               None, 0, 0.0))
    plot_study(study, out / "robustness.png")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0, help="seed of the generated rooms (any integer; default 0)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default outputs/quality/seed<S>)")
    ap.add_argument("--budget", choices=sorted(BUDGETS), default="full",
                    help="sizes: full (the benchmark, about an hour on 2 cores) or smoke (tests)")
    ap.add_argument("--preset", default="cpu-quality", help="training preset of the ViewSeg runs")
    ap.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples per interval")
    args = ap.parse_args(argv)
    out = args.out or Path("outputs") / "quality" / f"seed{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    b = BUDGETS[args.budget]
    t0 = time.perf_counter()
    log = lambda m: print(f"[quality {time.perf_counter() - t0:7.0f} s] {m}", flush=True)  # noqa: E731
    prepare_data(out, args.seed, b, log)
    runs = train_all(out, b, args.preset, log)
    results = evaluate_all(out, b, runs, log)
    if b.figures:
        _run([_bin("viewseg-figures"), str(out / "predictions" / "finetuned"), str(out / "dataset"), "--out",
              str(out / "figures"), "--max", str(b.figures), "--no-progress"], log)
    found = findings(results, args.resamples, args.seed)
    wall = (time.perf_counter() - t0) / 60
    settings = {"seed": args.seed, "budget": args.budget, **asdict(b), "preset": args.preset,
                "test_rooms": _rooms(b)[2], "label_set": results["finetuned"].label_set,
                "wall_time_min": wall, "machine": f"{os.uname().nodename} ({os.cpu_count()} cores)",
                "command": " ".join(["python benchmarks/quality.py", *(argv if argv is not None else sys.argv[1:])])}
    write_outputs(out, results, found, settings, b)
    print((out / "results.md").read_text())
    print(f"quality: {wall:.1f} min wall time; results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
