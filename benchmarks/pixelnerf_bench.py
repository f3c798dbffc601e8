"""Training-step speed of the official PixelNeRF code next to ViewSeg's, in one process, on one setting.

PixelNeRF (https://github.com/sxyu/pixel-nerf) is not part of this repository and none of its code is copied here:
the script imports it at run time from a checkout named by the environment variable ``PIXELNERF_ROOT``::

    git clone https://github.com/sxyu/pixel-nerf /somewhere/outside/this/repo/pixel-nerf
    pip install pyhocon dotmap opencv-python     # PixelNeRF's imports (not dependencies of viewseg)
    PIXELNERF_ROOT=/somewhere/outside/this/repo/pixel-nerf python benchmarks/pixelnerf_bench.py [--steps 2] \
        [--rounds 2] [--variants fp32 "bf16 autocast"] [--threads 0]

Without ``PIXELNERF_ROOT`` (or when it lacks ``src/model/models.py``) it says how to get PixelNeRF and exits with
status 0, having imported nothing heavy.

The setting (both systems, float32 unless a ViewSeg variant says otherwise, CPU):

* 1 scene, 4 source views at H=96, W=128 with random RGB (uniform; PixelNeRF gets them in its [-1, 1] input range),
  ResNet-34 image encoder with random weights (no download), batch-norm in training mode; 512 target rays with
  random target colours; MSE on the coarse and the fine rgb (weights 1 and 1); backward; an Adam step (lr 1e-4,
  PixelNeRF's default). Ray generation and pixel picking are done once, outside the timed step, on both sides.
* Cameras: the four of ``benchmarks/train_bench.py``'s ``make_inputs``: at (+-1, +-1, 1.5) m (neighbours 2 m apart)
  looking at (0, 0, 1.2), horizontal field of view 60 deg (fx = fy = 110.85 px, principal point at the image
  centre), converted from OpenCV to PixelNeRF's OpenGL camera axes. near 0.1, far 20 (ViewSeg's defaults, a room;
  PixelNeRF's own datasets use object-scale bounds such as 1.2-4.0 or DTU's 0.1-5.0). PixelNeRF's target rays are
  those of 512 random pixels of the 4 views (as its ``train.py`` picks them); ViewSeg's those of ``make_inputs``.
* PixelNeRF: ``conf/default_mv.conf`` (positional encoding 6 frequencies of xyz in the source camera frames plus
  view directions, 4-layer ResNet-34 latent of 512 channels at stride 2, white background), with ``mlp_coarse``
  and ``mlp_fine`` changed to ``d_hidden = 128``, ``n_blocks = 5``, ``combine_layer = 3`` (average), encoder
  ``pretrained = False``, and the renderer changed to ``n_coarse = 64``, ``n_fine = 64``, ``n_fine_depth = 0``:
  64 stratified coarse samples, then the fine network on those 64 plus 64 importance samples (128 points per ray),
  like ViewSeg's fine pass. Object batch 1 (its ``train.py`` default is 4 objects x 128 rays, also 512 rays).
* ViewSeg: ``train_bench.setting("pixelnerf", 0)`` (cpu-small with 64 + 64 samples, 512 target rays, no
  source-view rays) and ``train_bench.make_step``, one row per ``--variants`` entry. ViewSeg's step also has its
  semantic branch and loss; that is part of what is compared.

Timing: ``--rounds`` rounds; in each, PixelNeRF then every ViewSeg variant runs one untimed warm-up step and then
``--steps`` timed steps, whose median is that round's s/step. The rounds alternate the systems because these
machines are noisy. rays/s and "vs PixelNeRF" use each row's best round: ratio = PixelNeRF's best s/step / the
row's best s/step (above 1 = faster than PixelNeRF). ``viewseg.model.tune_cpu_allocator()`` is applied once at
the start and so holds for both systems.

Run-time patch of PixelNeRF (nothing in its checkout is edited): its encoder calls
``torchvision.models.resnet34(pretrained=..., norm_layer=...)``; ``pretrained`` is deprecated in torchvision
>= 0.13 and may be removed, so the harness hands that one module a stand-in ``torchvision`` whose model
constructors translate ``pretrained=False`` to ``weights=None`` (and refuse ``pretrained=True``). Its
``torch.meshgrid`` deprecation warning (target-ray generation, outside the timed step) is silenced.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import os
import platform
import statistics
import subprocess
import sys
import time
import types
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # train_bench.py beside this script

HOW_TO_GET = """\
pixelnerf_bench: skipped, PixelNeRF is not available{why}.
It runs the official PixelNeRF code from a checkout outside this repository:
    git clone https://github.com/sxyu/pixel-nerf /path/outside/the/repo/pixel-nerf
    pip install pyhocon dotmap opencv-python
    PIXELNERF_ROOT=/path/outside/the/repo/pixel-nerf python benchmarks/pixelnerf_bench.py"""

H, W, N_VIEWS, N_RAYS, NEAR, FAR, LR = 96, 128, 4, 512, 0.1, 20.0, 1e-4

# Changes to PixelNeRF's conf/default_mv.conf (see the module docstring).
PIXELNERF_OVERRIDES = {
    **{f"model.{mlp}.{k}": v for mlp in ("mlp_coarse", "mlp_fine")
       for k, v in (("d_hidden", 128), ("n_blocks", 5), ("combine_layer", 3))},
    "model.encoder.backbone": "resnet34",
    "model.encoder.pretrained": False,
    "renderer.n_coarse": 64,
    "renderer.n_fine": 64,
    "renderer.n_fine_depth": 0,
}


def pixelnerf_root() -> tuple[Path | None, str]:
    """(checkout, "") when ``PIXELNERF_ROOT`` names a PixelNeRF checkout, else (None, why not)."""
    value = os.environ.get("PIXELNERF_ROOT", "")
    if not value:
        return None, " (PIXELNERF_ROOT is not set)"
    root = Path(value).expanduser().resolve()
    if not (root / "src" / "model" / "models.py").is_file():
        return None, f" ({root} has no src/model/models.py)"
    return root, ""


def git_commit(root: Path) -> str:
    """``git rev-parse HEAD`` in ``root``, or "unknown"."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


