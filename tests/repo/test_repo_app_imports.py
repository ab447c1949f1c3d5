"""pyref/app imports one way: the import graph of its modules, built from their source with ast (never
imported), is compared with "no cycle", and its ends with the run flow's (cli -> run_command -> fusion
-> ... -> outputs).

An edge is every import of an app module, at module level or inside a function: ``import
hoverfuse.pyref.app.x``, ``from hoverfuse.pyref.app import x``, ``from hoverfuse.pyref.app.x import y``,
``from .x import y``, ``from . import x``, and a string that names an app module in full (cli.SUBCOMMANDS,
loaded with importlib). The cycle check is itself compared with known answers on constructed graphs, and
the edge parser on a constructed source, so the acyclic verdict cannot pass vacuously.
"""
import ast
from pathlib import Path

APP = Path(__file__).resolve().parents[2] / "pyref" / "app"
PACKAGE = "hoverfuse.pyref.app"


def app_sources() -> dict[str, str]:
    """{module name: source} of every module of pyref/app (the package's __init__ as "__init__")."""
    return {p.stem: p.read_text() for p in sorted(APP.glob("*.py"))}


def _named(dotted: str, modules) -> str | None:
    """The app module that a dotted name starts with (hoverfuse.pyref.app.x[.y] -> x), else None."""
    if not dotted.startswith(PACKAGE + "."):
        return None
    name = dotted[len(PACKAGE) + 1:].split(".")[0]
    return name if name in modules else None


def _from_targets(node: ast.ImportFrom, modules) -> set[str]:
    """The app modules a `from ... import ...` names, absolute or relative (level 1: this package)."""
    if node.level > 1:
        return set()  # above pyref/app
    if node.level == 1 and node.module:
        return {node.module.split(".")[0]} & set(modules)
    if node.level == 1 or node.module == PACKAGE:  # from . import x / from hoverfuse.pyref.app import x
        return {alias.name for alias in node.names} & set(modules)
    found = _named(node.module or "", modules)
    return {found} if found else set()


def imported_app_modules(source: str, modules) -> set[str]:
    """Every app module that source imports anywhere (ast.walk enters function bodies too)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {m for m in (_named(alias.name, modules) for alias in node.names) if m}
        elif isinstance(node, ast.ImportFrom):
            found |= _from_targets(node, modules)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            name = _named(node.value, modules)
            if name and node.value == f"{PACKAGE}.{name}":  # the whole string is a module's name
                found.add(name)
    return found


def import_graph(sources: dict[str, str]) -> dict[str, set[str]]:
    """{module: the other app modules it imports}."""
    return {name: imported_app_modules(text, sources) - {name} for name, text in sources.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle [a, b, ..., a] of the graph, or None when it has none (depth-first, three colours)."""
    state, path = {}, []

    def visit(node):
        state[node] = "open"
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        state[node] = "done"
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_pyref_app_imports_have_no_cycle():
    graph = import_graph(app_sources())
    assert find_cycle(graph) is None
    # the graph is the real one: module-level, in-function and registry (string) edges are all seen
    assert "run_command" in graph["cli"]  # cli.SUBCOMMANDS, by importlib
    assert "fusion" in graph["run_command"] and "estimators" in graph["fusion"]
    assert "c_steppers" in graph["track"]  # imported inside make_stepper


def test_the_run_flows_from_cli_to_outputs():
    """run_command is reached only from the CLI, and outputs (the end of the flow) imports no app module."""
    graph = import_graph(app_sources())
    assert {m for m, targets in graph.items() if "run_command" in targets} == {"cli"}
    assert graph["outputs"] == set()


def test_cycle_check_finds_constructed_cycles_and_passes_acyclic_graphs():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"a"}}) == ["a", "a"]
    assert find_cycle({"top": {"left", "right"}, "left": {"low"}, "right": {"low"}, "low": set()}) is None


def test_every_import_form_is_an_edge_and_a_constructed_cycle_fails():
    modules = {"x": "", "y": "", "z": "", "w": "", "v": "", "u": "", "t": "", "s": ""}
    source = (f"import {PACKAGE}.x\nfrom {PACKAGE} import y\nfrom {PACKAGE}.z import thing\n"
              "from .w import thing\nfrom . import v\nfrom ..reference import ekf\n"
              f"def f():\n    from {PACKAGE} import u\n\nREGISTRY = {{'u': '{PACKAGE}.t', 'doc': 'see {PACKAGE}.s.f'}}\n")
    assert imported_app_modules(source, modules) == {"x", "y", "z", "w", "v", "u", "t"}  # not s: prose
    cyclic = {"a": f"def main():\n    from {PACKAGE}.b import run\n", "b": f"import {PACKAGE}.a\n"}
    assert find_cycle(import_graph(cyclic)) == ["a", "b", "a"]
