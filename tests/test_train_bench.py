"""benchmarks/train_bench.py: the settings it times."""

import pytest

from tests.conftest import import_benchmark


def test_settings_take_overrides(monkeypatch):
    """--settings PRESET+KEY=VALUE,...: the preset with those overrides (its way of timing an option beside the
    plain preset); an unknown key is an error naming it."""
    from viewseg.core.config import ConfigError

    bench = import_benchmark(monkeypatch, "train_bench")
    plain = bench.setting("cpu-quality", 256)
    changed = bench.setting("cpu-quality+model.depth_weight=0.5,data.rays_per_image=64", 256)
    assert plain.model.depth_weight == 0.0 and changed.model.depth_weight == 0.5
    assert changed.data.rays_per_image == 64 and changed.model.n_coarse == plain.model.n_coarse == 24
    with pytest.raises(ConfigError, match="nope"):
        bench.setting("cpu-quality+model.nope=1", 256)