class _TorchvisionModels:
    """``torchvision.models`` whose constructors take the legacy ``pretrained=False`` as ``weights=None``."""

    def __getattr__(self, name):
        import torchvision

        ctor = getattr(torchvision.models, name)
        if not callable(ctor):
            return ctor

        def build(*args, pretrained=False, **kwargs):
            if pretrained:
                raise RuntimeError("pixelnerf_bench uses random encoder weights (no download); set pretrained=False")
            kwargs.setdefault("weights", None)
            return ctor(*args, **kwargs)

        return build


def import_pixelnerf(root: Path):
    """PixelNeRF's ``model``, ``render`` and ``util`` packages from ``root/src``, with the run-time patch applied."""
    for name in ("model", "render", "util"):
        mod = sys.modules.get(name)
        if mod is not None and not str(getattr(mod, "__file__", "")).startswith(str(root)):
            raise RuntimeError(f"a module named {name!r} ({mod!r}) is already imported; PixelNeRF needs that name")
    sys.path.insert(0, str(root / "src"))
    try:
        import model as pn_model  # PixelNeRF's packages, found through sys.path
        import model.encoder as pn_encoder
        import render as pn_render
        import util as pn_util
    except ModuleNotFoundError as e:
        sys.exit(f"pixelnerf_bench: PixelNeRF needs the module {e.name!r}: pip install pyhocon dotmap opencv-python")
    pn_encoder.torchvision = types.SimpleNamespace(models=_TorchvisionModels())  # only PixelNeRF's encoder sees it
    return pn_model, pn_render, pn_util


def pixelnerf_conf(root: Path):
    """PixelNeRF's conf/default_mv.conf with :data:`PIXELNERF_OVERRIDES`."""
    from pyhocon import ConfigFactory

    conf = ConfigFactory.parse_file(str(root / "conf" / "default_mv.conf"))
    for key, value in PIXELNERF_OVERRIDES.items():
        conf.put(key, value)
    return conf


def pixelnerf_inputs(pn_util, K, c2w_opencv):
    """Source images in [-1, 1], OpenGL poses, focal, and 512 target rays (1, 512, 8) with random colours."""
    import torch

    g = torch.Generator().manual_seed(0)
    images = torch.rand(1, N_VIEWS, 3, H, W, generator=g) * 2 - 1  # PixelNeRF's input range
    poses = c2w_opencv[:1] @ torch.diag(torch.tensor([1.0, -1.0, -1.0, 1.0]))  # OpenCV -> OpenGL camera axes
    focal = K[:1, 0, 0, 0].clone()  # (SB,) one focal per object, fx = fy
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*torch.meshgrid.*")
        cam_rays = pn_util.gen_rays(poses[0], W, H, focal[0], NEAR, FAR)  # (NV, H, W, 8)
    pix = torch.randint(0, N_VIEWS * H * W, (N_RAYS,), generator=g)
    rays = cam_rays.reshape(-1, 8)[pix][None]  # (1, 512, 8)
    target = torch.rand(1, N_RAYS, 3, generator=g)
    return images, poses, focal, rays, target


