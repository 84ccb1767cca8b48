"""The package's architecture, checked: imports only go down the layers, never across the
pivot/arm divide, and no module imports itself round a cycle. Also: every package's lazy
export table agrees with its ``TYPE_CHECKING`` mirror, and no exported name shadows a module."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import tomllib
from pathlib import Path

import pytest

import jaxpivot

PKG = Path(jaxpivot.__file__).parent
ROOT = PKG.parent

# rank of each layer: a module may import only from a lower rank (or its own package)
RANK = {"": 0, "kernels": 1, "pivot": 2, "arm": 2, "action": 3, "fit": 3, "sweeps": 3,
        "path": 3, "timing": 4, "task": 5, "sim": 6, "viewer": 7, "study": 7, "cli": 8}
PIVOT_SIDE, ARM_SIDE = {"pivot", "action", "fit", "sweeps"}, {"arm", "path", "timing"}
SUBPACKAGES = sorted(k for k in RANK if k)


def _modules() -> dict[str, Path]:
    out = {}
    for path in PKG.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Modules of jaxpivot that ``name`` imports (at any depth of its code)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        found |= {t for t in targets if t in known and t != name}
    return found


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in RANK) else ""


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(m, p, set(mods)) for m, p in mods.items()}


def _violations(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for mod, deps in graph.items():
        if mod in ("jaxpivot", "jaxpivot.__main__"):  # the facade and `python -m jaxpivot`
            continue
        a = _layer(mod)
        for dep in deps:
            b = _layer(dep)
            if dep == "jaxpivot":
                bad.append(f"{mod} imports the top-level facade")
            elif a == b:
                continue
            elif RANK[b] >= RANK[a] or ({a, b} & PIVOT_SIDE and {a, b} & ARM_SIDE):
                bad.append(f"{mod} ({a or 'ground'}) -> {dep} ({b or 'ground'})")
    return bad


def test_every_import_goes_down_a_layer():
    assert _violations(_graph()) == []


def test_the_layer_rule_fires():
    # an upward edge, a sideways edge across the divide and a facade import are each caught
    graph = {"jaxpivot.pivot.dynamics": {"jaxpivot.task.scene"},
             "jaxpivot.action.solve": {"jaxpivot.arm.robot"},
             "jaxpivot.arm.robot": {"jaxpivot"},
             "jaxpivot.task.scene": {"jaxpivot.pivot.params", "jaxpivot.errors"}}
    assert len(_violations(graph)) == 3


def test_no_import_cycle():
    graph = _graph()
    graph.pop("jaxpivot"), graph.pop("jaxpivot.__main__")
    # a module importing its own package's __init__ is how Python loads it, not a cycle
    graph = {v: {w for w in deps if not v.startswith(w + ".")} for v, deps in graph.items()}
    assert _cycles(graph) == []


def test_the_walker_sees_lazy_and_relative_imports():
    # imports inside functions count too: the CLI loads the planner only when it runs
    assert "jaxpivot.task.algorithm1" in _graph()["jaxpivot.cli.plan"]


def test_folder_listing_is_the_layer_map():
    folders = sorted(p.name for p in PKG.iterdir() if (p / "__init__.py").is_file())
    assert folders == SUBPACKAGES


def test_wheel_lists_every_package():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    on_disk = {"jaxpivot"} | {f"jaxpivot.{s}" for s in SUBPACKAGES}
    # the data packages: the trial logs, and robots/ with every folder under it (a folder
    # setuptools finds but the list lacks is shipped with a "Package would be ignored" warning)
    robots = ROOT / "robots"
    data = {"jaxpivot.data", "jaxpivot.robots"} | {
        "jaxpivot.robots." + ".".join(d.relative_to(robots).parts)
        for d in robots.rglob("*") if d.is_dir() and d.name != "__pycache__"}  # fmt: skip
    assert listed == on_disk | data


def _mirror(path: Path) -> dict[str, str]:
    tree = ast.parse(path.read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            for imp in node.body:
                out.update({a.name: imp.module for a in imp.names})
    return out


@pytest.mark.parametrize("package", ["jaxpivot"] + [f"jaxpivot.{s}" for s in SUBPACKAGES
                                                    if s != "cli"])
def test_lazy_table_equals_type_checking_mirror(package):
    mod = importlib.import_module(package)
    assert _mirror(Path(mod.__file__)) == mod._EXPORTS
    assert set(mod.__all__) - {"__version__"} == set(mod._EXPORTS)
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert missing == []


@pytest.mark.parametrize("package", ["jaxpivot"] + [f"jaxpivot.{s}" for s in SUBPACKAGES])
def test_no_exported_name_shadows_a_submodule(package):
    # `package.x` must not mean a function or a module depending on import order
    mod = importlib.import_module(package)
    modules = {m.name for m in pkgutil.iter_modules(mod.__path__)}
    assert [n for n in mod.__all__ if n in modules] == []


def test_top_level_is_small():
    # 36: PlanOptions joined (issue 28 part 6); its parts stay in jaxpivot.task
    assert 20 <= len(jaxpivot.__all__) <= 36


# The script folders: each file is run as a script (its folder first on sys.path), so a sibling
# is imported by its bare name (`from coldstart import ...`) or as `benchmarks.coldstart`.
SCRIPT_FOLDERS = ("benchmarks", "examples")


def _script_graph(folder: Path) -> dict[str, set[str]]:
    """For each script of ``folder``: the sibling scripts it imports (at any depth of its code)."""
    paths = {p.stem: p for p in folder.glob("*.py")}
    graph = {}
    for name, path in paths.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and not node.level:
                targets = [node.module or ""]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for t in targets:
                parts = t.split(".")
                if parts[0] == folder.name and len(parts) > 1:
                    parts = parts[1:]
                if parts[0] in paths and parts[0] != name:
                    found.add(parts[0])
        graph[name] = found
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every import circle a depth-first walk of ``graph`` meets, as [a, b, ..., a]."""
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(v: str, stack: list[str]) -> None:
        state[v] = 1
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if state.get(w) == 1:
                cycles.append(stack[stack.index(w):] + [w])
            elif w not in state:
                visit(w, stack)
        stack.pop()
        state[v] = 2

    for v in sorted(graph):
        if v not in state:
            visit(v, [])
    return cycles


