"""Bad inputs to the training and evaluation commands: one-line errors, the right exit status, nothing written.

:data:`ROWS` is the table: each row corrupts a COPY of the tiny dataset or run (its setup), runs a command in
process with tiny sizes, and states the exit status (2 usage, 1 bad data) and the message expected. Every row also
checks that stderr holds no traceback and that the watched files (dataset copy, run copy, --out, the input files)
are byte for byte as before. :func:`test_training_killed_at_any_write_resumes_bit_identically` kills a training
run with SIGKILL in the middle of file writes (:mod:`tests.killpoints`) and resumes it;
:func:`test_a_second_training_is_refused` starts a second training (a second process) while a first one writes.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import subprocess
import sys
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import torch
from safetensors import safe_open
from safetensors.torch import save_file

from viewseg.core.io import is_temp_file, write_png
from viewseg.data import layout

import killpoints

# ---------------------------------------------------------------------------------------------- the setting


class Ctx:
    """One row's world in ``tmp``: copies made on first use, and the names its templates use (``{data}``...)."""

    def __init__(self, tmp: Path, dataset: Path, run: Path, seg2d: Callable[[], Path]):
        self.tmp, self._dataset, self._run, self._seg2d = tmp, dataset, run, seg2d
        self.names: dict[str, str] = {"out": str(tmp / "out")}
        self.watched: list[Path] = [tmp / "out"]
        self.held = ExitStack()
        """Locks a row's setup holds while the command runs (another writer of ``{out}``)."""

    def _copy(self, key: str, src: Path) -> Path:
        if key not in self.names:
            dst = self.tmp / key
            shutil.copytree(src, dst)
            self.names[key] = str(dst)
            self.watched.append(dst)
        return Path(self.names[key])

    @property
    def data(self) -> Path:
        d = self._copy("data", self._dataset)
        self.names.setdefault("scene", sorted(p.name for p in d.iterdir() if p.is_dir())[0])
        self.names.setdefault("scene_dir", str(d / self.names["scene"]))
        return d

    @property
    def scene_dir(self) -> Path:
        return self.data / self.names["scene"]

    @property
    def run(self) -> Path:
        return self._copy("run", self._run)

    def watch(self, key: str, path: Path) -> Path:
        self.names[key] = str(path)
        self.watched.append(path)
        return path

    def __getitem__(self, key: str) -> str:  # str.format_map: copies appear when a template names them
        if key == "seg2d":
            self.names.setdefault("seg2d", str(self._seg2d()))
            self.watched.append(Path(self.names["seg2d"]))
        {"data": lambda: self.data, "scene": lambda: self.data, "scene_dir": lambda: self.data,
         "run": lambda: self.run}.get(key, lambda: None)()
        return self.names[key]


def snapshot(paths: list[Path]) -> dict[str, str | None]:
    """Every file and folder under ``paths`` -> sha256 of its bytes ("dir" for folders, None when absent)."""
    out: dict[str, str | None] = {}
    for root in paths:
        if not root.exists():
            out[str(root)] = None
            continue
        for p in [root, *sorted(root.rglob("*"))] if root.is_dir() else [root]:
            out[str(p)] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


# ---------------------------------------------------------------------------------------------- corruptions


def first_target(ctx: Ctx, folder: str) -> Path:
    """The image of ``folder`` of the first pair's target view of the first scene (read by the first batch with
    ``--scenes S --set data.max_pairs=1`` and by evaluation's first pair), named ``{target}``."""
    target = layout.read_pairs(ctx.scene_dir / layout.PAIRS)[0].target
    return ctx.watch("target", layout.view_file(ctx.scene_dir, folder, target))


def depth_8bit(ctx):
    write_png(first_target(ctx, "depth"), np.full((48, 64), 7, np.uint8))


def depth_truncated(ctx):
    p = first_target(ctx, "depth")
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def rgb_random_bytes(ctx):
    p = first_target(ctx, "rgb")
    p.write_bytes(np.random.default_rng(0).bytes(p.stat().st_size))


def rgb_wrong_size(ctx):
    write_png(first_target(ctx, "rgb"), np.zeros((24, 32, 3), np.uint8))


