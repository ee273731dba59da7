"""The package's layers: every import of aac_jax goes down, never up or sideways into a higher
layer, no two packages import each other, and no module is on an import cycle, whatever their layers.

    errors, files, fields, plugins, adapters, xla  <  advising  <  envs  <  agents  <  core  <  design, reports
        <  run  <  the products: outside, deploy, bench  <  cli  <  the package root

The method (advising, envs, agents, core) and the training commands (run) import none of the
products around them (outside policies, MAVLink deployment, benchmarking), and with the products
made unimportable, train, sweep and eval still run.

The root (``aac_jax/__init__.py``) is the top: it re-exports names from below on first use, and
no module of the package imports from it.  Read from the source (imports inside functions
included), so a lazy import cannot hide an upward dependency.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
LAYERS = {
    "errors": 0, "files": 0, "fields": 0, "plugins": 0, "adapters": 0, "xla": 0, "advising": 1, "envs": 2,
    "agents": 3, "core": 4, "design": 5, "reports": 5, "run": 6, "outside": 7, "deploy": 7, "bench": 7, "cli": 8,
}  # fmt: skip
PRODUCTS = ("outside", "deploy", "bench")
"""The packages around the method, each a product of its own that nothing below the CLI imports."""
ROOT_LAYER = 9
"""The package root, above everything it re-exports."""


def layer_of(module: str) -> int:
    """The layer of a dotted aac_jax module name (the root's for ``aac_jax`` itself)."""
    parts = module.split(".")
    if parts[0] != "aac_jax":
        raise ValueError(module)
    return ROOT_LAYER if len(parts) == 1 else LAYERS[parts[1]]


def modules():
    for path in sorted((ROOT / "aac_jax").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        yield ".".join(p for p in rel.parts if p != "__init__"), path
    for path in sorted((ROOT / "envs").glob("*.py")):
        yield "aac_jax.envs" + ("" if path.stem == "__init__" else "." + path.stem), path


ALL = list(modules())
MODULES = {m for m, _ in ALL}


def imported(path: pathlib.Path, module: str) -> set[str]:
    """The aac_jax modules ``path`` (module ``module``) imports: ``from P import N`` counts as the
    module ``P.N`` where that is one, else as ``P`` (the package root for ``from aac_jax import Name``)."""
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
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                names.add(sub if sub in MODULES else base)
    return {n for n in names if n == "aac_jax" or n.startswith("aac_jax.")}


def test_every_module_is_in_a_layer():
    for module, _ in ALL:
        if module != "aac_jax":
            assert layer_of(module) is not None, module


@pytest.mark.parametrize("module,path", ALL, ids=[m for m, _ in ALL])
def test_imports_only_go_down(module, path):
    own = layer_of(module)
    up = sorted(n for n in imported(path, module) if layer_of(n) > own)
    assert not up, f"{module} (layer {own}) imports from a higher layer: {up}"


def test_the_root_imports_nothing_at_import_and_nothing_imports_it():
    """The root's re-exports are names (module, attribute) it imports on first use, each of a module
    that exists; ``import aac_jax.advising.pid`` therefore loads no core, agent or env."""
    import subprocess
    import sys

    import aac_jax

    assert imported(ROOT / "aac_jax" / "__init__.py", "aac_jax") == set()
    assert all(module in MODULES for module, _ in aac_jax._EXPORTS.values())
    probe = "import sys, aac_jax.advising.pid; print(sorted(m for m in sys.modules if m.startswith('aac_jax.')))"
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert loaded.returncode == 0, loaded.stderr[-2000:]
    assert all(m.split(".")[1] in ("advising", "errors") for m in eval(loaded.stdout)), loaded.stdout


def test_the_checker_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from aac_jax.run import driver\n    from aac_jax import TrainConfig\n")
    assert {"aac_jax.run.driver", "aac_jax"} <= imported(bad, "aac_jax.core.bad")
    assert layer_of("aac_jax.run.driver") > layer_of("aac_jax.core.bad")
    assert layer_of("aac_jax") > layer_of("aac_jax.cli")  # the root above all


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


def test_no_module_is_on_an_import_cycle():
    """Module by module (a package's ``__init__`` counting as a module), not only package by package:
    ``advising.kind`` and ``advising.pid`` once imported each other."""
    edges = {module: imported(path, module) - {module} for module, path in ALL}
    assert not package_cycles(edges), package_cycles(edges)


LONGEST_FUNCTION = 80
LONGEST_MODULE = 500


def test_no_module_is_longer_than_the_limit():
    """Every module of the package (envs included) is at most LONGEST_MODULE lines: one job each."""
    over = {}
    for _, path in ALL:
        lines = len(path.read_text().splitlines())
        if lines > LONGEST_MODULE:
            over[path.relative_to(ROOT).as_posix()] = lines
    assert not over, f"over {LONGEST_MODULE} lines: {over}"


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


def test_the_method_and_the_training_commands_import_no_product():
    found = [
        f"{module}: {name}"
        for module, path in ALL
        if package_of(module) not in (*PRODUCTS, "cli", None)
        for name in imported(path, module)
        if package_of(name) in PRODUCTS
    ]
    assert not found, found


def test_train_sweep_and_eval_run_with_the_products_unimportable(tmp_path):
    """Each product's package blocked from import: the training commands run end to end, and a
    product's command says in one line what it needs."""
    import subprocess
    import sys

    from helpers import TINY_CLI

    spec = tmp_path / "tiny.toml"
    spec.write_text(
        'name = "tiny"\nenvs = ["mass_spring_damper"]\nseeds = [1]\nher = ["future"]\n[train]\n'
        "total_steps = 400\neval_interval = 200\neval_horizon = 60\nsteady_state_window = 20\n"
        "learning_starts = 100\nbuffer_size = 3000\nhidden_sizes = [16, 16]\nbatch_size = 16\n"
    )
    blocked = tuple(f"aac_jax.{p}" for p in PRODUCTS)
    program = f"""
import sys
for name in {blocked!r}:
    sys.modules[name] = None  # as if the product's package could not be imported
from aac_jax import cli
run, sweep = {str(tmp_path / "run")!r}, {str(tmp_path / "sweep")!r}
assert cli.main(["train", *{TINY_CLI!r}, "--seeds", "1", "--out", run]) == 0
assert cli.main(["eval", "--run", run, "--eval-adviser", "1.3,0.1,0.1"]) == 0
assert cli.main(["sweep", {str(spec)!r}, "--out", sweep, "--no-progress"]) == 0
assert cli.main(["fly", "--help"]) == 2
"""
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    assert "fly needs aac_jax.deploy.commands, which cannot be imported here" in done.stderr
    assert "Traceback" not in done.stderr
    assert (tmp_path / "sweep" / "RESULTS.md").is_file() and (tmp_path / "run" / "metrics.json").is_file()


def test_every_package_folder_is_shipped():
    """Each folder of aac_jax with an __init__.py is in pyproject.toml's package list, so the wheel
    holds it (the list is explicit, for envs/ shipped as aac_jax.envs)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "aac_jax").rglob("__init__.py")} | {
        "aac_jax.envs"
    }
    assert folders == listed, (folders - listed, listed - folders)
