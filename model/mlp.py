"""The implicit function f: a PixelNeRF-style fully connected ResNet with ViewSeg's two output branches.

Per source view j, for every point x (paper Sec. 3.2, supplementary):

    h_j = lin_in(gamma(x_j), d_j)                        x_j, d_j: point and unit view direction in camera j's frame
    for i < combine_layer:   h_j = block_i(h_j + lin_z[i](phi_j(x)))        phi_j: sampled 256-d feature
    h = mean_j h_j                                        (after block combine_layer - 1)
    remaining trunk blocks on h (none with the defaults 5 = 3 + 2)
    rgb, sigma = sigmoid / relu of rgb_out(relu(rgb_head(h)))           n_head_blocks blocks (sigma: softplus option)
    logits     = sem_out(relu(sem_head(h)))                              n_head_blocks blocks
    (semantic_skip) logits += mean_j lin_sem(phi_j(x))                    a 2D classifier on each view's feature
    (pool learned)  logits += sum_j softmax_j(skip_gate(h_j)) lin_sem(phi_j(x))    h_j: view j's state at the mean

Residual block: ``x + fc_1(relu(fc_0(relu(x))))`` with fc_1 zero-initialised (so each block starts as identity).

``released_quirk=True`` reproduces the official code, whose block calls sit outside the loop (an indentation slip):
``h = mean_j(lin_in(...) + sum_i lin_z[i](phi_j))`` then only the LAST block of each branch. The trunk blocks and the
first ``n_head_blocks - 1`` blocks of each branch are then unused (the official code needed
``find_unused_parameters=True``); to load a released checkpoint map its ``blocks[-1]`` to ``rgb_head[-1]`` and
``semantic_blocks[-1]`` to ``sem_head[-1]``.

Latent terms: every ``lin_z[i](phi)`` is linear in phi, and bilinear sampling is a convex combination, so the fast path
applies the stacked lin_z weights to the (small) feature map BEFORE sampling and adds the biases after (an
out-of-view point has phi = 0 so its term is the bias alone). :meth:`ResnetFC.latent_terms` is the direct form.
The semantic skip's ``lin_sem`` is linear in phi too: its K rows are stacked below the lin_z rows, so its terms
arrive as the last K channels of the latent terms.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _kaiming(linear: nn.Linear) -> nn.Linear:
    nn.init.kaiming_normal_(linear.weight, a=0, mode="fan_in")
    nn.init.zeros_(linear.bias)
    return linear


class ResidualBlock(nn.Module):
    """``x + fc_1(relu(fc_0(relu(x))))``, width ``hidden``; fc_1 starts at zero.

    The residual sum is fused into fc_1's GEMM and the inner relu runs in place: on a CPU each avoided
    (points x hidden) temporary saves its allocation and page faults, a large share of the MLP's time.
    """

    def __init__(self, hidden: int):
        super().__init__()
        self.fc_0 = _kaiming(nn.Linear(hidden, hidden))
        self.fc_1 = nn.Linear(hidden, hidden)
        nn.init.zeros_(self.fc_1.weight)
        nn.init.zeros_(self.fc_1.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., hidden) -> (..., hidden)."""
        x2 = x.reshape(-1, x.shape[-1])  # (M, hidden)
        a = F.relu(self.fc_0(F.relu(x2)), inplace=True)  # fc_0's output is not saved for backward
        out = torch.addmm(x2, a, self.fc_1.weight.t())  # x + fc_1(a) - bias, one GEMM pass
        out.add_(self.fc_1.bias.to(out.dtype))  # in out's dtype: a float32 bias would round-trip bf16 out (autocast)
        return out.view(x.shape)