def later_depth_truncated(ctx):
    """A pair after the first one (its views not among the first pair's) with its target depth cut short, named
    ``{target}``: evaluation has already predicted the first pair when it meets it; ``{preds}`` is watched."""
    pairs = layout.read_pairs(ctx.scene_dir / layout.PAIRS)
    first = {pairs[0].target, *pairs[0].sources}
    k, pair = next((k, q) for k, q in enumerate(pairs) if k > 0 and q.target not in first)
    ctx.names["max_pairs"] = str(k + 1)
    p = ctx.watch("target", layout.view_file(ctx.scene_dir, "depth", pair.target))
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    ctx.watch("preds", ctx.tmp / "preds")


def every_depth_8bit(ctx):
    for p in sorted((ctx.scene_dir / "depth").glob("*.png")):
        write_png(p, np.full((48, 64), 7, np.uint8))


def out_is_a_file(ctx):
    Path(ctx["out"]).write_text("not a folder\n")


def cameras(edit: Callable[[dict], None]):
    def setup(ctx):
        path = ctx.scene_dir / layout.CAMERAS
        doc = json.loads(path.read_text())
        edit(doc)
        path.write_text(json.dumps(doc))  # NaN is written as the JSON extension NaN, which Python reads back
    return setup


def _set_pose_nan(doc):
    doc["frames"][2]["c2w_opencv"][0][3] = float("nan")


def _set_index(doc):
    doc["frames"][3]["index"] = 3.5


class RunsCode:
    """A pickle that runs code when unpickled (creates the file ``marker``): must be refused, never run."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return exec, (f"open({str(self.marker)!r}, 'w').close()",)


def weights(kind: str):
    def setup(ctx):
        path = ctx.watch("weights", ctx.tmp / "weights.pt")
        if kind == "random":
            path.write_bytes(np.random.default_rng(1).bytes(4096))
        elif kind == "pickle":
            ctx.watch("marker", ctx.tmp / "MARKER")
            torch.save({"conv1.weight": RunsCode(ctx.tmp / "MARKER")}, path)  # what a hostile .pt file holds
    return setup


def edit_checkpoint(path: Path, nan_tensor: bool = False, step: int | None = None) -> str:
    """Rewrite a checkpoint with 12 NaN values in one MLP weight and / or another metadata step; the tensor's name."""
    with safe_open(str(path), framework="pt") as f:
        meta, tensors = dict(f.metadata()), {k: f.get_tensor(k) for k in f.keys()}
    name = sorted(k for k in tensors if k.startswith("model/mlp") and k.endswith(".weight"))[0]
    if nan_tensor:
        t = tensors[name].clone()
        t.view(-1)[:12] = float("nan")
        tensors[name] = t
    if step is not None:
        doc = json.loads(meta["viewseg"])
        doc["step"] = step
        meta["viewseg"] = json.dumps(doc)
    save_file(tensors, str(path), metadata=meta)
    return name[len("model/"):]


def nan_checkpoint_copy(ctx):
    path = ctx.watch("ckpt", ctx.tmp / "nan.ckpt")
    shutil.copyfile(ctx.run / "checkpoints" / layout_last(), path)
    ctx.names["tensor"] = edit_checkpoint(path, nan_tensor=True)


def nan_in_run(ctx):
    ctx.names["tensor"] = edit_checkpoint(ctx.run / "checkpoints" / layout_last(), nan_tensor=True)


def step_in_run(ctx):
    edit_checkpoint(ctx.run / "checkpoints" / layout_last(), step=-5)


def layout_last() -> str:
    from viewseg.model.checkpoint import LAST

    return LAST


def nothing(ctx):
    pass


def out_being_written(ctx):
    """This test's process writes ``{out}`` (holds its lock); its pid is ``{pid}``."""
    from viewseg.core.lock import hold_folder

    ctx.held.enter_context(hold_folder(ctx.tmp / "out", "output folder"))
    ctx.names["pid"] = str(os.getpid())


# ---------------------------------------------------------------------------------------------- the table


