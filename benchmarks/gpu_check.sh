#!/usr/bin/env bash
# The GPU path on a CUDA machine, in under 5 minutes (CI has no GPU; run this on the first CUDA machine you get):
#   1. the CUDA-marked tests (tests/test_cuda.py): a training step with mixed precision, whole-image inference on
#      the GPU against the CPU's exact path, the EGL renderer on the NVIDIA device;
#   2. the renderer tests on that EGL device (rasteriser = ray-cast reference);
#   3. timings: one cpu-small and one pixelnerf-setting training step per variant (benchmarks/train_bench.py runs
#      on the CPU; this times the same steps on CUDA), and whole-image inference at 128x96, exact and fast.
# Usage: benchmarks/gpu_check.sh            (from anywhere; uses .venv/bin/python unless PY is set)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export PYOPENGL_PLATFORM=egl
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
"$PY" -c "import torch; assert torch.cuda.is_available(), 'no CUDA device'; print('torch', torch.__version__, torch.cuda.get_device_name())"
timeout 150 "$PY" -m pytest -q -m cuda tests/test_cuda.py
timeout 60 "$PY" -m pytest -q tests/test_render_backends.py -k "raycast or orientation"
timeout 120 "$PY" benchmarks/gpu_timings.py
