"""Every random input comes from a generator seeded inside the test that uses it: no generator at module
level (its state would depend on which tests ran before), and no global-state numpy or stdlib random calls."""
import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
GENERATORS = {"default_rng", "RandomState", "Random", "Generator", "SeedSequence"}


def _calls(node):
    return [n for n in ast.walk(node) if isinstance(n, ast.Call)]


def _name(call):
    f = call.func
    return f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")


def _dotted(node):
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
    return ".".join(reversed(parts))


def module_level_generators(tree):
    """Lines of module-level statements (outside any def or class) that create a random generator."""
    found = []
    for stmt in tree.body:
        if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        found += [c.lineno for c in _calls(stmt) if _name(c) in GENERATORS]
    return found


def global_state_calls(tree):
    """Lines calling numpy's or the stdlib's hidden global generator (np.random.normal, random.seed, ...)."""
    bad = []
    for c in _calls(tree):
        dotted = _dotted(c.func)
        head, _, fn = dotted.rpartition(".")
        if head in ("np.random", "numpy.random", "random") and fn not in GENERATORS:
            bad.append(c.lineno)
    return bad


@pytest.mark.parametrize("path", sorted(TESTS.rglob("*.py")), ids=lambda p: p.relative_to(TESTS).as_posix())
def test_no_shared_or_global_random_state(path):
    tree = ast.parse(path.read_text())
    assert module_level_generators(tree) == [], f"{path.name}: a module-level generator"
    assert global_state_calls(tree) == [], f"{path.name}: a global-state random call"


def test_the_checks_catch_the_old_patterns():
    old = ast.parse("import numpy as np\nRNG = np.random.default_rng(31)\n"
                    "def test_a():\n    np.random.seed(1)\n    x = np.random.normal(size=3)\n"
                    "    rng = np.random.default_rng(2)\n")
    assert module_level_generators(old) == [2]
    assert global_state_calls(old) == [4, 5]
