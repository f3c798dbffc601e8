"""Process-level set-up of the commands that run a model: the device, tuning for a CPU (call these from an
entry point, never at import), and :class:`CompiledOrEager`, the one torch.compile wrapper with an eager fallback.

The implicit function allocates many (points x 128) float tensors per step (about 130 MB each at the paper's
sizes). glibc serves every block above its mmap threshold with a fresh ``mmap`` and unmaps it on free, so each
allocation page-faults its memory in again: measured here, 1.5 M page faults (6 GB) per fine-pass MLP forward +
backward, about 40% of its time. Raising the mmap and trim thresholds keeps freed blocks in the heap for reuse.
The cost is a resident set that stays at the step's peak instead of shrinking between steps.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys
import warnings

#: glibc ``mallopt`` parameter numbers (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def tune_cpu_allocator(keep_bytes: int = 1 << 30) -> bool:
    """Let glibc malloc keep and reuse freed blocks up to ``keep_bytes`` (process-wide; GPU memory is unaffected).

    Returns True when applied, False where it does not apply (not Linux/glibc).
    """
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c") or "libc.so.6"
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl or another libc without mallopt
        return False
    keep = int(min(keep_bytes, 2**31 - 1))
    return mallopt(_M_MMAP_THRESHOLD, keep) == 1 and mallopt(_M_TRIM_THRESHOLD, keep) == 1


DEVICE_NAMES = "auto, cpu, cuda or cuda:N"
"""The device names the commands take (:func:`is_device_name`, :func:`resolve_device`)."""


def is_device_name(name: str) -> bool:
    """Whether ``name`` is one of :data:`DEVICE_NAMES` (checked before any device is opened)."""
    return name in ("auto", "cpu", "cuda") or name.startswith("cuda:")


def resolve_device(name: str):
    """``auto`` -> CUDA when available, else the CPU; any other name -> ``torch.device(name)`` (cpu, cuda:1 ...)."""
    import torch

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def prepare_device(name: str):
    """:func:`resolve_device`, then :func:`tune_cpu_allocator` when that is the CPU (for model-running commands)."""
    device = resolve_device(name)
    if device.type == "cpu":
        tune_cpu_allocator()
    return device


class CompiledOrEager:
    """``torch.compile(fn)`` made on first call, falling back to ``fn`` itself, with one warning, when compilation
    or the compiled call fails (no C++ compiler, an unsupported platform). ``fn`` may be a module (parameters
    shared). Not an ``nn.Module``: kept beside a model, state dicts and checkpoints never see it."""

    def __init__(self, fn, name: str, dynamic: bool | None):
        self.eager = fn
        self.name = name
        self.dynamic = dynamic
        self.compiled = None
        self.failed = False

    def __call__(self, *args):
        if not self.failed:
            try:
                if self.compiled is None:
                    import torch

                    self.compiled = torch.compile(self.eager, dynamic=self.dynamic)
                return self.compiled(*args)
            except Exception as e:  # noqa: BLE001 - any compiler failure: run eagerly
                warnings.warn(f"torch.compile of the {self.name} failed, running it eagerly: {type(e).__name__}: {e}")
                self.failed = True
        return self.eager(*args)
