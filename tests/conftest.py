"""Shared fixtures: small generated scenes written in Replica's format (session-wide, built once)."""

import os
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")  # before any test imports OpenGL
if os.environ.get("PYTEST_XDIST_WORKER"):
    # pytest-xdist (make test: one worker per core): one thread per worker and per training subprocess, before
    # torch is imported; two 2-thread workers on 2 cores took 1187 s instead of 1005 s (docs/testing.md)
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def import_benchmark(monkeypatch, name: str, neighbours: tuple[str, ...] = ()):
    """A script of ``benchmarks/`` imported as a module (fresh, with the neighbour modules it imports fresh too),
    the folder on ``sys.path`` for the test only."""
    import importlib
    import sys

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    for module in (*neighbours, name):
        sys.modules.pop(module, None)
    return importlib.import_module(name)


@pytest.fixture(scope="session")
def tiny_scenes_dir(tmp_path_factory):
    """Two coarse procedural rooms (about 40 k faces each) under one folder, as viewseg-synth writes them."""
    from viewseg.scenes.replica_io import write_replica_scene
    from viewseg.scenes.synth.generate import generate_scene

    root = tmp_path_factory.mktemp("tiny_scenes")
    for index in range(2):
        scene = generate_scene(seed=7, index=index, faces_target=40_000)
        write_replica_scene(root / scene.name, scene)
    return root


@pytest.fixture(scope="session")
def tiny_scene_dir(tiny_scenes_dir):
    return sorted(p for p in tiny_scenes_dir.iterdir() if p.is_dir())[0]


@pytest.fixture(scope="session")
def tiny_dataset_dir(tiny_scenes_dir, tmp_path_factory):
    """The two tiny scenes rendered by viewseg-render's writer at 64x48, 12 views each (label set nyu40)."""
    from viewseg.render.dataset import RenderConfig, render_scene
    from viewseg.trajectories.circle import CircleConfig

    root = tmp_path_factory.mktemp("tiny_dataset")
    cfg = RenderConfig(width=64, height=48, circle=CircleConfig(num_views=12))
    for scene in sorted(p for p in tiny_scenes_dir.iterdir() if p.is_dir()):
        render_scene(scene, root / scene.name, cfg, progress=False)
    return root


@pytest.fixture(scope="session")
def tiny_run(tiny_dataset_dir, tmp_path_factory):
    """A cpu-tiny ViewSeg run folder trained for 2 steps on the tiny dataset (for evaluation tests)."""
    from viewseg.core.config import apply_overrides
    from viewseg.train.config import preset
    from viewseg.train.trainer import train

    cfg = preset("cpu-tiny")
    cfg = apply_overrides(cfg, [f"data.root={tiny_dataset_dir}", "optim.steps=2", "cpu_threads=1",
                                f"out_dir={tmp_path_factory.mktemp('run') / 'tiny'}", "optim.preview_every=100"])
    train(cfg, progress=False)
    return cfg.out_dir


#: The quality benchmark's smoke run that :func:`quality_smoke_dir` makes (``--out`` added).
QUALITY_SMOKE_ARGS = ["--seed", "3", "--budget", "smoke", "--preset", "cpu-tiny", "--resamples", "50",
                      "--device", "cpu"]


@pytest.fixture(scope="session")
def quality_smoke_dir(tmp_path_factory):
    """A finished ``benchmarks/quality.py`` folder at smoke size (:data:`QUALITY_SMOKE_ARGS`), made once per test
    session, also when pytest-xdist's workers share it (a file lock; the first one makes it). Tests copy it
    (``shutil.copytree`` keeps the checkpoints' modification times, so the copy's evaluation rows are reused)."""
    from filelock import FileLock

    from tests.test_quality import load_quality

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the session's folder, above the workers' own
    out = base / "quality-smoke"
    with FileLock(str(out) + ".lock"):
        if not (out / "results.json").is_file():  # a folder left by a failed attempt resumes
            assert load_quality().main([*QUALITY_SMOKE_ARGS, "--out", str(out)]) == 0
    return out
