"""model.semantic_skip_pool=contrast: the skip's view gates also see how each view's state differs from the others."""

import pytest
import torch

from viewseg.model import ModelConfig, ViewSeg
from viewseg.model.mlp import ResnetFC


def _mlp(pool: str, view_spread: bool = False) -> ResnetFC:
    torch.manual_seed(0)
    f = ResnetFC(d_in=7, d_latent=6, hidden=16, num_classes=5, trunk_blocks=3, combine_layer=2, n_head_blocks=1,
                 semantic_skip=True, semantic_skip_pool=pool, view_spread=view_spread).double()
    with torch.no_grad():
        for block in (*f.trunk, *f.sem_head, *f.rgb_head):
            block.fc_1.weight.normal_(std=0.1)  # fc_1 starts at zero: make every block matter
        for p in (f.lin_sem.weight, f.lin_sem.bias, f.skip_gate.weight):
            p.normal_(std=0.5)
        if view_spread:
            f.lin_spread.weight.normal_(std=0.3)
    return f


@pytest.mark.parametrize("view_spread", [False, True])
def test_contrast_gate_scores_each_views_deviation_from_the_mean(view_spread):
    """Block by block: skip = sum_j softmax_j(skip_gate(h_j) + skip_contrast(|h_j - mean_j h_j|)) lin_sem(phi_j), h_j
    view j's state after the per-view blocks; zero skip_contrast (its start) is the learned pool, parameter for
    parameter; the density and colour do not depend on it (with view_spread on too, which shares the deviation)."""
    f = _mlp("contrast", view_spread)
    x, z = torch.randn(2, 3, 11, 7, dtype=torch.float64), torch.randn(2, 3, 11, 6, dtype=torch.float64)  # (B, V, N, .)
    learned = _mlp("learned", view_spread)
    learned.load_state_dict({k: v for k, v in f.state_dict().items() if not k.startswith("skip_contrast.")})
    for a, b in zip(f(x, f.latent_terms(z)), learned(x, learned.latent_terms(z))):
        torch.testing.assert_close(a, b, atol=0, rtol=0)  # skip_contrast at zero: the learned pool

    with torch.no_grad():
        f.skip_contrast.weight.normal_(std=1.0), f.skip_contrast.bias.normal_(std=1.0)
    h = f.lin_in(x)
    for i in range(f.combine_layer):
        h = f.trunk[i](h + f.lin_z[i](z))  # (B, V, N, hidden): each view on its own
    mean = h.mean(dim=1, keepdim=True)  # (B, 1, N, hidden)
    scores = [h[:, j] @ f.skip_gate.weight[0] + f.skip_gate.bias[0]
              + (h[:, j] - mean[:, 0]).abs() @ f.skip_contrast.weight[0] + f.skip_contrast.bias[0] for j in range(3)]
    w = torch.softmax(torch.stack(scores, dim=1), dim=1)  # (B, V, N)
    w_learned = torch.softmax(h @ f.skip_gate.weight[0] + f.skip_gate.bias[0], dim=1)  # (B, V, N)
    assert (w - w_learned).abs().max() > 0.05  # the contrast really moves the weights here
    want = (w[..., None] * (z @ f.lin_sem.weight.t() + f.lin_sem.bias)).sum(dim=1)  # (B, N, K)
    rgb, sigma, logits = f(x, f.latent_terms(z))
    rgb_l, sigma_l, logits_l = learned(x, learned.latent_terms(z))
    with torch.no_grad():
        f.lin_sem.weight.zero_(), f.lin_sem.bias.zero_()
    _, _, plain = f(x, f.latent_terms(z))
    torch.testing.assert_close(logits - plain, want, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(rgb, rgb_l, atol=0, rtol=0)
    torch.testing.assert_close(sigma, sigma_l, atol=0, rtol=0)


def test_contrast_gradient_is_finite_when_the_views_agree_and_flows_when_they_differ():
    f = _mlp("contrast")
    x, z = torch.randn(1, 1, 11, 7, dtype=torch.float64), torch.randn(1, 1, 11, 6, dtype=torch.float64)
    x, z = x.expand(-1, 3, -1, -1), z.expand(-1, 3, -1, -1)  # (B, V, N, .): three copies of one view
    f(x, f.latent_terms(z))[2].square().sum().backward()  # every deviation 0, where |.| has a kink
    for name, p in f.named_parameters():
        assert p.grad is None or torch.isfinite(p.grad).all(), name
    f.zero_grad()
    x, z = torch.randn(1, 3, 11, 7, dtype=torch.float64), torch.randn(1, 3, 11, 6, dtype=torch.float64)
    f(x, f.latent_terms(z))[2].square().sum().backward()
    assert f.skip_contrast.weight.grad.abs().sum() > 0


def test_init_from_a_learned_pool_run_starts_the_contrast_at_zero():
    """--init-from a learned-pool checkpoint: its skip_gate loaded, skip_contrast zero, one message naming it."""
    from tests.test_model import finetune_into, tiny_config

    torch.manual_seed(0)
    src = ViewSeg(tiny_config(semantic_skip=True, semantic_skip_pool="learned"))
    with torch.no_grad():
        src.mlp_fine.skip_gate.weight.normal_()
    model = ViewSeg(tiny_config(semantic_skip=True, semantic_skip_pool="contrast"))
    started, logs = finetune_into(src, model, "mlp_coarse.skip_contrast.weight")
    assert started == sorted(f"mlp_{p}.skip_contrast.{t}" for p in ("coarse", "fine") for t in ("bias", "weight"))
    assert len(logs) == 1 and "skip_contrast" in logs[0] and "run/last.ckpt" in logs[0]


def test_contrast_pool_is_validated():
    with pytest.raises(ValueError, match="semantic_skip_pool"):
        ModelConfig(semantic_skip_pool="contrast")  # needs the skip
    with pytest.raises(ValueError, match="semantic_skip_pool"):
        ResnetFC(d_in=7, d_latent=6, hidden=8, num_classes=5, trunk_blocks=3, combine_layer=2, n_head_blocks=1,
                 semantic_skip_pool="contrast")
    assert ModelConfig(semantic_skip=True, semantic_skip_pool="contrast").semantic_skip_pool == "contrast"
