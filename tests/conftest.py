"""Test-suite set-up: JAX's persistent compilation cache (see ``jaxpivot.cache``), shared
with the command line, so that compiled kernels survive between runs of the suite; the order
in which the files run (the longest first); and the ``scripted_planner`` fixture of the
strategy tests."""

import pytest

from jaxpivot.cache import enable_compilation_cache

enable_compilation_cache()

# The files that take longest, longest first (seconds of one worker, summed over the file's
# tests: ``--junitxml`` of ``make test`` on the project's 2-core machine, 2026-12-24; the
# figures only order the files). ``make test`` hands whole files to its workers in collection
# order (``--dist loadfile --no-loadscope-reorder``): a long file handed out last would run
# alone at the end while the other worker idles.
LONGEST_FIRST = (
    "test_wheel.py",  # 159 s: builds the wheel, installs it with its dependencies
    "test_online_braking.py",  # 74
    "test_demo.py",  # 66
    "test_task.py",  # 63
    "test_replay_tail.py",  # 55
    "test_cold_start.py",  # 49
    "test_servo_reserve.py",  # 41
    "test_replay.py",  # 41
    "test_repivot.py",  # 37
    "test_robustness.py",  # 36
    "test_cache.py",  # 35
)


def pytest_collection_modifyitems(config, items):
    """Run the files of LONGEST_FIRST first, in its order; the others keep theirs after them
    (a stable sort: a file's tests keep their order)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture
def scripted_planner(monkeypatch):
    """``install(script)``: path planning, Algorithm 2 and the split inside the strategies
    replaced by ``script.plan``, ``script.pivot`` and ``script.split`` (returns the script);
    the flick that may replace a pivot (part of the pivot's planning) is left out."""
    from jaxpivot.task import algorithm1, strategies

    def install(script):
        monkeypatch.setattr(algorithm1, "first_shot_flick", lambda ctx, outcome: outcome)
        monkeypatch.setattr(strategies, "plan_segment_path", script.plan)
        monkeypatch.setattr(strategies, "_pivot_at_end", script.pivot)
        monkeypatch.setattr(strategies, "_split", script.split)
        return script

    return install
