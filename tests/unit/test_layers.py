"""The layers of ``swarm``: an import only points down (docs/architecture.md).

command → cli → runner → nodes → logs → bus, config → model; env (the RL environment) →
config, model. The model is pure: the standard library and numpy, nothing of ours above
it, no pydantic, zenoh or file formats. Every import statement counts, those inside
functions too. Within a layer, no two modules import each other, however far round (no
import cycle).
"""

from __future__ import annotations

import ast
import graphlib
import subprocess
import sys
from pathlib import Path

import pytest

SWARM = Path(__file__).resolve().parents[2] / "swarm"

#: layer -> the layers of ours it may import (itself included)
ALLOWED = {
    "model": {"model"},
    "files": {"files"},
    "process": {"process"},
    "pacing": {"pacing"},
    "config": {"config", "model"},
    "bus": {"bus", "model"},
    "logs": {"logs", "bus", "config", "model", "files", "process", ""},
    "nodes": {"nodes", "logs", "bus", "config", "model", "files", "process", "pacing"},
    "runner": {"runner", "nodes", "logs", "bus", "config", "model", "files", "process", "pacing"},
    "cli": {"cli", "runner", "nodes", "logs", "bus", "config", "model", "files", "process",
            "pacing", ""},
    "command": {"command", "cli", "runner"},  # the console script, above the command line
    # the Python API, beside the command line: it runs what swarm up runs
    "api": {"api", "runner", "nodes", "logs", "bus", "config", "model", "files", "process",
            "pacing"},
    # the RL environment (an optional extra): the lockstep and the laws, a config read
    "env": {"env", "config", "model"},
}
#: third-party packages the model may use
MODEL_THIRD_PARTY = {"numpy"}


def layer_of(module: str) -> str:
    """``swarm.model.apf`` -> ``model``; ``swarm`` (its ``__init__``) -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imports_of(path: Path) -> set[str]:
    """Every module ``path`` imports, absolute names."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def modules() -> list[tuple[str, Path]]:
    return [(".".join(("swarm", *p.relative_to(SWARM).with_suffix("").parts)), p)
            for p in sorted(SWARM.rglob("*.py"))]


def test_every_module_is_in_a_layer():
    layers = {layer_of(m) for m, _ in modules() if not m.endswith("__init__")}
    assert layers <= set(ALLOWED), layers - set(ALLOWED)


@pytest.mark.parametrize(("module", "path"), modules(), ids=[m for m, _ in modules()])
def test_imports_only_point_down(module, path):
    layer = layer_of(module)
    if layer == "" or module == "swarm.__init__":
        return
    ours = {m for m in imports_of(path) if m == "swarm" or m.startswith("swarm.")}
    wrong = sorted(m for m in ours if layer_of(m) not in ALLOWED[layer])
    assert not wrong, f"{module} ({layer}) imports {wrong}"


def test_the_model_uses_the_standard_library_and_numpy_only():
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    for module, path in modules():
        if layer_of(module) != "model":
            continue
        foreign = {m.split(".")[0] for m in imports_of(path)} - stdlib - {"swarm"}
        assert foreign <= MODEL_THIRD_PARTY, f"{module} imports {sorted(foreign)}"