@dataclass(frozen=True)
class Row:
    id: str
    cli: str
    """train, train-2d, eval, baselines or robustness."""
    setup: Callable[[Ctx], None]
    """Corrupts copies in the row's tmp_path (names them for the templates)."""
    argv: tuple[str, ...]
    """Arguments; ``{data}``, ``{run}``, ``{out}``... are filled from the row's :class:`Ctx`."""
    status: int
    message: str | tuple[str, ...]
    """Fragment(s) the one-line message must contain (templates as argv)."""


TRAIN = ("--data", "{data}", "--preset", "cpu-tiny", "--steps", "1", "--no-progress", "--set", "cpu_threads=1",
         "--set", "optim.preview_every=0")
FIRST_PAIR = ("--scenes", "{scene}", "--set", "data.max_pairs=1")
FRESH = (*TRAIN, "--out", "{out}")
EVAL = ("{run}", "{data}", "--out", "{out}", "--max-pairs", "1", "--scenes", "{scene}", "--device", "cpu",
        "--no-progress")
CKPT_IN_RUN = "{run}/checkpoints/last.ckpt"
BASELINES = ("{seg2d}", "{data}", "--variants", "oracle", "--max-pairs", "1", "--scenes", "{scene}", "--out", "{out}",
             "--device", "cpu", "--no-progress")
ROBUSTNESS = ("{run}", "--dataset", "{data}", "--noise", "0", "--max-pairs", "1", "--scenes", "{scene}", "--out",
              "{out}", "--device", "cpu", "--no-progress")

