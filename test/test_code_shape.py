"""Rooms of a readable size: no function over 80 lines outside the numba kernels, no
module over 500 lines (the tree as ruff formats it)."""

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TREES = ("abgs_ros", "scripts", "test", "launch")
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500


def sources():
    for tree in TREES:
        yield from sorted((REPO / tree).rglob("*.py"))


def is_kernel(node) -> bool:
    return any("njit" in ast.unparse(d) for d in node.decorator_list)


def test_no_long_functions():
    long = []
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not is_kernel(node):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({lines})")
    assert not long, "functions over 80 lines: " + ", ".join(long)


def test_no_long_modules():
    long = [
        f"{p.relative_to(REPO)} ({n})"
        for p in sources()
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    ]
    assert not long, "modules over 500 lines: " + ", ".join(long)


def test_the_check_sees_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    node = ast.parse(f"def f():\n{body}\n").body[0]
    assert node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES and not is_kernel(node)
