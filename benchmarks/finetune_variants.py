"""Fine-tuning variants on the quality benchmark's rooms: does a change of the fine-tuning recipe make noise-aware
training pay off under noise (the benchmark's finding 2), and what does it cost without noise?

    python benchmarks/finetune_variants.py --seed S [--out outputs/quality/seedS] \\
        --variant "view spread" model.view_spread=true [--variant NAME KEY=VALUE [KEY=VALUE ...] ...] \\
        [--pretrain-variant NAME KEY=VALUE ...] [--noisy-variant NAME BASE KEY=VALUE ...]

It works in the folder of the quality benchmark (``benchmarks/quality.py``, with the same ``--seed``,
``--budget``, ``--preset``, ``--finetune-preset`` and step counts) and reuses or makes its data, 2D network and
pre-trained run. Then, for the preset itself (the benchmark's own two fine-tunings, ``runs/finetune`` and
``runs/finetune-noise10``, reused when they are there) and for each ``--variant`` (``--set`` overrides of the
fine-tuning preset; the model must still load the pre-trained run, as a layer that starts at zero such as
``model.view_spread`` does), it fine-tunes twice from the pre-trained run, with exact and with 10-deg noisy
source cameras (``runs/variant-<slug>``, ``runs/variant-<slug>-noise10``). It evaluates the clean-trained model
without noise and both models at 10 deg, on the benchmark's test pairs with its noise draws (``eval/``, the
benchmark's own rows reused). A ``--noisy-variant NAME BASE KEY=VALUE ...`` changes only the noise-trained
fine-tuning of recipe BASE (``preset`` or a variant's name) with settings that act on noisy steps alone
(``viewseg.train.config.NOISY_STEP_KEYS``, e.g. ``model.gate_target_weight``): its clean-trained model and rows
are BASE's, so it costs one fine-tuning, not two. A ``--pretrain-variant NAME KEY=VALUE ...`` is a variant
whose overrides start at pre-training: it pre-trains its own run (``runs/pretrain-<slug>``, the benchmark's
pre-training with those overrides) and fine-tunes both of its models from there, for a change such as
``model.gravity_cues`` that a model must learn from the start. Every step resumes. ``--train-seeds K`` repeats
every fine-tuning with ``optim.seed`` 1 .. K-1 (the preset's as the benchmark's ``--train-seeds``, whose runs and
rows are reused).

Output: ``variants.md`` and ``variants.json``. Per recipe: the three rows (mIoU, depth L1), noise- vs
clean-trained at 10 deg (finding 2 for that recipe, a bootstrap 95% interval over the test pairs), and each
variant's two models against the preset's (clean-trained without noise, noise-trained at 10 deg). With one
training seed, as in the benchmark, the intervals cover the test pairs and not the training, while three
``optim.seed`` runs of one recipe spanned 0.49 and 2.47 mIoU on the benchmark's two room seeds (README,
"Quality"); with K seeds each row is the runs' mean and the intervals draw the runs too
(:func:`viewseg.eval.bootstrap.run_bootstrap`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import quality as q

NOISE_DEG = 10.0


def slug(name: str) -> str:
    """A run-folder-safe form of a variant's name: ``"view spread"`` -> ``view-spread``."""
    return "".join(c if c.isalnum() else "-" for c in name.lower()).strip("-")


@dataclass
class Recipe:
    """One recipe of the comparison: the preset (``name`` None), a ``--variant``, a ``--noisy-variant`` (its
    clean-trained model is ``noisy_of``'s: ``"preset"`` or a variant's name) or a ``--pretrain-variant``."""

    name: str | None
    sets: list[str] = field(default_factory=list)  # --set overrides of the fine-tuning preset (a noisy variant:
    # its base's, then its own)
    noisy_of: str | None = None
    pretrain_name: str | None = None  # the recipe whose own pre-training it starts from (a --pretrain-variant or
    # a noisy variant of one); None: the benchmark's pre-trained run
    pretrain_sets: list[str] = field(default_factory=list)  # that pre-training's --set overrides


