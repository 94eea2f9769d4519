"""The package's layout: imports point one way (no cycle, counting imports inside
functions), a function-local import only for an optional dependency, a short top level,
short functions and no dates in the source. These are the structure's rules
(`ressafe_jax/__init__.py`); a change that breaks one fails here, naming the place."""

from __future__ import annotations

import ast
import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "ressafe_jax"
OPTIONAL = {"onnx", "imageio_ffmpeg"}  # extras (pyproject), imported where used
MAX_TOP_MODULES, MAX_FUNCTION_LINES, MAX_LOCAL_IMPORTS = 10, 50, 5


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(SRC).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _targets(node: ast.AST, modules: dict) -> list[str]:
    """The project modules an import statement loads (`from pkg import sub` -> pkg.sub)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name in modules]
    if node.module is None or not node.module.startswith("ressafe_jax"):
        return []
    subs = [f"{node.module}.{a.name}" for a in node.names]
    return [s for s in subs if s in modules] or [node.module]


def _graph() -> tuple[dict[str, set[str]], list[tuple[str, int, str]]]:
    """Every import edge between project modules, and every function-local import."""
    modules = _modules()
    edges, local = {m: set() for m in modules}, []
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        for fn in (n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef,
                                                                ast.AsyncFunctionDef))):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    mod = node.module if isinstance(node, ast.ImportFrom) else node.names[0].name
                    local.append((name, node.lineno, mod or ""))
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges[name].update(t for t in _targets(node, modules) if t != name)
    return edges, local


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One import cycle, as the modules along it, or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(edges.get(m, ())):
            if state.get(n) == "open":
                return stack[stack.index(n):] + [n]
            if n not in state and (found := visit(n)):
                return found
        state[m] = "done"
        stack.pop()
        return None

    for m in sorted(edges):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_imports_point_one_way():
    edges, _ = _graph()
    assert _cycle(edges) is None, " -> ".join(_cycle(edges))


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_function_local_imports_are_optional_dependencies_only():
    _, local = _graph()
    other = [f"{m}:{line} {mod}" for m, line, mod in local if mod.split(".")[0] not in OPTIONAL]
    assert not other, f"function-local imports of required modules: {other}"
    assert len(local) <= MAX_LOCAL_IMPORTS, local


def test_top_level_is_short_and_functions_are_short():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= MAX_TOP_MODULES, top
    long = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name} ({length})")
    assert not long, long


def test_no_dates_in_the_source():
    dated = [f"{p.relative_to(SRC)}:{i + 1}" for p in PACKAGE.rglob("*.py")
             for i, line in enumerate(p.read_text().splitlines())
             if re.search(r"20\d\d-\d\d-\d\d", line)]
    assert not dated, f"dates belong in BENCHMARKS.md or an experiment README: {dated}"


def test_every_package_ships_and_every_command_runs_as_a_module():
    """pyproject lists every package folder under src/ (plus the two data packages), and
    each command of cli/ is `python -m ressafe_jax.<name>` and a `ressafe-<name>` script."""
    import importlib.util
    import tomllib

    project = tomllib.loads((SRC.parent / "pyproject.toml").read_text())
    listed = set(project["tool"]["setuptools"]["packages"])
    folders = {".".join(p.parent.relative_to(SRC).parts) for p in PACKAGE.rglob("__init__.py")}
    assert folders <= listed, sorted(folders - listed)
    assert listed - folders == {"ressafe_jax.g1_mjcf", "ressafe_jax.default_reference"}
    scripts = project["project"]["scripts"]
    for path in sorted((PACKAGE / "cli").glob("*.py")):
        if path.stem == "__init__":
            continue
        library = PACKAGE / path.stem  # a library package of the command's name (motions)
        if library.is_dir():
            assert f"ressafe_jax.cli.{path.stem}" in (library / "__main__.py").read_text()
        else:
            assert importlib.util.find_spec(f"ressafe_jax.{path.stem}").origin == str(path)
        entry = f"ressafe_jax.cli.{path.stem}:run"
        assert entry in scripts.values(), f"no [project.scripts] entry for {entry}"
    for name, entry in scripts.items():  # and every script names a command of cli/
        module, _, function = entry.partition(":")
        assert (PACKAGE / "cli" / f"{module.rsplit('.', 1)[-1]}.py").is_file(), name
        assert module.startswith("ressafe_jax.cli.") and function == "run", name
