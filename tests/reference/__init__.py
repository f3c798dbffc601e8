"""Slow, obvious reference implementations that tests (and benchmarks, run from the repository root) compare the
fast production code against. Production modules never import them."""