ROWS = [
    Row("train-out-is-a-file", "train", out_is_a_file, FRESH, 2,
        "{out}: cannot be the run folder (--out): exists and is not a folder"),
    Row("train-unknown-device", "train", nothing, (*FRESH, "--set", "device=tpu"), 2,
        "device must be auto, cpu, cuda or cuda:N, got 'tpu'"),
    Row("train-weights-missing", "train", weights("missing"), (*FRESH, "--set", "model.encoder_weights={weights}"),
        1, "{weights}: encoder_weights is neither null, 'imagenet' nor an existing file"),
    Row("train-weights-random-bytes", "train", weights("random"),
        (*FRESH, "--set", "model.encoder_weights={weights}"), 1, "{weights}: not a torch.save state dict"),
    Row("train-weights-pickle-runs-code", "train", weights("pickle"),
        (*FRESH, "--set", "model.encoder_weights={weights}"), 1,
        ("{weights}: refused: the file is a pickle that calls exec", "nothing in the file is run")),
    Row("train-depth-8bit", "train", depth_8bit, (*FRESH, *FIRST_PAIR), 1,
        "{target}: expected a uint16 image with 1 channel(s), got uint8"),
    Row("train-depth-8bit-in-a-worker", "train", depth_8bit, (*FRESH, *FIRST_PAIR, "--set", "data.num_workers=1"),
        1, "{target}: expected a uint16 image with 1 channel(s), got uint8"),
    Row("train-depth-truncated", "train", depth_truncated, (*FRESH, *FIRST_PAIR), 1, "{target}: not a readable image"),
    Row("train-rgb-random-bytes", "train", rgb_random_bytes, (*FRESH, *FIRST_PAIR), 1,
        "{target}: not a readable image"),
    Row("train-rgb-wrong-size", "train", rgb_wrong_size, (*FRESH, *FIRST_PAIR), 1,
        "{target}: expected 64x48 pixels, got 32x24"),
    Row("train-2d-depth-8bit", "train-2d", every_depth_8bit,
        ("--data", "{data}", "--out", "{out}", "--scenes", "{scene}", "--width", "64", "--height", "48", "--backbone",
         "resnet18", "--steps", "1", "--batch-size", "2", "--threads", "1", "--no-progress"), 1,
        ("{scene_dir}/depth/", ": expected a uint16 image with 1 channel(s), got uint8")),
    Row("train-cameras-no-intrinsics", "train", cameras(lambda d: d.pop("intrinsics")), FRESH, 1,
        "{scene_dir}/cameras.json: no 'intrinsics' object"),
    Row("train-cameras-index-not-integer", "train", cameras(_set_index), FRESH, 1,
        "{scene_dir}/cameras.json: frames[3].index: expected an integer, got 3.5"),
    Row("train-cameras-focal-zero", "train", cameras(lambda d: d["intrinsics"].update(fx=0.0)), FRESH, 1,
        "{scene_dir}/cameras.json: intrinsics: fx"),  # Intrinsics' own check (viewseg.core.camera)
    Row("train-cameras-nan-pose", "train", cameras(_set_pose_nan), FRESH, 1,
        "{scene_dir}/cameras.json: frames[2].c2w_opencv: 1 NaN/inf entries (view 2)"),
    Row("train-init-from-nan-weights", "train", nan_checkpoint_copy, (*FRESH, "--init-from", "{ckpt}"), 1,
        "{ckpt}: tensor '{tensor}' has 12 NaN/inf values"),
    Row("train-init-encoder-from-nan-weights", "train", nan_checkpoint_copy,
        (*FRESH, "--init-encoder-from", "{ckpt}"), 1, "{ckpt}: tensor '{tensor}' has 12 NaN/inf values"),
    Row("train-resume-nan-weights", "train", nan_in_run, (*TRAIN, "--out", "{run}", "--resume", "--steps", "3"), 1,
        CKPT_IN_RUN + ": tensor '{tensor}' has 12 NaN/inf values"),
    Row("train-resume-metadata-step-negative", "train", step_in_run,
        (*TRAIN, "--out", "{run}", "--resume", "--steps", "3"), 1,
        CKPT_IN_RUN + ": metadata field 'step' must be a non-negative integer, got -5"),
    Row("eval-depth-8bit", "eval", depth_8bit, EVAL, 1,
        "{target}: expected a uint16 image with 1 channel(s), got uint8"),
    Row("eval-depth-truncated", "eval", depth_truncated, EVAL, 1, "{target}: not a readable image"),
    Row("eval-rgb-random-bytes", "eval", rgb_random_bytes, EVAL, 1, "{target}: not a readable image"),
    Row("eval-rgb-wrong-size", "eval", rgb_wrong_size, EVAL, 1, "{target}: expected 64x48 pixels, got 32x24"),
    Row("eval-save-predictions-bad-later-pair", "eval", later_depth_truncated,
        ("{run}", "{data}", "--out", "{out}", "--max-pairs", "{max_pairs}", "--scenes", "{scene}", "--device", "cpu",
         "--no-progress", "--save-predictions", "{preds}"), 1, "{target}: not a readable image"),
    Row("eval-cameras-nan-pose", "eval", cameras(_set_pose_nan), EVAL, 1,
        "{scene_dir}/cameras.json: frames[2].c2w_opencv: 1 NaN/inf entries"),
    Row("eval-camera-noise-negative", "eval", nothing, (*EVAL, "--camera-noise-deg", "-5"), 2,
        "--camera-noise-deg must be a number of degrees in [0, 180], got -5.0"),
    Row("eval-camera-noise-nan", "eval", nothing, (*EVAL, "--camera-noise-deg", "nan"), 2,
        "--camera-noise-deg must be a number of degrees in [0, 180], got nan"),
    Row("eval-out-is-a-file", "eval", out_is_a_file, EVAL, 2, "--out {out}: exists and is not a folder"),
    Row("eval-nan-weights", "eval", nan_in_run, EVAL, 1, CKPT_IN_RUN + ": tensor '{tensor}' has 12 NaN/inf values"),
    Row("eval-metadata-step-negative", "eval", step_in_run, EVAL, 1,
        CKPT_IN_RUN + ": metadata field 'step' must be a non-negative integer, got -5"),
    Row("baselines-rgb-random-bytes", "baselines", rgb_random_bytes,
        BASELINES, 1, "{target}: not a readable image"),
    Row("robustness-depth-8bit", "robustness", depth_8bit,
        ROBUSTNESS, 1, "{target}: expected a uint16 image with 1 channel(s), got uint8"),
    # another writer holds --out (two processes: test_a_second_training_is_refused)
    Row("train-run-folder-being-written", "train", out_being_written, FRESH, 2,
        "{out}: run folder being written by pid {pid} on host"),
    Row("eval-out-being-written", "eval", out_being_written, EVAL, 2,
        "{out}: evaluation output folder being written by pid {pid} on host"),
    Row("baselines-out-being-written", "baselines", out_being_written,
        BASELINES, 2, "{out}: report folder being written by pid {pid} on host"),
    Row("robustness-out-being-written", "robustness", out_being_written,
        ROBUSTNESS, 2, "{out}: study folder being written by pid {pid} on host"),
]

