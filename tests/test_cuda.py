"""The GPU path (marker ``cuda``; skipped without a CUDA device): a training step with mixed precision, whole-image
inference on the GPU against the CPU's exact path, and the EGL renderer on the NVIDIA device.

Run on a CUDA machine with ``benchmarks/gpu_check.sh`` (CI has no GPU: here these tests only skip).
"""

import pytest
import torch

pytestmark = [pytest.mark.cuda,
              pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")]


def test_training_step_with_amp_on_cuda(tiny_dataset_dir, tmp_path):
    from viewseg.core.config import apply_overrides
    from viewseg.train.config import preset
    from viewseg.train.trainer import amp_dtype, train

    cfg = apply_overrides(preset("cpu-tiny"), [f"data.root={tiny_dataset_dir}", "optim.steps=2", "device=cuda",
                                               f"out_dir={tmp_path / 'run'}", "optim.preview_every=2"])
    assert amp_dtype(cfg, torch.device("cuda")) in (torch.bfloat16, torch.float16)
    result = train(cfg, progress=False)
    assert result.step == 2 and (tmp_path / "run" / "checkpoints" / "last.ckpt").is_file()
    assert next(result.model.parameters()).device.type == "cuda"


def test_inference_on_cuda_matches_the_cpu_exact_path():
    from viewseg.model import render_image
    from viewseg.model.inference import EXACT
    from tests.test_inference import _scene
    from tests.test_model import randomise_blocks, tiny_config
    from viewseg.model import ViewSeg

    torch.manual_seed(1)
    cpu = ViewSeg(tiny_config())
    randomise_blocks(cpu)
    cpu.eval()
    gpu = ViewSeg(tiny_config()).cuda().eval()
    gpu.load_state_dict(cpu.state_dict())
    src, K, c2w, K_t, c2w_t = _scene(cpu)
    ref = render_image(cpu, src, K, c2w, K_t, c2w_t, 24, 32, inference=EXACT)
    exact = render_image(gpu, src, K, c2w, K_t, c2w_t, 24, 32, inference=EXACT)
    fast = render_image(gpu, src, K, c2w, K_t, c2w_t, 24, 32)
    torch.testing.assert_close(exact.depth.cpu(), ref.depth, atol=1e-3, rtol=1e-3)
    assert (exact.semantic.cpu() == ref.semantic).float().mean() > 0.99
    assert (fast.semantic.cpu() == ref.semantic).float().mean() > 0.9
    assert (fast.depth.cpu() - ref.depth).abs().mean() < 0.05


def test_egl_renders_on_the_nvidia_device():
    from viewseg.render.egl import EGLRenderer

    with EGLRenderer() as r:
        assert "NVIDIA" in r.gl_renderer.upper(), f"EGL picked {r.gl_renderer!r}, not the NVIDIA GPU"
