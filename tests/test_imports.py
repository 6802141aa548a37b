"""No import circle between the workspace's modules (lazy ones included); the tools on top."""

import ast
from pathlib import Path
import re

from workspace import python_modules, PYTHON_PACKAGES, REPO_ROOT, TOOLS

TESTS = Path(__file__).resolve().parent


def module_imports(path, modules):
    """Return the workspace modules that the file at ``path`` imports, anywhere in it."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # ``from package import module`` imports that module; ``from module import x``
            # imports the module.
            names = [f'{node.module}.{alias.name}' for alias in node.names] + [node.module]
        else:
            continue
        for name in names:
            if name in modules:
                found.add(name)
    return found


def import_graph():
    """Return ``{module: modules it imports}`` over every module of ``ros_ws/src``."""
    paths = {name: path for package in PYTHON_PACKAGES
             for name, path in python_modules(package)}
    graph = {name: module_imports(path, paths) for name, path in paths.items()}
    for name, imported in graph.items():
        # A package's __init__ runs before any of its modules: it is not a dependency.
        imported.discard(name)
        imported -= {other for other in list(imported) if name.startswith(other + '.')}
    return graph


def find_circle(graph):
    """Return one import circle as a list ``[a, b, ..., a]``, or None if there is none."""
    state = {}  # 1 on the current path, 2 done

    def visit(name, path):
        state[name] = 1
        path.append(name)
        for other in sorted(graph.get(name, ())):
            if state.get(other) == 1:
                return path[path.index(other):] + [other]
            if other not in state:
                circle = visit(other, path)
                if circle:
                    return circle
        path.pop()
        state[name] = 2
        return None

    for name in sorted(graph):
        if name not in state:
            circle = visit(name, [])
            if circle:
                return circle
    return None


def test_no_import_circle():
    """Every import points one way: no module imports, through others, one importing it."""
    graph = import_graph()
    assert 'uav_relay_sim.world_kernel' in graph['uav_relay_sim.world_backend']  # lazy ones
    circle = find_circle(graph)
    assert circle is None, 'import circle: ' + ' -> '.join(circle)


def test_the_kernel_reads_constants_and_layout_only():
    """The compiled world step's modules import the constants and layout, never world.py."""
    graph = import_graph()
    kernel = {name for name in graph if name.startswith('uav_relay_sim.world_kernel')}
    assert len(kernel) >= 2
    outside = set().union(*(graph[name] for name in kernel)) - kernel
    assert outside == {'uav_common.world_layout', 'uav_relay_sim.world_constants'}


def test_nothing_imports_the_tools():
    """The tools import the other packages; no module of those imports a tool, lazily or not."""
    graph = import_graph()
    assert 'uav_tools.harness' in graph['uav_tools.bench.swarm.missions']
    assert 'uav_trainer.training' in graph['uav_tools.bench.learner']
    offenders = sorted(f'{name} imports {other}' for name, imported in graph.items()
                       if not name.startswith(TOOLS) for other in imported
                       if other.startswith(TOOLS))
    assert offenders == []


def test_tests_import_the_tools_as_packages():
    """No test puts scripts/ on sys.path: scripts/ holds the shell bootstrap, not the tools."""
    assert sorted(p.name for p in (REPO_ROOT / 'scripts').glob('*.py')) == [
        'fix_cmake_prefixes.py']
    hack = re.compile(r'sys\.path\.(?:insert|append)\(.*scripts')
    offenders = [f'{path.name}:{number}' for path in sorted(TESTS.glob('*.py'))
                 for number, line in enumerate(path.read_text().splitlines(), 1)
                 if hack.search(line)]
    assert offenders == []


def test_find_circle_finds_one():
    """The detector names a circle through several modules, and none in a tree."""
    assert find_circle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_circle({'a': {'b', 'c'}, 'b': {'c'}, 'c': set()}) is None


def test_no_test_module_imports_another():
    """Shared helpers live in helper modules (``helpers.py``...), not in test modules."""
    offenders = []
    for path in sorted(TESTS.glob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([alias.name for alias in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.module
                     else [])
            offenders += [f'{path.name} imports {name}' for name in names
                          if name.split('.')[0].startswith('test_')
                          or name.split('.')[0] == 'conftest']
    assert offenders == []
