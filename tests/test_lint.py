"""ament's lint regime (STYLE.md item 6) over ros_ws, scripts and tests."""

import shutil
import subprocess

import pytest
from workspace import REPO_ROOT

pytestmark = pytest.mark.slow

LINTED = ['ros_ws/src', 'scripts', 'tests']
EXCLUDED = ['ros_ws/build', 'ros_ws/install', 'ros_ws/log']


@pytest.mark.parametrize('linter', ['ament_flake8', 'ament_pep257'])
def test_ament_lint(linter):
    """99 columns, single quotes, Google import order, PEP 257 docstrings, no errors."""
    executable = shutil.which(linter)
    assert executable, f'{linter} is not installed: run scripts/setup.sh'
    result = subprocess.run([executable, '--exclude', *EXCLUDED, '--', *LINTED],
                            cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    findings = [line for line in (result.stdout + result.stderr).splitlines()
                if line.strip() and not line.startswith(('checking ', '* '))]
    assert result.returncode == 0, '\n'.join(findings[-80:])


def test_flake8_plugins_are_active(tmp_path):
    """ament_flake8 without its plugins would let quotes and import order pass unseen."""
    bad = tmp_path / 'bad.py'
    bad.write_text('"""Bad module."""\nimport sys\nimport os\n\nprint("x", os, sys)\n')
    result = subprocess.run([shutil.which('ament_flake8'), str(bad)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert 'Q000' in result.stdout and 'I100' in result.stdout, result.stdout


@pytest.mark.parametrize('script', sorted(p.name for p in (REPO_ROOT / 'scripts').glob('*.sh')))
def test_shell_scripts_parse(script):
    """Every shell script at least parses (bash -n)."""
    result = subprocess.run(['bash', '-n', str(REPO_ROOT / 'scripts' / script)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