PROGS = {"train": "viewseg-train", "train-2d": "viewseg-train-2d", "eval": "viewseg-eval",
         "baselines": "viewseg-baselines", "robustness": "viewseg-robustness"}


def _main(cli: str):
    if cli == "train":
        from viewseg.train.cli import main
    elif cli == "train-2d":
        from viewseg.train.cli import main_2d as main
    elif cli == "eval":
        from viewseg.eval.cli import main
    elif cli == "baselines":
        from viewseg.eval.baselines_cli import main
    else:
        from viewseg.eval.robustness_cli import main
    return main


@pytest.fixture(scope="module")
def seg2d_untrained(tiny_dataset_dir, tmp_path_factory):
    """A viewseg-train-2d run of 0 steps (its initial checkpoint), made on first use."""
    made: list[Path] = []

    def get() -> Path:
        if not made:
            from viewseg.train.cli import main_2d

            out = tmp_path_factory.mktemp("seg2d") / "run"
            assert main_2d(["--data", str(tiny_dataset_dir), "--out", str(out), "--width", "64", "--height", "48",
                            "--backbone", "resnet18", "--steps", "0", "--threads", "1", "--no-progress"]) == 0
            made.append(out)
        return made[0]
    return get


@pytest.mark.parametrize("row", ROWS, ids=[r.id for r in ROWS])
def test_bad_input_is_a_one_line_error_and_writes_nothing(row, tiny_dataset_dir, tiny_run, seg2d_untrained,
                                                          tmp_path, capsys, request):
    ctx = Ctx(tmp_path, Path(tiny_dataset_dir), Path(tiny_run), seg2d_untrained)
    request.addfinalizer(ctx.held.close)
    row.setup(ctx)
    argv = [a.format_map(ctx) for a in row.argv]
    fragments = [m.format_map(ctx) for m in ((row.message,) if isinstance(row.message, str) else row.message)]
    before = snapshot(ctx.watched)
    capsys.readouterr()
    try:
        status = _main(row.cli)(argv)
    except SystemExit as e:  # argparse
        status = e.code
    err = capsys.readouterr().err
    prog = PROGS[row.cli]
    lines = [ln for ln in err.splitlines() if ln.startswith(f"{prog}: ")]
    assert "Traceback" not in err and len(lines) == 1, err
    assert all(f in lines[0] for f in fragments), f"{lines[0]!r} lacks {fragments}"
    assert "weights_only=False" not in err
    assert status == row.status, err
    assert snapshot(ctx.watched) == before  # no output, no partial output, inputs untouched
    assert not [q for q in tmp_path.rglob("*") if is_temp_file(q)]  # no temporary file or folder left
    if "marker" in ctx.names:
        assert not Path(ctx.names["marker"]).exists(), "the pickle's code ran"


# ---------------------------------------------------------------------------------------------- kill -9


def _all_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file())