@pytest.mark.integration
def test_importing_the_model_loads_no_config_bus_or_pydantic():
    code = ("import sys, swarm.model.lockstep, swarm.model.controllers, swarm.model.runtime\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('pydantic', 'zenoh', "
            "'msgpack', 'mcap', 'rich') or m in ('swarm.config', 'swarm.bus')]\n"
            "print(','.join(sorted(bad)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == ""


def test_the_checker_sees_a_wrong_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from swarm.config import Config\n")
    assert "swarm.config" in imports_of(bad)
    assert layer_of("swarm.config") not in ALLOWED["model"]


@pytest.mark.integration
def test_the_cli_imports_no_numpy_before_a_node_blocks_its_signals():
    """numpy starts a thread when imported; a thread started before a node blocks
    SIGINT/SIGTERM takes them, and `swarm view`/`swarm join` (nodes in the CLI process)
    then died of KeyboardInterrupt instead of stopping cleanly (seen: exit 130)."""
    code = ("import sys; from swarm.cli import build_parser; build_parser(); "
            "print('numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=SWARM.parent, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.integration
def test_a_commands_line_imports_no_other_commands_module():
    """``swarm up …`` is parsed without the other commands' modules (``parser_for``):
    importing all of them, the sweep's engine and the log tools among them, had cost
    ≈ 90 ms before a run could start."""
    code = ("import sys; from swarm.cli import parser_for; "
            "parser_for(['up', 'x.toml']).parse_args(['up', 'x.toml']); "
            "print(sorted(m for m in sys.modules if m.startswith('swarm.cli.')), "
            "'swarm.runner.sweep.engine' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=SWARM.parent, check=True)
    assert out.stdout.strip() == "['swarm.cli.up'] False"


@pytest.mark.integration
def test_only_making_identities_imports_cryptography():
    """``cryptography`` (≈ 60 ms of imports) is for ``--secure`` and ``swarm secrets``:
    the command line, a distributed run's launcher and what the nodes' forkserver
    preloads do without it."""
    code = ("import importlib, sys; from swarm.cli import build_parser; build_parser(); "
            "import swarm.runner.distributed; from swarm.runner.nodeserver import PRELOAD; "
            "[importlib.import_module(m) for m in PRELOAD if not m.endswith('_guard')]; "
            "print('cryptography' in sys.modules); "
            "import swarm.bus.identities; print('cryptography' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=SWARM.parent, check=True)
    assert out.stdout.split() == ["False", "True"]


def module_paths(root: Path) -> dict[str, Path]:
    """Every module under the package folder ``root`` by its name (a package by its own
    name, not ``…__init__``)."""
    out: dict[str, Path] = {}
    for path in sorted(root.rglob("*.py")):
        parts = (root.name, *path.relative_to(root).with_suffix("").parts)
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def imported_modules(module: str, path: Path, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``module`` imports: every import statement, those
    inside functions too; ``from a import b`` counts as ``a.b`` where that is a module,
    else as ``a``; ``from .x import y`` is resolved. (``importlib.import_module`` of a
    computed name is not seen: the command line's dispatch to its subcommands.)"""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*up, *([base] if base else [])])
            names |= {f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                      for a in node.names}
    found = set()
    for name in names:
        while name and name not in known:  # a name inside a module: the module
            name = name.rpartition(".")[0]
        if name and name != module:
            found.add(name)
    return found


def import_graph(root: Path) -> dict[str, set[str]]:
    """module -> the modules of the package at ``root`` it imports."""
    paths = module_paths(root)
    return {m: imported_modules(m, p, set(paths)) for m, p in paths.items()}


def import_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (its first module again at its end), or None."""
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as exc:
        return list(exc.args[1])
    return None


def test_no_module_of_swarm_imports_itself_round_a_cycle():
    graph = import_graph(SWARM)
    # The package's facade: ``swarm.run`` & co. are imported from swarm.api by the
    # package's __getattr__, when a user first asks for one (every module that reads
    # ``swarm.__version__`` is loaded by then): no module's import goes round it.
    assert graph["swarm"] == {"swarm.api"}
    graph["swarm"] = set()
    cycle = import_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_checker_sees_a_cycle_through_a_lazy_import(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.sub import b\n")
    (pkg / "sub" / "b.py").write_text("from . import c\n")
    (pkg / "sub" / "c.py").write_text("def f():\n    from pkg.a import f\n")
    graph = import_graph(pkg)
    assert graph["pkg.a"] == {"pkg.sub.b"} and graph["pkg.sub.b"] == {"pkg.sub.c"}
    cycle = import_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1]
    assert set(cycle) == {"pkg.a", "pkg.sub.b", "pkg.sub.c"}
    (pkg / "sub" / "c.py").write_text("def f():\n    from pkg import sub\n")
    assert import_cycle(import_graph(pkg)) is None


@pytest.mark.integration
def test_the_python_api_loads_no_bus_until_a_run_is_distributed():
    """swarm.run in process needs neither zenoh nor the node code; a distributed run is
    a child process (swarm.runner.upchild, which asks a stuck run for its stacks
    without importing the supervisor's modules)."""
    code = ("import sys, swarm.api, swarm.runner.upchild, swarm.runner.stacks\n"
            "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] == 'zenoh'\n"
            "                      or m.startswith('swarm.nodes'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=SWARM.parent, check=True)
    assert out.stdout.strip() == ""
