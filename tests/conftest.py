"""Test-suite set-up: JAX's persistent compilation cache (see ``jaxpivot.cache``), shared
with the command line, so that compiled kernels survive between runs of the suite; and the
``scripted_planner`` fixture of the strategy tests."""

import pytest

from jaxpivot.cache import enable_compilation_cache

enable_compilation_cache()


@pytest.fixture
def scripted_planner(monkeypatch):
    """``install(script)``: path planning, Algorithm 2 and the split inside the strategies
    replaced by ``script.plan``, ``script.pivot`` and ``script.split`` (returns the script)."""
    from jaxpivot.task import strategies

    def install(script):
        monkeypatch.setattr(strategies, "plan_segment_path", script.plan)
        monkeypatch.setattr(strategies, "_pivot_at_end", script.pivot)
        monkeypatch.setattr(strategies, "_split", script.split)
        return script

    return install