def pretrain_run(name: str, tag: str) -> str:
    """The folder name of ``--pretrain-variant`` ``name``'s pre-training, with the pre-training length tag ``tag``
    (:func:`quality.length_tags`): ``pretrain-<slug><tag>``, beside the benchmark's ``pretrain<tag>``."""
    return f"pretrain-{slug(name)}{tag}"


def recipe_rows(name: str | None) -> tuple[str, str, str, str, str]:
    """(clean run, noise run, clean row, clean row at 10 deg, noise row at 10 deg) of the preset (``None``: the
    benchmark's own names) or of variant ``name``."""
    if name is None:
        return "finetune", "finetune-noise10", "finetuned", "finetuned@10", "noise10@10"
    s = f"variant-{slug(name)}"
    return s, f"{s}-noise10", s, f"{s}@10", f"{s}-noise10@10"


def compare(a_runs: list, b_runs: list, num_resamples: int, seed: int) -> dict:
    """mIoU and depth-L1 differences ``a - b`` of two rows' EvalResults, one per training run, over the same test
    pairs: the runs' means, with intervals drawn over the runs and the pairs
    (:func:`viewseg.eval.bootstrap.run_bootstrap`; with one run each, the paired bootstrap over the pairs)."""
    from viewseg.eval.bootstrap import run_bootstrap
    from viewseg.labelmaps import get_label_set

    stuff = get_label_set(a_runs[0].label_set).stuff_ids
    a, b = [r.per_pair for r in a_runs], [r.per_pair for r in b_runs]
    m = run_bootstrap(a, b, lambda s, d: s.compute(stuff).miou, "mIoU", num_resamples, seed=seed)
    d = run_bootstrap(a, b, lambda s, d: d.compute().l1, "depth L1 (m)", num_resamples, seed=seed)
    return {"miou": m.to_dict(), "l1": d.to_dict(), "excludes_zero": m.excludes_zero}


def _cell(c: dict | None) -> str:
    if c is None:
        return ""
    m, d = c["miou"], c["l1"]
    return (f"{m['difference']:+.2f} [{m['low']:+.2f}, {m['high']:+.2f}] / {d['difference']:+.3f} "
            f"[{d['low']:+.3f}, {d['high']:+.3f}]")


def markdown(found: list[dict], settings: dict) -> str:
    """``variants.md``: one line per recipe."""
    seeds = settings["train_seeds"]
    lines = [f"# Fine-tuning variants, quality benchmark seed {settings['seed']}", "",
             f"{settings['wall_time_min']:.1f} min wall time in this invocation on {settings['machine']}; "
             f"{settings['num_pairs']} test pairs; {settings['finetune_steps']} fine-tuning steps of "
             f"{settings['finetune_preset']} from `{settings['pretrain_run']}`; command: `{settings['command']}`", "",
             "Rows: mIoU / depth L1 (m)" + (f", means of {seeds} training runs (optim.seed 0 .. {seeds - 1})"
                                            if seeds > 1 else "") + ". Differences a - b: mIoU / depth L1, "
             "bootstrap 95% intervals over the test pairs" + (" and the runs" if seeds > 1 else "") + ".", "",
             "| recipe | overrides | clean-trained | clean-trained @10 | noise-trained @10 | noise - clean @10 | "
             "excludes 0 | clean-trained - preset's | noise-trained @10 - preset's |",
             "|---|---|---|---|---|---|---|---|---|"]
    for f in found:
        rows = " | ".join(f"{r['miou']:.2f} / {r['l1']:.3f}" for r in f["rows"].values())
        sets = " ".join(f["sets"]) or "(the preset)"
        if f.get("clean_from"):
            sets += f" (noise-trained only; clean-trained: {f['clean_from']}'s)"
        if f["pretrain_run"] != settings["pretrain_run"]:
            sets += f" (from its own pre-training, `{f['pretrain_run']}`)"
        lines.append(f"| {f['recipe']} | {sets} | {rows} | "
                     f"{_cell(f['noise_vs_clean'])} | {'yes' if f['noise_vs_clean']['excludes_zero'] else 'no'} | "
                     f"{_cell(f['clean_vs_preset'])} | {_cell(f['noise_vs_preset'])} |")
    return "\n".join(lines) + "\n"