@pytest.mark.parametrize("folder", SCRIPT_FOLDERS)
def test_no_import_cycle_among_the_scripts(folder):
    assert _cycles(_script_graph(ROOT / folder)) == []


def test_the_script_walker_finds_a_circle(tmp_path):
    # bare and folder-qualified sibling imports, lazy ones included, are edges; others are not
    folder = tmp_path / "benchmarks"
    folder.mkdir()
    (folder / "a.py").write_text("import os\n\ndef f():\n    from b import g\n")
    (folder / "b.py").write_text("from benchmarks.c import h\nimport numpy\n")
    (folder / "c.py").write_text("import a\n")
    (folder / "d.py").write_text("from c import h\n")
    graph = _script_graph(folder)
    assert graph == {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"c"}}
    assert _cycles(graph) == [["a", "b", "c", "a"]]


def test_the_pivot_room_holds_only_the_physics():
    # the sweep and compile machinery live in rooms of their own (jaxpivot.sweeps above,
    # jaxpivot.kernels below); what pivot/ imports of jaxpivot is the ground floor, the kernel
    # store and itself
    graph = _graph()
    for mod, deps in graph.items():
        if _layer(mod) == "pivot":
            assert {_layer(d) for d in deps} <= {"", "kernels", "pivot"}, (mod, deps)
    names = {p.stem for p in (PKG / "pivot").glob("*.py")}
    assert not names & {"sweeps", "sweep_result", "_sweep_lanes", "store", "distributed",
                        "ahead", "_kernel_store", "_pending"}


@pytest.mark.parametrize("name", ["sweep", "SweepResult", "StoredSweep", "compile_ahead",
                                  "AheadOfTime", "DistributedSweepError"])
def test_names_that_left_the_pivot_room_still_resolve_with_a_warning(name):
    import jaxpivot.pivot
    import jaxpivot.sweeps

    with pytest.warns(DeprecationWarning, match=f"jaxpivot.pivot.{name} moved to jaxpivot.sweeps"):
        old = getattr(jaxpivot.pivot, name)
    assert old is getattr(jaxpivot.sweeps, name)
    assert name not in jaxpivot.pivot.__all__ and name not in dir(jaxpivot.pivot)
