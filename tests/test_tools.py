"""The tools' package: its executables, every subcommand's help, the shared harness, its size."""

import ast
import importlib
import json
import shutil
import subprocess
import sys

import pytest
from uav_tools import harness, uav_bench, uav_results
from uav_tools.subcommands import dispatch
from workspace import python_modules, REPO_ROOT, TOOLS

GROUPS = {'uav_bench': uav_bench, 'uav_results': uav_results}
SUBCOMMANDS = [(prog, name) for prog, module in GROUPS.items() for name in module.COMMANDS]


@pytest.mark.parametrize('prog', [*GROUPS, 'uav_soak', 'uav_train_scenario'])
def test_every_executable_is_installed_and_helps(prog):
    """As a user runs it: on PATH (scripts/env.sh), ``--help`` exits 0 and lists the commands."""
    executable = shutil.which(prog)
    assert executable, f'{prog} is not on PATH: run scripts/setup.sh, source scripts/env.sh'
    result = subprocess.run([executable, '--help'], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f'usage: {prog}')
    for name in getattr(GROUPS.get(prog), 'COMMANDS', ()):
        assert f'\n  {name} ' in result.stdout, name


@pytest.mark.parametrize('prog, name', SUBCOMMANDS, ids=' '.join)
def test_every_subcommand_has_its_own_help(prog, name, monkeypatch, capsys):
    """``PROG NAME --help`` is the tool's own argparse help, under the name ``PROG NAME``."""
    monkeypatch.setattr(sys, 'argv', list(sys.argv))
    with pytest.raises(SystemExit) as stop:
        GROUPS[prog].main([name, '--help'])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith(f'usage: {prog} {name} ')


def test_an_unknown_subcommand_is_named(capsys):
    """A misspelt command exits 2 naming it and the known ones; none lists the commands."""
    commands = {'one': ('json', 'a first tool'), 'two': ('json', 'a second tool')}
    with pytest.raises(SystemExit) as stop:
        dispatch('uav_x', 'tools', commands, ['tree'])
    assert stop.value.code == 2
    assert "unknown command 'tree' (known: one, two)" in capsys.readouterr().err
    assert dispatch('uav_x', 'tools', commands, []) == 2
    assert 'one  a first tool' in capsys.readouterr().out


def test_a_benchmark_runs_through_its_executable(tmp_path):
    """The smallest ``uav_bench torchrl``: one B, a few steps; its JSON written."""
    out = tmp_path / 'torchrl.json'
    result = subprocess.run([sys.executable, '-m', 'uav_tools.uav_bench', 'torchrl', '--sizes',
                             '2', '--steps', '5', '--rounds', '2', '--json', str(out)],
                            capture_output=True, text=True, timeout=300, cwd=REPO_ROOT)
    assert result.returncode == 0, result.stderr
    sizes = json.loads(out.read_text())['sizes']
    assert [s['num_worlds'] for s in sizes] == [2] and len(sizes[0]['ratios']) == 2


def test_alternation_flips_and_rotates():
    """ABBA: every other pair reversed; a rotation puts each side first in turn."""
    assert [harness.ab_order(pair, 'ab') for pair in range(3)] == [
        ['a', 'b'], ['b', 'a'], ['a', 'b']]
    assert [harness.rotated(pair, 'abc') for pair in range(4)] == [
        ['a', 'b', 'c'], ['b', 'c', 'a'], ['c', 'a', 'b'], ['a', 'b', 'c']]


def test_json_and_logged_runs(tmp_path):
    """write_json makes the folders; a failed run names its command and its log's tail."""
    harness.write_json(tmp_path / 'a' / 'b.json', {'x': 1})
    assert (tmp_path / 'a' / 'b.json').read_text() == '{\n  "x": 1\n}\n'
    harness.write_json(None, {'x': 1})  # no --json: nothing written
    _, seconds = harness.run_logged(['true'], tmp_path / 'ok.log')
    assert seconds >= 0
    with pytest.raises(harness.BenchError, match=r'(?s)failed \(3\).*last words'):
        harness.run_logged(['bash', '-c', 'echo last words; exit 3'], tmp_path / 'bad.log')


def test_the_repository_is_this_checkout():
    """``REPO`` is the checkout the tools' defaults (models/, docs/) are read from."""
    assert harness.REPO == REPO_ROOT
    assert importlib.import_module('uav_tools.bench.swarm.missions').SIZES[0] == 1


def function_lengths(path):
    """Yield ``(name, lines)`` of every function of a file, docstring and decorators included."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            start = min([node.lineno] + [d.lineno for d in node.decorator_list])
            yield node.name, node.end_lineno - start + 1


def test_modules_and_functions_stay_short():
    """No module of the tools over 600 lines, no function over 60."""
    long = []
    for name, path in python_modules(TOOLS):
        lines = len(path.read_text().splitlines())
        if lines > 600:
            long.append(f'{name}: {lines} lines')
        long += [f'{name}.{function}: {length} lines'
                 for function, length in function_lengths(path) if length > 60]
    assert long == []