def run_variants(out: Path, b, base, preset: str, finetune_preset: str, variants: list[Recipe],
                 log, device: str, num_resamples: int, seed: int, seeds: int = 1) -> tuple[list[dict], dict]:
    """Train and evaluate the preset's pair and each variant's (module docstring), with ``optim.seed`` 0 .. seeds-1
    (runs and rows of seed k > 0 suffixed ``-seed<k>``, the preset's as the benchmark's ``--train-seeds``); returns
    the per-recipe results and what they were made from. ``variants``: the :class:`Recipe` of each variant, a noisy
    variant after its base."""
    names = q.run_names(b, base, seeds)
    paths = {k: out / "runs" / v for k, v in names.items()}
    q.pretrain(out, b, preset, log, paths, device)
    ptag, tag = q.length_tags(b, base)
    ev = q.Evaluator(out, b, paths, log, device)
    found, reference, pretrained = [], None, {paths["pretrain"]}
    for recipe in [Recipe(None), *variants]:
        name, sets, noisy_of = recipe.name, recipe.sets, recipe.noisy_of
        init = paths["pretrain"]
        if recipe.pretrain_name is not None:  # its own pre-training, the benchmark's with its overrides
            init = out / "runs" / pretrain_run(recipe.pretrain_name, ptag)
            if init not in pretrained:  # once, also when a --noisy-variant of it shares it
                q.pretrain(out, b, preset, log, {**paths, "pretrain": init}, device, recipe.pretrain_sets)
                pretrained.add(init)
        clean_run, noise_run, clean, clean10, noise10 = recipe_rows(name)
        trained = ((clean_run, "0"), (noise_run, "10"))
        if noisy_of:  # a --noisy-variant: BASE's clean-trained model and rows; its sets hold BASE's overrides too
            clean_run, _, clean, clean10, _ = recipe_rows(None if noisy_of == "preset" else noisy_of)
            trained = ((noise_run, "10"),)
        res = {clean: [], clean10: [], noise10: []}  # row -> one EvalResult per training seed
        runs = {}
        for k in range(seeds):
            runs[q.seeded(clean_run, k)] = out / "runs" / q.finetune_name(clean_run, tag, k)
            for run, noise in trained:
                key = q.seeded(run, k)
                runs[key] = out / "runs" / q.finetune_name(run, tag, k)  # the preset's: the benchmark's names
                q.finetune(out, b, finetune_preset, log, init, runs[key], noise,
                           [*sets, *([f"optim.seed={k}"] if k else [])], device)
            for row, run, noise_deg in ((clean, clean_run, 0.0), (clean10, clean_run, NOISE_DEG),
                                        (noise10, noise_run, NOISE_DEG)):
                # the preset's clean row saves its predictions as the benchmark's does (its figures need them)
                save = out / "predictions" / f"finetuned{tag}" if (name, row, k) == (None, clean, 0) else None
                stem = q.seeded(row, k) + tag
                res[row].append(ev.viewseg(q.seeded(row, k), runs[q.seeded(run, k)], noise_deg, save=save,
                                           stem=stem))
        entry = {"recipe": name or "preset", "sets": sets, "clean_from": noisy_of,
                 "pretrain_run": str(init.relative_to(out)),
                 "runs": {k: str(v.relative_to(out)) for k, v in runs.items()},
                 "rows": {row: {"miou": sum(r.semantic.miou for r in rs) / seeds,
                                "iou_things": sum(r.semantic.iou_things for r in rs) / seeds,
                                "l1": sum(r.depth.l1 for r in rs) / seeds,
                                "runs_miou": [r.semantic.miou for r in rs], "runs_l1": [r.depth.l1 for r in rs]}
                          for row, rs in res.items()},
                 "noise_vs_clean": compare(res[noise10], res[clean10], num_resamples, seed),
                 "clean_vs_preset": None, "noise_vs_preset": None}
        if reference is None:
            reference = (res[clean], res[noise10])
        else:
            entry["clean_vs_preset"] = compare(res[clean], reference[0], num_resamples, seed)
            entry["noise_vs_preset"] = compare(res[noise10], reference[1], num_resamples, seed)
        found.append(entry)
    return found, {"num_pairs": reference[0][0].num_pairs, "train_seeds": seeds,
                   "pretrain_run": str(paths["pretrain"].relative_to(out))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0, help="seed of the benchmark's rooms (default 0)")
    ap.add_argument("--out", type=Path, default=None,
                    help="the benchmark's output folder (default outputs/quality/seed<S>, as benchmarks/quality.py)")
    ap.add_argument("--variant", nargs="+", action="append", default=[], metavar="NAME [KEY=VALUE ...]",
                    help="a variant of the fine-tuning recipe: its name, then the --set overrides of the "
                         "fine-tuning preset that make it (e.g. --variant \"view spread\" model.view_spread=true); "
                         "repeat for several")
    ap.add_argument("--pretrain-variant", nargs="+", action="append", default=[], metavar="NAME [KEY=VALUE ...]",
                    help="a variant whose --set overrides start at pre-training: its own pre-training (the "
                         "benchmark's, with the overrides, into runs/pretrain-<name>) and both fine-tunings from "
                         "it (e.g. --pretrain-variant gravity-pre model.gravity_cues=true); repeat for several")
    ap.add_argument("--noisy-variant", nargs="+", action="append", default=[], metavar="NAME BASE [KEY=VALUE ...]",
                    help="a variant of a recipe's noise-trained fine-tuning only: its name, the recipe it changes "
                         "(preset, or a --variant's or --pretrain-variant's name), then --set overrides of settings "
                         "that act on noisy steps alone (viewseg.train.config.NOISY_STEP_KEYS, e.g. "
                         "model.gate_target_weight=1); its clean-trained model is that recipe's. Repeat for several")
    ap.add_argument("--budget", choices=sorted(q.BUDGETS), default="full", help="the benchmark's sizes (full or "
                    "smoke, for tests)")
    ap.add_argument("--preset", default="cpu-quality", help="the benchmark's pre-training preset")
    ap.add_argument("--finetune-preset", default=None, metavar="PRESET",
                    help="the fine-tuning preset the variants change (default: the benchmark's, "
                         "<--preset>-finetune when there is one)")
    for opt in ("pretrain", "finetune"):
        ap.add_argument(f"--{opt}-steps", type=int, default=None, metavar="N",
                        help=f"as benchmarks/quality.py --{opt}-steps (default: the budget's); other counts use "
                             f"and make the benchmark's runs and rows of those counts")
    ap.add_argument("--train-seeds", type=int, default=1, metavar="K",
                    help="fine-tune every recipe K times, with optim.seed 0 .. K-1 (the preset's runs and rows of "
                         "seeds > 0 are the benchmark's --train-seeds ones, reused when there): rows are the runs' "
                         "means and the intervals cover the runs too. Default 1")
    ap.add_argument("--device", default="auto", help="auto (CUDA when there is one), cpu, cuda or cuda:N")
    ap.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples per interval")
    args = ap.parse_args(argv)
    from viewseg.core.config import ConfigError, apply_overrides, parse_override
    from viewseg.model.runtime import DEVICE_NAMES, is_device_name
    from viewseg.train.config import NOISY_STEP_KEYS, preset, validate

    if args.train_seeds < 1:
        ap.error(f"--train-seeds must be >= 1, got {args.train_seeds}")
    if not args.variant and not args.pretrain_variant and not args.noisy_variant:
        ap.error("give at least one --variant NAME KEY=VALUE ... (or --pretrain-variant NAME KEY=VALUE ..., "
                 "--noisy-variant NAME BASE KEY=VALUE ...)")
    if not is_device_name(args.device):
        ap.error(f"--device must be {DEVICE_NAMES}, got {args.device!r}")
    args.finetune_preset = args.finetune_preset or q.default_finetune_preset(args.preset)
    variants, slugs = [], set()
    for opt, given in (("--variant", args.variant), ("--pretrain-variant", args.pretrain_variant)):
        for name, *sets in given:
            if not sets or not slug(name) or slug(name) in slugs:
                ap.error(f"{opt} {name!r}: needs a name of its own (letters or digits) and at least one "
                         f"KEY=VALUE override")
            own = opt == "--pretrain-variant"
            try:  # a ConfigError naming a bad key or value
                for p in (args.preset, args.finetune_preset) if own else (args.finetune_preset,):
                    validate(apply_overrides(preset(p), sets))
            except ConfigError as e:
                ap.error(f"{opt} {name!r}: {e}")
            slugs.add(slug(name))
            variants.append(Recipe(name, sets, pretrain_name=name if own else None,
                                   pretrain_sets=sets if own else []))
    names = {r.name: r for r in variants}
    for name, *rest in args.noisy_variant:
        base, sets = (rest[0], rest[1:]) if rest else (None, [])
        if base not in ("preset", *names) or not sets or not slug(name) or slug(name) in slugs:
            ap.error(f"--noisy-variant {name!r}: needs a name of its own, the recipe it changes (preset or a "
                     f"variant's name: {['preset', *names]}) and at least one KEY=VALUE override")
        try:
            outside = [kv for kv in sets if parse_override(kv)[0] not in NOISY_STEP_KEYS]
            if outside:
                ap.error(f"--noisy-variant {name!r}: {outside} would change the clean-trained model too; it takes "
                         f"only settings that act on noisy steps alone: {list(NOISY_STEP_KEYS)} (else --variant)")
            of = names.get(base, Recipe(None))
            sets = [*of.sets, *sets]  # BASE's overrides, then its own
            validate(apply_overrides(preset(args.finetune_preset), sets))
        except ConfigError as e:
            ap.error(f"--noisy-variant {name!r}: {e}")
        slugs.add(slug(name))
        variants.append(Recipe(name, sets, noisy_of=base, pretrain_name=of.pretrain_name,
                               pretrain_sets=of.pretrain_sets))
    base = q.BUDGETS[args.budget]
    b = q.with_steps(ap, args, base, ("pretrain", "finetune"))
    out = args.out or Path("outputs") / "quality" / f"seed{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log = lambda m: print(f"[variants {time.perf_counter() - t0:7.0f} s] {m}", flush=True)  # noqa: E731
    q.prepare_data(out, args.seed, b, log)
    found, extra = run_variants(out, b, base, args.preset, args.finetune_preset, variants, log, args.device,
                                args.resamples, args.seed, args.train_seeds)
    settings = {"seed": args.seed, "budget": args.budget, **asdict(b), "preset": args.preset,
                "finetune_preset": args.finetune_preset, **extra, "noise_deg": NOISE_DEG,
                "wall_time_min": (time.perf_counter() - t0) / 60,
                "machine": f"{os.uname().nodename} ({os.cpu_count()} cores)",
                "command": q.command_line("finetune_variants.py", argv)}
    from viewseg.core.io import write_json, write_text

    tag = q.length_tags(b, base)[1]
    write_json(out / f"variants{tag}.json", {"settings": settings, "recipes": found})
    text = markdown(found, settings)
    write_text(out / f"variants{tag}.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
