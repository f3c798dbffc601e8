"""model.view_spread: the source views' disagreement where they meet, added to the implicit function's state."""

import sys
from pathlib import Path

import pytest
import torch

from viewseg.model import ModelConfig, ViewSeg
from viewseg.model.mlp import ResnetFC


def _mlp(view_spread: bool, combine_layer: int = 2) -> ResnetFC:
    torch.manual_seed(0)
    f = ResnetFC(d_in=7, d_latent=6, hidden=16, num_classes=5, trunk_blocks=3, combine_layer=combine_layer,
                 n_head_blocks=1, semantic_skip=True, semantic_skip_pool="learned", view_spread=view_spread).double()
    with torch.no_grad():
        for block in (*f.trunk, *f.sem_head, *f.rgb_head):
            block.fc_1.weight.normal_(std=0.1)  # fc_1 starts at zero: make every block matter
        for p in (f.lin_sem.weight, f.skip_gate.weight):
            p.normal_(std=0.5)
    return f


@pytest.mark.parametrize("combine_layer", [2, 3])
def test_spread_is_the_mean_absolute_deviation_of_the_views_states(combine_layer):
    """Block by block: h = mean_j h_j + lin_spread(mean_j |h_j - mean_j h_j|) where the views meet (after the
    per-view blocks, or after the whole trunk when combine_layer = trunk_blocks); zero lin_spread (its start) is
    the model without the option, parameter for parameter."""
    f = _mlp(True, combine_layer)
    x, z = torch.randn(2, 3, 11, 7, dtype=torch.float64), torch.randn(2, 3, 11, 6, dtype=torch.float64)  # (B, V, N, .)
    plain = _mlp(False, combine_layer)
    plain.load_state_dict({k: v for k, v in f.state_dict().items() if not k.startswith("lin_spread.")})
    for a, b in zip(f(x, f.latent_terms(z)), plain(x, plain.latent_terms(z))):
        torch.testing.assert_close(a, b, atol=0, rtol=0)  # lin_spread at zero: the plain mean

    with torch.no_grad():
        f.lin_spread.weight.normal_(std=0.3), f.lin_spread.bias.normal_(std=0.3)
    terms = f.latent_terms(z)[..., :-5].split(16, dim=-1)  # combine_layer x (B, V, N, hidden)
    h = f.lin_in(x)  # (B, V, N, hidden)
    for i in range(combine_layer):
        h = f.trunk[i](h + terms[i])
    mean = h.mean(dim=1)  # (B, N, hidden)
    mad = torch.stack([(h[:, j] - mean).abs() for j in range(3)]).mean(0)  # (B, N, hidden)
    assert mad.min() >= 0 and mad.mean() > 0.01
    hc = mean + mad @ f.lin_spread.weight.t() + f.lin_spread.bias
    for block in f.trunk[combine_layer:]:
        hc = block(hc)
    out = f.rgb_out(torch.relu(f.rgb_head[0](hc)))
    rgb, sigma, logits = f(x, f.latent_terms(z))
    torch.testing.assert_close(rgb, torch.sigmoid(out[..., :3]), atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(sigma, f.density(out[..., 3]), atol=1e-10, rtol=1e-10)
    _, _, plain_logits = plain(x, plain.latent_terms(z))
    assert (logits - plain_logits).abs().max() > 1e-3  # the spread reaches the semantics too


def test_spread_gradient_is_finite_when_the_views_agree():
    """Identical views (every deviation 0, where |.| has a kink): finite gradients, lin_spread's weight gets none
    (its input is 0 up to the rounding of the mean), its bias does."""
    f = _mlp(True)
    x, z = torch.randn(1, 1, 11, 7, dtype=torch.float64), torch.randn(1, 1, 11, 6, dtype=torch.float64)
    x, z = x.expand(-1, 3, -1, -1), z.expand(-1, 3, -1, -1)  # (B, V, N, .): three copies of one view
    rgb, sigma, logits = f(x, f.latent_terms(z))
    (rgb.sum() + sigma.sum() + logits.square().sum()).backward()
    for name, p in f.named_parameters():
        assert p.grad is None or torch.isfinite(p.grad).all(), name
    assert f.lin_spread.weight.grad.abs().max() < 1e-12 < f.lin_spread.bias.grad.abs().max()  # mean: rounding


def test_init_from_a_run_without_the_spread_starts_it_at_zero():
    """--init-from a checkpoint without lin_spread: every other tensor loaded, lin_spread zero, one message."""
    from tests.test_model import finetune_into, tiny_config

    torch.manual_seed(0)
    src = ViewSeg(tiny_config(semantic_skip=True))
    model = ViewSeg(tiny_config(semantic_skip=True, semantic_skip_pool="learned", view_spread=True))
    started, logs = finetune_into(src, model, "mlp_coarse.lin_spread.weight")
    assert started == sorted(f"mlp_{p}.{m}.{t}" for p in ("coarse", "fine") for m in ("lin_spread", "skip_gate")
                             for t in ("bias", "weight"))
    assert len(logs) == 1 and "lin_spread or skip_gate" in logs[0] and "run/last.ckpt" in logs[0]


def test_spread_settings_are_validated():
    with pytest.raises(ValueError, match="view_spread"):
        ModelConfig(view_spread=True, released_quirk=True)
    with pytest.raises(ValueError, match="view_spread"):
        ResnetFC(d_in=7, d_latent=6, hidden=8, num_classes=5, trunk_blocks=3, combine_layer=2, n_head_blocks=1,
                 released_quirk=True, view_spread=True)


def test_train_bench_settings_take_overrides(monkeypatch):
    """benchmarks/train_bench.py --settings PRESET+KEY=VALUE,...: the preset with those overrides (its way of timing
    an option such as view_spread beside the plain preset)."""
    import importlib.util

    root = Path(__file__).resolve().parents[1] / "benchmarks"
    spec = importlib.util.spec_from_file_location("train_bench_settings", root / "train_bench.py")
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, bench)  # its dataclasses look their module up
    spec.loader.exec_module(bench)
    plain = bench.setting("cpu-quality", 256)
    changed = bench.setting("cpu-quality+model.view_spread=true,data.rays_per_image=64", 256)
    assert not plain.model.view_spread and changed.model.view_spread and changed.data.rays_per_image == 64
    assert changed.model.n_coarse == plain.model.n_coarse == 24
    from viewseg.core.config import ConfigError

    with pytest.raises(ConfigError, match="nope"):
        bench.setting("cpu-quality+model.nope=1", 256)
