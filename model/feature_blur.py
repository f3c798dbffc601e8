"""``model.feature_blur``: a learned, per-channel mix of each pass's latent maps with a box-blurred copy of them.

A perturbed source camera projects a point to the wrong place in its view, by about ``f tan(theta)``: at the
training resolution (128x96, f = 111 px) 10 deg moves a projection by 19 px, about 5 cells of the stride-4
feature maps. A model that samples its features at one bilinear point cannot hedge against that; one that can
also read the mean of the features around the projection can, by as much as it learns to. Per pass, the maps
the implicit function samples (the lin_z and semantic-skip projections of the features,
:mod:`viewseg.model.mlp`) become

    M' = M + gain * mix[l] * (box_k(M) - M)                     per latent channel l

``box_k`` the mean over a k x k window of feature cells (``avg_pool2d``, stride 1, centred, the window cut at the
border: still a mean), ``mix`` (latent_dim,) starting at zero (so the model computes what it did without the layer:
``--init-from`` a run without it loads with ``mix`` at zero) and ``gain`` a fixed factor that lets Adam move the
mix by ``gain x lr`` per step instead of lr (at 5e-4, 300 fine-tuning steps move a weight by < 0.15 otherwise).

Every operation is linear in the maps, so blurring the projected maps equals projecting blurred features, the form
the reference in ``tests/reference/viewseg_query.py`` computes.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

#: The fixed factor of :class:`LatentBlur`'s mix (module docstring).
MIX_GAIN = 20.0


def box_blur(maps: torch.Tensor, kernel: int) -> torch.Tensor:
    """The mean over each cell's ``kernel`` x ``kernel`` window (cut at the border): (..., L, h, w) -> same shape."""
    flat = maps.reshape(-1, *maps.shape[-3:])  # (N, L, h, w)
    out = F.avg_pool2d(flat, kernel, stride=1, padding=kernel // 2, count_include_pad=False)
    return out.reshape(maps.shape)


class LatentBlur(nn.Module):
    """``M + MIX_GAIN * mix * (box_blur(M, kernel) - M)`` per latent channel (module docstring)."""

    def __init__(self, channels: int, kernel: int):
        super().__init__()
        if kernel < 3 or kernel % 2 == 0:
            raise ValueError(f"feature_blur needs an odd kernel >= 3 (feature cells), got {kernel}")
        self.kernel = kernel
        self.mix = nn.Parameter(torch.zeros(channels))

    def weights(self) -> torch.Tensor:
        """The effective per-channel mix (L,): 0 = the sharp maps, 1 = the blurred ones."""
        return MIX_GAIN * self.mix

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        """(B, V, L, h, w) latent maps -> the mixed maps, same shape and dtype."""
        mix = self.weights().to(maps.dtype)[:, None, None]  # (L, 1, 1)
        return maps + mix * (box_blur(maps, self.kernel) - maps)
