"""Every module of ros_ws/src stays readable: at most 600 lines, no function over 60."""

import ast

from workspace import python_modules, PYTHON_PACKAGES, SRC

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 60
"""A function's lines from its ``def`` to its last line, docstring included."""


def modules():
    """Yield ``(dotted name, path)`` of every Python module of the workspace's packages."""
    for package in PYTHON_PACKAGES:
        yield from python_modules(package)


def test_no_module_is_over_the_line_limit():
    """No module of ros_ws/src is longer than MAX_MODULE_LINES lines."""
    long = {str(path.relative_to(SRC)): lines for _, path in modules()
            if (lines := len(path.read_text().splitlines())) > MAX_MODULE_LINES}
    assert long == {}


def test_no_function_is_over_the_line_limit():
    """No function or method of ros_ws/src is longer than MAX_FUNCTION_LINES lines."""
    long = []
    for _, path in modules():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f'{path.relative_to(SRC)}:{node.lineno} {node.name} ({lines})')
    assert long == []


def test_the_limits_catch_a_long_function(tmp_path):
    """The function check counts from ``def`` to the last line, docstring included."""
    body = '\n'.join(f'    x{i} = {i}' for i in range(MAX_FUNCTION_LINES - 1))
    tree = ast.parse(f'def f():\n    """Doc."""\n{body}\n')
    function = tree.body[0]
    assert function.end_lineno - function.lineno + 1 == MAX_FUNCTION_LINES + 1
