"""Every cross-package import is declared in the importing package's package.xml and runs
downhill (issue 10).

A user who builds one package with its declared dependencies (``colcon build --packages-up-to
stability_monitor_node``, rosdep) must get everything it imports. So for every Python file of a
package under ``src/`` (its modules, launch files and ``setup.py``; ``test/`` separately) the
imported workspace packages are collected from the AST: ``import x`` / ``from x import y`` at any
depth (imports inside functions count: they run when the function does), string targets of
``importlib.import_module("x...")``, ``spin.launch("x.m:main")`` / ``spin.launch_cli(...)`` and
the ``console_scripts`` of setup.py. Each must be the package itself or declared in its
``package.xml``: ``<depend>`` / ``<exec_depend>`` for modules, also ``<test_depend>`` for tests.
The declared graph must have no cycle, so every dependency runs one way: downhill.

No ROS and no import of the packages: plain ``ast`` and ``xml``.
"""
from __future__ import annotations

import ast
import pathlib
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

RUN_TAGS = ("depend", "exec_depend")
TEST_TAGS = RUN_TAGS + ("test_depend",)
#: calls whose first (string) argument names a module to import: "pkg.module[:attr]"
IMPORTING_CALLS = {"import_module", "launch", "launch_cli", "__import__"}


def packages(root: pathlib.Path = ROOT) -> dict:
    """name -> (package directory, {tag: set of dependency names}) of every package under src/."""
    out = {}
    for xml_path in sorted((root / "src").glob("*/package.xml")):
        tree = ET.parse(xml_path).getroot()
        assert tree.get("format") == "3", f"{xml_path}: package.xml format 3 expected"
        deps = {}
        for el in tree:
            if isinstance(el.tag, str) and el.tag.endswith("depend"):
                deps.setdefault(el.tag, set()).add((el.text or "").strip())
        out[tree.findtext("name").strip()] = (xml_path.parent, deps)
    return out


def _top(dotted: str) -> str:
    return dotted.split(":", 1)[0].split(".", 1)[0].strip()