class ResnetFC(nn.Module):
    """f(gamma(x), d, phi_1(x) .. phi_V(x)) -> (rgb, sigma, semantic logits), conventions in the module docstring."""

    def __init__(
        self,
        d_in: int,
        d_latent: int,
        hidden: int,
        num_classes: int,
        trunk_blocks: int,
        combine_layer: int,
        n_head_blocks: int,
        released_quirk: bool = False,
        density_activation: str = "relu",
        semantic_skip: bool = False,
        semantic_skip_pool: str = "mean",
    ):
        super().__init__()
        if semantic_skip and released_quirk:
            raise ValueError("semantic_skip is not part of the released model: it needs released_quirk=False")
        if density_activation not in ("relu", "softplus"):
            raise ValueError(f"density_activation must be relu or softplus, got {density_activation!r}")
        self.density = F.relu if density_activation == "relu" else F.softplus
        if not 1 <= combine_layer <= trunk_blocks:
            raise ValueError(f"need 1 <= combine_layer <= trunk_blocks, got {combine_layer}, {trunk_blocks}")
        self.hidden = hidden
        self.combine_layer = combine_layer
        self.released_quirk = released_quirk
        self.lin_in = _kaiming(nn.Linear(d_in, hidden))
        self.lin_z = nn.ModuleList(_kaiming(nn.Linear(d_latent, hidden)) for _ in range(combine_layer))
        self.trunk = nn.ModuleList(ResidualBlock(hidden) for _ in range(trunk_blocks))
        self.rgb_head = nn.ModuleList(ResidualBlock(hidden) for _ in range(n_head_blocks))
        self.sem_head = nn.ModuleList(ResidualBlock(hidden) for _ in range(n_head_blocks))
        self.rgb_out = _kaiming(nn.Linear(hidden, 4))  # rgb (3) + sigma (1)
        self.sem_out = _kaiming(nn.Linear(hidden, num_classes))
        self.lin_sem = None
        if semantic_skip:  # zero: the skip starts neutral unless initialised from a 2D classifier
            self.lin_sem = nn.Linear(d_latent, num_classes)
            nn.init.zeros_(self.lin_sem.weight)
            nn.init.zeros_(self.lin_sem.bias)
        if semantic_skip_pool not in ("mean", "learned"):
            raise ValueError(f"semantic_skip_pool must be mean or learned, got {semantic_skip_pool!r}")
        if semantic_skip_pool != "mean" and not semantic_skip:
            raise ValueError(f"semantic_skip_pool={semantic_skip_pool!r} needs semantic_skip")
        self.skip_gate = None
        if semantic_skip_pool == "learned":  # zero: equal weights, i.e. the mean, until it learns
            self.skip_gate = nn.Linear(hidden, 1)
            nn.init.zeros_(self.skip_gate.weight)
            nn.init.zeros_(self.skip_gate.bias)

    @property
    def skip_dim(self) -> int:
        """Channels of the semantic skip at the end of the latent terms: K with ``semantic_skip``, else 0."""
        return 0 if self.lin_sem is None else self.lin_sem.out_features

    @property
    def latent_dim(self) -> int:
        """Channels of the latent terms :meth:`forward` takes: combine_layer * hidden (hidden with the quirk), plus
        K for the semantic skip."""
        return (self.hidden if self.released_quirk else self.combine_layer * self.hidden) + self.skip_dim

    def latent_projection(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Stacked lin_z weights (latent_dim, C) and biases (latent_dim,): block i uses rows i*hidden:(i+1)*hidden;
        with the quirk the terms are summed, so the weights are too; the semantic skip's K rows come last."""
        weight = torch.cat([lin.weight for lin in self.lin_z], dim=0)  # (L * hidden, C)
        bias = torch.cat([lin.bias for lin in self.lin_z], dim=0)  # (L * hidden,)
        if self.released_quirk:
            weight = weight.unflatten(0, (-1, self.hidden)).sum(0)  # (hidden, C)
            bias = bias.unflatten(0, (-1, self.hidden)).sum(0)  # (hidden,)
        if self.lin_sem is not None:
            weight = torch.cat([weight, self.lin_sem.weight], dim=0)  # (L * hidden + K, C)
            bias = torch.cat([bias, self.lin_sem.bias], dim=0)
        return weight, bias

    def latent_terms(self, z: torch.Tensor) -> torch.Tensor:
        """Direct form: (..., C) sampled features -> (..., latent_dim) = lin_z[i](z) for each i (summed if quirk),
        then the semantic skip's lin_sem(z)."""
        terms = [lin(z) for lin in self.lin_z]
        if self.released_quirk:
            return torch.stack(terms, dim=0).sum(0)
        if self.lin_sem is not None:
            terms.append(self.lin_sem(z))
        return torch.cat(terms, dim=-1)

    def _before_meet(self, x: torch.Tensor, z_terms: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Each view's state where the views meet (B, V, N, hidden), after ``combine_layer`` trunk blocks, and its
        skip logits (B, V, N, K), or None without the semantic skip (:meth:`forward`'s arguments)."""
        h = self.lin_in(x)  # (B, V, N, hidden)
        skip = None
        if self.lin_sem is not None:
            z_terms, skip = z_terms.split([z_terms.shape[-1] - self.skip_dim, self.skip_dim], dim=-1)
        terms = z_terms.split(self.hidden, dim=-1)  # combine_layer x (B, V, N, hidden); one backward copy
        for i in range(self.combine_layer):
            h = self.trunk[i](h + terms[i])
        return h, skip

    def _pool_skip(self, skip: torch.Tensor | None, h_views: torch.Tensor) -> torch.Tensor | None:
        """(B, V, N, K) per-view skip logits -> (B, N, K): their mean, or with ``skip_gate`` their sum weighted by
        :meth:`view_weights` of the views' states ``h_views`` (B, V, N, hidden) where they meet."""
        if skip is None:
            return None
        if self.skip_gate is None:
            return skip.mean(dim=1)
        return (self.view_weights(h_views).to(skip.dtype) * skip).sum(dim=1)

    def view_weights(self, h_views: torch.Tensor) -> torch.Tensor:
        """The learned pool's weights of the views (B, V, N, 1): a softmax over V of ``skip_gate`` of each view's
        state (B, V, N, hidden), in the states' dtype (float32 for half precision)."""
        scores = self.skip_gate(h_views)  # (B, V, N, 1)
        if scores.dtype in (torch.float16, torch.bfloat16):
            scores = scores.float()  # the softmax in float32 under autocast
        return torch.softmax(scores, dim=1)

    def forward(self, x: torch.Tensor, z_terms: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """
        Args:
            x: (B, V, N, d_in) point encodings in each source view's frame.
            z_terms: (B, V, N, latent_dim) latent terms (:meth:`latent_terms` or the sampled projected map + bias).
        Returns:
            rgb (B, N, 3) in [0, 1], sigma (B, N) >= 0, semantic logits (B, N, K).
        """
        skip = None
        if self.released_quirk:
            h = (self.lin_in(x) + z_terms).mean(dim=1)  # (B, N, hidden)
            rgb_h = self.rgb_head[-1](h)
            sem_h = self.sem_head[-1](h)
        else:
            h_views, skip = self._before_meet(x, z_terms)  # (B, V, N, hidden), (B, V, N, K) or None
            h = h_views.mean(dim=1)  # (B, N, hidden): where the views meet
            skip = self._pool_skip(skip, h_views)  # (B, N, K) or None
            for block in self.trunk[self.combine_layer:]:
                h = block(h)
            rgb_h, sem_h = h, h
            for block in self.rgb_head:
                rgb_h = block(rgb_h)
            for block in self.sem_head:
                sem_h = block(sem_h)
        out = self.rgb_out(F.relu(rgb_h))  # (B, N, 4)
        logits = self.sem_out(F.relu(sem_h))  # (B, N, K)
        if skip is not None:
            logits = logits + skip  # (B, N, K): the views' pooled 2D logits at the point's projections
        return torch.sigmoid(out[..., :3]), self.density(out[..., 3]), logits

