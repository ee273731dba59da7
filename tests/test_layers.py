"""The package's layers: every import of aac_jax goes down, never up or sideways into a higher
layer, and no two packages import each other (a cycle), whatever their layers.

    errors, files, xla  <  advising  <  envs  <  agents  <  core  <  design  <  run  <  deploy  <  cli

Read from the source (imports inside functions included), so a lazy import cannot hide an
upward dependency.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
LAYERS = {
    "errors": 0, "files": 0, "xla": 0, "advising": 1, "envs": 2, "agents": 3, "core": 4, "design": 5, "run": 6,
    "deploy": 7, "cli": 8,
}  # fmt: skip


def layer_of(module: str) -> int | None:
    """The layer of a dotted aac_jax module name (None for the package root)."""
    parts = module.split(".")
    if parts[0] != "aac_jax" or len(parts) == 1:
        return None
    return LAYERS[parts[1]]


def modules():
    for path in sorted((ROOT / "aac_jax").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        yield ".".join(p for p in rel.parts if p != "__init__"), path
    for path in sorted((ROOT / "envs").glob("*.py")):
        yield "aac_jax.envs" + ("" if path.stem == "__init__" else "." + path.stem), path


def imported(path: pathlib.Path, module: str) -> set[str]:
    names = set()
    package = module if path.stem == "__init__" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")
                base = ".".join(up[: len(up) - node.level + 1] + ([base] if base else []))
            if base == "aac_jax":  # "from aac_jax import envs": the names are modules
                names.update(f"aac_jax.{a.name}" for a in node.names if a.name in LAYERS)
            else:
                names.add(base)
    return {n for n in names if n.startswith("aac_jax.")}


ALL = list(modules())


def test_every_module_is_in_a_layer():
    for module, _ in ALL:
        if module != "aac_jax":
            assert layer_of(module) is not None, module


@pytest.mark.parametrize("module,path", ALL, ids=[m for m, _ in ALL])
def test_imports_only_go_down(module, path):
    own = layer_of(module)
    if own is None:
        return  # the package root re-exports the core's public names
    up = sorted(n for n in imported(path, module) if layer_of(n) > own)
    assert not up, f"{module} (layer {own}) imports from a higher layer: {up}"


def test_the_checker_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from aac_jax.run import driver\n")
    assert "aac_jax.run" in imported(bad, "aac_jax.core.bad")
    assert layer_of("aac_jax.run.driver") > layer_of("aac_jax.core.bad")


def package_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "aac_jax" and len(parts) > 1 else None


def package_cycles(edges: dict) -> list:
    """Every cycle of the package graph ``{package: {packages it imports}}``, as a path."""
    cycles, state = [], {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                cycles.append(path[path.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    return cycles


def test_no_two_packages_import_each_other():
    edges = {}
    for module, path in ALL:
        own = package_of(module)
        for name in imported(path, module):
            other = package_of(name)
            if own and other and other != own:
                edges.setdefault(own, set()).add(other)
    assert not package_cycles(edges), package_cycles(edges)


def test_the_cycle_check_sees_a_cycle():
    assert package_cycles({"core": {"envs"}, "envs": {"core"}}) == [["core", "envs", "core"]]
    assert package_cycles({"core": {"envs", "advising"}, "envs": {"advising"}}) == []


LONGEST_FUNCTION = 80


def test_no_function_is_longer_than_the_limit():
    """Every function of the package (envs included) fits in LONGEST_FUNCTION lines: a longer
    one is several jobs in one closure."""
    long = []
    for module, path in ALL:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > LONGEST_FUNCTION:
                    long.append(f"{module}.{node.name}: {lines} lines")
    assert not long, long


def test_no_experiment_script_imports_another_or_the_tests():
    """experiments/*.py use the library: none imports a sibling script, and none reaches into tests/."""
    scripts = {p.stem for p in (ROOT / "experiments").glob("*.py")}
    found = []
    for path in sorted((ROOT / "experiments").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [(node.module or "").split(".")[0]]
            found += [f"{path.name}: {n}" for n in names if n in scripts | {"conftest", "helpers"}]
    assert not found, found