def test_training_killed_at_any_write_resumes_bit_identically(tiny_dataset_dir, tmp_path):
    """A run killed (SIGKILL) in the middle of a checkpoint write, then resumed and killed while trimming the
    metrics, then resumed and killed writing a later checkpoint, then resumed to the end, equals the uninterrupted
    run: the same checkpoint bytes (the run folder path is the same, and nothing in a checkpoint depends on time)
    and metrics; no temporary file remains."""
    run = tmp_path / "run"
    args = ["--data", str(tiny_dataset_dir), "--out", str(run), "--preset", "cpu-tiny", "--steps", "3",
            "--no-progress", "--set", "cpu_threads=1", "--set", "optim.checkpoint_every=1",
            "--set", "optim.preview_every=0", "--set", "optim.log_every=1"]
    module = "viewseg.train.cli"
    # writes of a fresh run: config.yaml, then last.ckpt at steps 1, 2, 3
    assert killpoints.count_writes(module, args) == 4
    reference = tmp_path / "reference"
    run.rename(reference)

    def killed(extra: list[str], at: int, last_step: int) -> None:
        res = killpoints.run(module, args + extra, at)
        assert res.returncode == -9, res.stderr[-2000:]
        temps = [p for p in _all_files(run) if is_temp_file(p)]
        assert len(temps) == 1, temps  # the write cut short (an earlier one was removed at the start)
        from viewseg.model.checkpoint import load_checkpoint

        assert load_checkpoint(run).step == last_step

    killed([], 3, 1)  # fresh: config.yaml (1), step 1's checkpoint (2), killed writing step 2's (3)
    killed(["--resume"], 2, 1)  # resumed at step 1: config.yaml (1), killed trimming metrics.jsonl (2)
    killed(["--resume"], 4, 2)  # resumed at step 1: config (1), metrics (2), step 2 (3), killed writing step 3 (4)
    res = killpoints.run(module, args + ["--resume"], 0)
    assert res.returncode == 0, res.stderr[-2000:]

    ref_ckpt, got_ckpt = reference / "checkpoints" / "last.ckpt", run / "checkpoints" / "last.ckpt"
    with safe_open(str(ref_ckpt), framework="pt") as a, safe_open(str(got_ckpt), framework="pt") as b:
        assert sorted(a.keys()) == sorted(b.keys())
        for k in a.keys():
            ta, tb = a.get_tensor(k), b.get_tensor(k)
            bits_a, bits_b = ta.reshape(-1).view(torch.uint8), tb.reshape(-1).view(torch.uint8)
            assert ta.dtype == tb.dtype and torch.equal(bits_a, bits_b), k
        assert a.metadata() == b.metadata()
    assert ref_ckpt.read_bytes() == got_ckpt.read_bytes()

    def records(folder: Path) -> list[dict]:
        timing = {"s_per_step", "rays_per_s"}
        return [{k: v for k, v in json.loads(ln).items() if k not in timing}
                for ln in (folder / "metrics.jsonl").read_text().splitlines()]

    assert [r["step"] for r in records(run)] == [1, 2, 3] and records(run) == records(reference)
    assert not [p for p in _all_files(run) if is_temp_file(p)]
    assert os.listdir(run / "checkpoints") == ["last.ckpt"]


def test_a_second_training_is_refused(tiny_dataset_dir, tmp_path):
    """Two real processes: the first is stopped writing its config.yaml (holding the run folder's lock); a second
    training into the same run folder exits 2 with one line naming the first and leaves the folder as it was; the
    first then ends."""
    run = tmp_path / "run"
    args = [*[a.format(data=tiny_dataset_dir) for a in TRAIN], "--out", str(run)]
    first = killpoints.start_paused("viewseg.train.cli", args, 1, tmp_path / "marks")
    first.wait_paused()
    before = snapshot([run])
    second = subprocess.run([sys.executable, "-m", "viewseg.train.cli", *args], capture_output=True, text=True,
                            timeout=600)
    lines = [ln for ln in second.stderr.splitlines() if ln.startswith("viewseg-train: ")]
    assert second.returncode == 2 and len(lines) == 1 and "Traceback" not in second.stderr, second.stderr
    assert f"{run}: run folder being written by pid {first.pid} on host {socket.gethostname()}, started " in lines[0]
    assert snapshot([run]) == before
    res = first.go()
    assert res.returncode == 0, res.stderr[-2000:]
    from viewseg.model.checkpoint import load_checkpoint

    assert load_checkpoint(run).step == 1 and not (tmp_path / ".run.lock").exists()