def imported_names(source: str, filename: str = "<source>") -> set:
    """Top-level names imported by ``source`` (absolute imports only; relative ones stay inside
    the package), including string targets of importing calls and console_scripts."""
    tree = ast.parse(source, filename)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(_top(a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module:
                names.add(_top(node.module))
        elif isinstance(node, ast.Call):
            func = node.func
            fname = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if fname in IMPORTING_CALLS and node.args and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str):
                names.add(_top(node.args[0].value))
        elif isinstance(node, ast.Dict):
            # setup(entry_points={'console_scripts': ['exe = pkg.module:func', ...]})
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == "console_scripts" \
                        and isinstance(value, (ast.List, ast.Tuple)):
                    for elt in value.elts:
                        if isinstance(elt, ast.Constant) and "=" in str(elt.value):
                            names.add(_top(str(elt.value).split("=", 1)[1]))
    return names


def python_files(pkg_dir: pathlib.Path):
    """(path, is_test) of every Python file of a package (its build output excluded)."""
    for path in sorted(pkg_dir.rglob("*.py")):
        rel = path.relative_to(pkg_dir).parts
        if any(part in ("build", "install", "log", "__pycache__") or part.endswith(".egg-info") for part in rel):
            continue
        yield path, rel[0] == "test"


def undeclared(root: pathlib.Path = ROOT) -> list:
    """``"<file>: imports <package>, not declared in <package.xml> (<tags>)"`` for every
    workspace import that the importing package does not declare."""
    pkgs = packages(root)
    problems = []
    for name, (pkg_dir, deps) in pkgs.items():
        for path, is_test in python_files(pkg_dir):
            tags = TEST_TAGS if is_test else RUN_TAGS
            declared = set().union(*(deps.get(t, set()) for t in tags))
            for other in sorted(imported_names(path.read_text(), str(path)) & set(pkgs)):
                if other != name and other not in declared:
                    problems.append(f"{path.relative_to(root)}: imports {other}, not declared in "
                                    f"src/{pkg_dir.name}/package.xml ({' / '.join(tags)})")
    return problems


def dependency_cycles(root: pathlib.Path = ROOT) -> list:
    """Cycles (lists of package names) of the declared dependencies between workspace packages."""
    pkgs = packages(root)
    graph = {n: sorted(set().union(*deps.values()) & set(pkgs)) if deps else [] for n, (_, deps) in pkgs.items()}
    cycles, state = [], {}

    def visit(n, path):
        state[n] = "open"
        for m in graph[n]:
            if state.get(m) == "open":
                cycles.append(path[path.index(m):] + [m])
            elif m not in state:
                visit(m, path + [m])
        state[n] = "done"

    for n in graph:
        if n not in state:
            visit(n, [n])
    return cycles


def downhill_order(root: pathlib.Path = ROOT) -> list:
    """The workspace packages, each after everything it depends on (the declared graph)."""
    pkgs = packages(root)
    graph = {n: set().union(*deps.values()) & set(pkgs) if deps else set() for n, (_, deps) in pkgs.items()}
    order = []
    while graph:
        ready = sorted(n for n, d in graph.items() if not d - set(order))
        assert ready, f"cycle among {sorted(graph)}"
        order += ready
        for n in ready:
            del graph[n]
    return order


def test_every_cross_package_import_is_declared_in_package_xml():
    problems = undeclared()
    assert not problems, "\n".join(problems)


def test_the_declared_dependencies_run_one_way():
    assert not dependency_cycles(), dependency_cycles()
    order = downhill_order()
    # the order issue 10 settled on; a new package goes where its dependencies put it
    assert order.index("gait_interfaces") < order.index("gait_sim_node") \
        < order.index("mocap_preprocessor_node") < order.index("gait_optimizer_node")
    assert order.index("gait_sim_node") < order.index("stability_monitor_node") < order.index("gait_optimizer_node")


@pytest.mark.parametrize("source, expected", [
    ("import gait_sim_node.spin", {"gait_sim_node"}),
    ("def f():\n    from mocap_preprocessor_node.pipeline import x", {"mocap_preprocessor_node"}),
    ("from . import gait", set()),
    ("import importlib\nimportlib.import_module('stability_monitor_node.regularity')",
     {"importlib", "stability_monitor_node"}),
    ("from gait_sim_node.spin import launch\ndef m():\n    return launch('gait_optimizer_node.graph:main')",
     {"gait_sim_node", "gait_optimizer_node"}),
    ("setup(entry_points={'console_scripts': ['x = gait_optimizer_node.entry_points:x']})",
     {"gait_optimizer_node"}),
])
def test_imports_are_found_where_they_hide(source, expected):
    assert imported_names(source) == expected


def test_an_undeclared_uphill_import_is_reported(tmp_path):
    # the state before issue 10: stability_monitor_node/calibrate.py imported the optimiser's
    # similarity and the preprocessor's reference, declaring neither
    for name, deps, files in [
        ("gait_sim_node", [], {"gait_sim_node/spin.py": "import os\n"}),
        ("mocap_preprocessor_node", ["gait_sim_node"], {"mocap_preprocessor_node/cli.py":
                                                        "def f():\n    from gait_sim_node.gait import cpg_gait\n"}),
        ("stability_monitor_node", ["gait_sim_node"], {"stability_monitor_node/calibrate.py":
                                                       "def f():\n    from gait_optimizer_node.similarity import b\n"
                                                       "    from mocap_preprocessor_node.pipeline import r\n"}),
        ("gait_optimizer_node", ["gait_sim_node", "mocap_preprocessor_node", "stability_monitor_node"], {}),
    ]:
        d = tmp_path / "src" / name
        d.mkdir(parents=True)
        (d / "package.xml").write_text(
            f'<?xml version="1.0"?>\n<package format="3"><name>{name}</name>'
            + "".join(f"<exec_depend>{x}</exec_depend>" for x in deps) + "</package>\n")
        for rel, text in files.items():
            (d / rel).parent.mkdir(parents=True, exist_ok=True)
            (d / rel).write_text(text)
    problems = undeclared(tmp_path)
    assert len(problems) == 2, problems
    assert all(p.startswith("src/stability_monitor_node/stability_monitor_node/calibrate.py: imports ")
               for p in problems)
    assert {p.split("imports ")[1].split(",")[0] for p in problems} == {"gait_optimizer_node", "mocap_preprocessor_node"}
    assert not dependency_cycles(tmp_path)


# ---- the module graph (issue 10: "the import graph of src/ has no cycle") ---------------------
def module_imports(root: pathlib.Path = ROOT) -> dict:
    """``{module: set of workspace modules it imports}`` for every module of every package's
    Python package under ``src/`` (tests excluded): absolute and relative imports at any depth,
    including ``from pkg import module``; type-checking-only imports count too (keep them out)."""
    mods = {}
    for path in sorted((root / "src").glob("*/*/*.py")):
        pkg = path.parent.name
        if path.parent.parent.name != pkg:
            continue            # test/ and launch/ folders, setup.py
        mods[pkg if path.stem == "__init__" else f"{pkg}.{path.stem}"] = path
    edges = {}
    for name, path in mods.items():
        pkg = name.split(".")[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                base = (pkg + (f".{node.module}" if node.module else "")) if node.level else node.module
                found.update([base] + [f"{base}.{a.name}" for a in node.names])
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
        edges[name] = {m for m in found if m in mods and m != name}
    return edges


def module_cycles(root: pathlib.Path = ROOT) -> list:
    """Import cycles (lists of module names, first = last) among the modules of ``src/``."""
    graph = module_imports(root)
    cycles, state = [], {}

    def visit(n, path):
        state[n] = "open"
        for m in sorted(graph[n]):
            if state.get(m) == "open":
                cycles.append(path[path.index(m):] + [m])
            elif m not in state:
                visit(m, path + [m])
        state[n] = "done"

    for n in sorted(graph):
        if n not in state:
            visit(n, [n])
    return cycles


def test_the_modules_import_each_other_without_a_cycle():
    assert not module_cycles(), module_cycles()


def test_a_module_cycle_hidden_in_functions_is_found(tmp_path):
    # the shape issue 10 found: graph -> optimizer_node -> run -> optimizer_node, inside functions
    pkg = tmp_path / "src" / "gait_optimizer_node" / "gait_optimizer_node"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "graph.py").write_text("def main():\n    from gait_optimizer_node.optimizer_node import Node\n")
    (pkg / "optimizer_node.py").write_text("from . import run\n")
    (pkg / "run.py").write_text("def go():\n    from gait_optimizer_node import optimizer_node\n")
    (pkg / "similarity.py").write_text("import numpy\n")
    assert module_cycles(tmp_path) == [["gait_optimizer_node.optimizer_node", "gait_optimizer_node.run",
                                        "gait_optimizer_node.optimizer_node"]]
