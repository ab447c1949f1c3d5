"""House rules checked on the source: short functions in the Python packages, one import style in pyref.

Parsed with ast, never imported, so a rule holds for every file whether or not a test loads it.
"""
import ast
from pathlib import Path


REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("model", "codegen", "pyref")
MAX_FUNCTION_LINES = 60
# The repository folders that install as hoverfuse.<name> (pyproject.toml's package-dir).
TOP_LEVEL = {"model", "codegen", "firmware_c", "pyref"}


def sources(*packages):
    return sorted(p for package in packages for p in (REPO / package).rglob("*.py"))


def functions(tree, prefix=""):
    """(qualified name, def node) for every function and method, nested ones included."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = prefix + node.name
            if not isinstance(node, ast.ClassDef):
                yield name, node
            yield from functions(node, name + ".")
        else:
            yield from functions(node, prefix)


def function_lengths():
    """{(path, qualified name): lines from the def to its last line} over PACKAGES."""
    lengths = {}
    for path in sources(*PACKAGES):
        for name, node in functions(ast.parse(path.read_text(), str(path))):
            lengths[path.relative_to(REPO).as_posix(), name] = node.end_lineno - node.lineno + 1
    return lengths


def test_no_function_is_over_60_lines():
    long = {key: n for key, n in function_lengths().items() if n > MAX_FUNCTION_LINES}
    assert long == {}


def test_the_length_count_spans_the_whole_def():
    tree = ast.parse("class A:\n    def f(self):\n        x = 1\n\n        return x\n")
    assert [(name, node.end_lineno - node.lineno + 1) for name, node in functions(tree)] == [("A.f", 4)]


def _module_exists(dotted):
    """hoverfuse.pyref.vision.camera -> pyref/vision/camera.py (or a package folder) exists."""
    parts = dotted.split(".")[1:]
    base = REPO.joinpath(*parts)
    return base.with_suffix(".py").exists() or (base / "__init__.py").exists()


def pyref_imports():
    for path in sources("pyref"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                yield path, node.lineno, node.level, node.module or ""
            elif isinstance(node, ast.Import):
                yield from ((path, node.lineno, 0, alias.name) for alias in node.names)


def test_pyref_imports_the_project_absolutely_and_by_existing_paths():
    bad = []
    for path, line, level, module in pyref_imports():
        where = f"{path.relative_to(REPO)}:{line}"
        top = module.split(".")[0]
        if level > 0:
            bad.append(f"{where}: relative import")
        elif top in TOP_LEVEL:
            bad.append(f"{where}: {module} without the hoverfuse. prefix")
        elif top == "hoverfuse" and not _module_exists(module):
            bad.append(f"{where}: {module} does not exist")
    assert bad == []