def test_a_killed_trainings_lock_is_taken_over(tiny_dataset_dir, tmp_path, capsys):
    """A training killed (SIGKILL) while writing leaves its lock file; the next run takes it over, says so in one
    line naming the dead holder, and removes it at the end."""
    from viewseg.train.cli import main

    run = tmp_path / "run"
    args = [*[a.format(data=tiny_dataset_dir) for a in TRAIN], "--out", str(run)]
    res = killpoints.run("viewseg.train.cli", args, 1)  # killed writing config.yaml
    assert res.returncode == -9, res.stderr[-2000:]
    lock = tmp_path / ".run.lock"
    dead = json.loads(lock.read_text())["pid"]
    capsys.readouterr()
    assert main(args) == 0
    out = capsys.readouterr().out
    assert f"{run}: took over the lock left by pid {dead} on host {socket.gethostname()}" in out, out
    assert not lock.exists()


def test_stale_temp_files_are_no_run_and_are_removed(tiny_dataset_dir, tmp_path, capsys):
    """Temporary files a killed run left (``.NAME.XXXXXXXX.tmp``) are not a run (no --resume needed) and are
    deleted when a run starts; other files are kept."""
    from viewseg.train.cli import main

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    stale = [run / "checkpoints" / ".last.ckpt.a1B2c3D4.tmp", run / ".config.yaml.zz_09xyw.tmp"]
    for p in stale:
        p.write_bytes(b"cut short")
    (run / "notes.txt").write_text("mine\n")
    assert main([*[a.format(data=tiny_dataset_dir, out=run) for a in (*TRAIN, "--out", "{out}")]]) == 0
    assert not any(p.exists() for p in stale) and (run / "notes.txt").read_text() == "mine\n"
    assert "removed 2 temporary file(s) left by an interrupted run" in capsys.readouterr().out
    assert sorted(os.listdir(run / "checkpoints")) == ["last.ckpt"]


def test_metrics_cut_short_by_a_kill_are_trimmed(tmp_path):
    from viewseg.train.trainer import RunFolderError, trim_metrics

    path = tmp_path / "metrics.jsonl"
    path.write_text('{"step": 1, "loss": 2.0}\n{"step": 2, "loss": 1.5}\n{"step": 3, "lo')
    trim_metrics(path, 2)
    assert path.read_text() == '{"step": 1, "loss": 2.0}\n{"step": 2, "loss": 1.5}\n'
    path.write_text('{"step": 1}\nnot json\n{"step": 2}\n')
    with pytest.raises(RunFolderError, match="metrics.jsonl: line 2 is not a metrics record"):
        trim_metrics(path, 2)


METADATA_EDITS = [
    ("step", "3", "metadata field 'step' must be a non-negative integer, got \"3\""),
    ("step", True, "metadata field 'step' must be a non-negative integer, got true"),
    ("config", [], "metadata field 'config' must be an object"),
    ("sampler", {"epoch": -1, "batch_in_epoch": 0}, "metadata field 'sampler.epoch' must be a non-negative integer"),
    ("scaler", 3, "metadata field 'scaler' must be null or an object"),
    ("optimizer", {"param_groups": [], "scalars": {}, "params": ["a"]},
     "metadata field 'optimizer.params' must be a list of non-negative integers"),
    ("rng", "none", "metadata field 'rng' must be a list of objects"),
    ("sampler", None, "metadata field 'sampler' must be an object"),
]


@pytest.mark.parametrize("field,value,message", METADATA_EDITS, ids=[f"{f}={v!r}" for f, v, _ in METADATA_EDITS])
def test_checkpoint_metadata_is_validated_on_load(field, value, message, tiny_run, tmp_path):
    from viewseg.model.checkpoint import CheckpointError, load_checkpoint

    path = tmp_path / "edited.ckpt"
    with safe_open(str(Path(tiny_run) / "checkpoints" / "last.ckpt"), framework="pt") as f:
        meta, tensors = dict(f.metadata()), {k: f.get_tensor(k) for k in f.keys()}
    doc = json.loads(meta["viewseg"])
    doc[field] = value
    save_file(tensors, str(path), metadata={"viewseg": json.dumps(doc)})
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(path)
    assert str(err.value).startswith(f"{path}: ") and message in str(err.value)
    del doc[field]
    save_file(tensors, str(path), metadata={"viewseg": json.dumps(doc)})
    with pytest.raises(CheckpointError, match=f"metadata field '{field}' is missing"):
        load_checkpoint(path)
