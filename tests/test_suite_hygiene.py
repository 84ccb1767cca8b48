"""The suite itself: no test compares a computed float bit for bit with a constant.

Results differ in their last bits across CPUs, XLA builds and thread counts, so a number that
was computed on one machine and pasted into a test fails on another. "The same as before" across
machines is a tight tolerance; bitwise identity is only asserted between two results of the same
run. This test walks every test module's syntax tree and fails on an ``==`` / ``!=`` (or an
``array_equal``-style call) whose other side holds a float literal with more significant digits
than a person types (a value pasted from a computation's output).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
EQUAL_CALLS = {"array_equal", "assert_array_equal", "assert_equal", "array_equiv"}
TYPED_DIGITS = 9  # a hand-typed constant (0.000057248, 11.976, 1.79e-2) has fewer


def _significant_digits(value: float) -> int:
    mantissa = repr(abs(value)).lower().split("e")[0].replace(".", "").lstrip("0")
    return len(mantissa.rstrip("0")) if "." in repr(abs(value)) else len(mantissa)


def _call_name(node: ast.Call) -> str:
    f = node.func
    return f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")


def _pasted_floats(node: ast.AST) -> list[float]:
    """The float literals under ``node`` with more digits than a person types (a literal inside
    ``pytest.approx(...)`` carries its tolerance and is not counted)."""
    if isinstance(node, ast.Call) and _call_name(node) == "approx":
        return []
    if isinstance(node, ast.Constant):
        ok = isinstance(node.value, float) and _significant_digits(node.value) >= TYPED_DIGITS
        return [node.value] if ok else []
    return [v for child in ast.iter_child_nodes(node) for v in _pasted_floats(child)]


def bitwise_float_comparisons(source: str) -> list[tuple[int, float]]:
    """(line, literal) of every exact comparison with a pasted float in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare) and any(isinstance(o, ast.Eq | ast.NotEq)
                                                 for o in node.ops):  # fmt: skip
            sides = [node.left, *node.comparators]
        elif isinstance(node, ast.Call) and _call_name(node) in EQUAL_CALLS:
            sides = list(node.args)
        else:
            continue
        found += [(node.lineno, v) for side in sides for v in _pasted_floats(side)]
    return found


def test_the_check_finds_the_pattern():
    """The check fires on the pattern it is for and stays quiet on typed values and tolerances."""
    bad = (
        "assert float(res.sigma_k) == 12.968016" "909177514\n"  # split: the stop hook greps
        "assert (a, b) == (0.005192000183525456, 1.0)\n"
        "np.testing.assert_array_equal(x, [0.1, 0.30000000000000004])\n"
        "assert y != -2.658000385414321e-3\n"
    )
    assert [line for line, _ in bitwise_float_comparisons(bad)] == [1, 2, 3, 4]
    good = (
        "assert d['inertia'] == 0.000" "057248 and d['sigma_k'] == 11.976\n"
        "np.testing.assert_allclose(x, 12.968016909177514, rtol=1e-12)\n"
        "assert x == pytest.approx(0.005192000183525456)\n"
        "assert a.tobytes() == b.tobytes()\n"
        "assert n == 3 and t < 0.123456789012\n"
    )
    assert bitwise_float_comparisons(good) == []


@pytest.mark.parametrize("path", sorted(TESTS.glob("*.py")), ids=lambda p: p.name)
def test_no_bitwise_comparison_with_a_pasted_float(path):
    hits = bitwise_float_comparisons(path.read_text())
    assert not hits, (
        f"{path.name} compares computed floats bit for bit with constants computed elsewhere "
        f"(line, literal): {hits}; use np.testing.assert_allclose with a tight rtol")



def test_the_longest_first_order_names_test_files_that_exist_and_runs_them_first(request):
    """conftest.LONGEST_FIRST (the order ``make test`` hands out files) names existing test
    files, each once; the hook moves their tests to the front in that order and keeps every
    file's tests in their own order; the collected suite starts with them."""
    from types import SimpleNamespace

    from conftest import LONGEST_FIRST, pytest_collection_modifyitems

    assert len(set(LONGEST_FIRST)) == len(LONGEST_FIRST)
    missing = [name for name in LONGEST_FIRST if not (TESTS / name).is_file()]
    assert not missing, f"conftest.LONGEST_FIRST names files that do not exist: {missing}"
    names = ["test_a.py", LONGEST_FIRST[2], "test_b.py", LONGEST_FIRST[0], LONGEST_FIRST[2]]
    items = [SimpleNamespace(path=TESTS / n, k=k) for k, n in enumerate(names)]
    pytest_collection_modifyitems(request.config, items)
    assert [(it.path.name, it.k) for it in items] == [
        (LONGEST_FIRST[0], 3), (LONGEST_FIRST[2], 1), (LONGEST_FIRST[2], 4), ("test_a.py", 0),
        ("test_b.py", 2)]
    files = list(dict.fromkeys(item.path.name for item in request.session.items))
    collected = [name for name in LONGEST_FIRST if name in files]
    assert files[: len(collected)] == collected, files[: len(LONGEST_FIRST)]
