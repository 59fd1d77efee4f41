"""Let an explicit --benchmark-enable run the benchmarks despite pyproject's --benchmark-skip."""

import pytest


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config: pytest.Config) -> None:
    """pytest-benchmark's --benchmark-enable alone does not lift --benchmark-skip; do it here."""
    if config.option.benchmark_enable:
        config.option.benchmark_skip = False