def make_pixelnerf_step(root: Path, K, c2w_opencv):
    """(step function, rays per step) of PixelNeRF's training step, as its train.py / trainlib do it."""
    import torch

    pn_model, pn_render, pn_util = import_pixelnerf(root)
    conf = pixelnerf_conf(root)
    torch.manual_seed(0)
    with contextlib.redirect_stdout(io.StringIO()):  # its constructors print progress lines
        net = pn_model.make_model(conf["model"])
        renderer = pn_render.NeRFRenderer.from_conf(conf["renderer"])
        render_par = renderer.bind_parallel(net, gpus=None)
    net.train()
    opt = torch.optim.Adam(net.parameters(), lr=LR)
    lambda_coarse = conf.get_float("loss.lambda_coarse")
    lambda_fine = conf.get_float("loss.lambda_fine", 1.0)
    images, poses, focal, rays, target = pixelnerf_inputs(pn_util, K, c2w_opencv)

    def step():
        opt.zero_grad()
        net.encode(images, poses, focal)
        out = render_par(rays, want_weights=True)
        loss = (lambda_coarse * torch.nn.functional.mse_loss(out["coarse"]["rgb"], target)
                + lambda_fine * torch.nn.functional.mse_loss(out["fine"]["rgb"], target))
        loss.backward()
        opt.step()

    return step, N_RAYS


def build_systems(root: Path, variant_names: list[str]) -> dict:
    """{row name: (step function, rays per step)}: PixelNeRF first, then the ViewSeg variants in VARIANTS order."""
    import train_bench

    cfg = train_bench.setting("pixelnerf", 0)
    assert (cfg.data.height, cfg.data.width, cfg.data.rays_per_image) == (H, W, N_RAYS), "setting drifted"
    _, K, c2w, _, _ = train_bench.make_inputs(cfg)
    systems = {"PixelNeRF (official)": make_pixelnerf_step(root, K, c2w)}
    for v in train_bench.VARIANTS:
        if v.name in variant_names:
            step, rays, _ = train_bench.make_step(cfg, v)
            systems[f"ViewSeg {v.name}"] = (step, rays)
    return systems


def run_rounds(systems: dict, rounds: int, steps: int) -> tuple[dict, dict]:
    """({row: [median s/step per round]}, {row: first warm-up s}), the systems alternating within each round."""
    import train_bench

    per_round = {name: [] for name in systems}
    warm = {}
    for r in range(rounds):
        for name, (step, _) in systems.items():
            t0 = time.perf_counter()
            step()  # warm-up
            warm.setdefault(name, time.perf_counter() - t0)
            per_round[name].append(train_bench.median_step(step, steps))
            print(f"  round {r + 1}: {name}: {per_round[name][-1]:.2f} s/step", file=sys.stderr, flush=True)
    return per_round, warm


def print_table(systems: dict, per_round: dict, warm: dict) -> None:
    rounds = len(next(iter(per_round.values())))
    base = min(per_round["PixelNeRF (official)"])
    print("| system | rays/step | warm-up (s) | " + " | ".join(f"round {r + 1} s/step" for r in range(rounds))
          + " | best s/step | rays/s | vs PixelNeRF |")
    print("|---|---|---|" + "---|" * rounds + "---|---|---|")
    for name, (_, rays) in systems.items():
        best = min(per_round[name])
        print(f"| {name} | {rays} | {warm[name]:.1f} | " + " | ".join(f"{s:.2f}" for s in per_round[name])
              + f" | {best:.2f} | {rays / best:.0f} | {base / best:.2f}x |")


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2,
                    help="timed steps per system and round, after one warm-up step; the round's value is their median")
    ap.add_argument("--rounds", type=int, default=2,
                    help="rounds; each runs PixelNeRF then the ViewSeg variants (best round used for rays/s, ratio)")
    ap.add_argument("--variants", nargs="+", default=["fp32", "bf16 autocast"],
                    choices=["fp32", "bf16 autocast", "compile", "compile + bf16"],
                    help="ViewSeg speed options to time (train_bench.VARIANTS names; quote names with spaces)")
    ap.add_argument("--threads", type=int, default=0, help="torch threads for both systems (0 = torch's default)")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.rounds < 1:
        ap.error("--steps and --rounds must be at least 1")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    root, why = pixelnerf_root()
    if root is None:
        print(HOW_TO_GET.format(why=why))
        return 0
    import torch

    from viewseg.model import tune_cpu_allocator

    if args.threads:
        torch.set_num_threads(args.threads)
    tuned = tune_cpu_allocator()  # process-wide: holds for both systems
    print(f"# pixelnerf_bench: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU, "
          f"{'tuned allocator (both systems)' if tuned else 'allocator not tuned (not glibc)'}, "
          f"PixelNeRF {git_commit(root)}\n")
    print(f"Setting: 4 sources {H}x{W} random RGB, ResNet-34 (random weights), {N_RAYS} target rays, 64 coarse + "
          f"64 fine samples, MSE coarse + fine, backward, Adam; median of {args.steps} step(s) per round after 1 "
          f"warm-up, {args.rounds} round(s), systems alternating.\n")
    systems = build_systems(root, args.variants)
    per_round, warm = run_rounds(systems, args.rounds, args.steps)
    print_table(systems, per_round, warm)
    return 0


if __name__ == "__main__":
    sys.exit(main())
