"""scripts/setup.sh and scripts/env.sh do what a user on a fresh machine relies on."""

import importlib.util
import os
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig

import pytest
from workspace import REPO_ROOT


def bootstrap_module(name):
    """Import ``scripts/<name>.py``: a bootstrap script that runs before the build."""
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / 'scripts' / f'{name}.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FIX = bootstrap_module('fix_cmake_prefixes')
BUILD_INCLUDE, BUILD_PURELIB, fix_prefixes = FIX.BUILD_INCLUDE, FIX.BUILD_PURELIB, FIX.fix_prefixes

pytestmark = pytest.mark.slow

CLEAN_ENV = {'HOME': os.environ.get('HOME', '/root'), 'PATH': '/usr/local/bin:/usr/bin:/bin'}


def bash(script, env=None, cwd=REPO_ROOT):
    """Run a bash snippet in a clean environment; return the completed process."""
    return subprocess.run(['bash', '-c', script], env=env or CLEAN_ENV, cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_env_sh_gives_rclpy_and_uav_msgs_in_a_new_shell():
    """The issue's check: a shell with nothing set up imports rclpy and uav_msgs."""
    result = bash('source scripts/env.sh && python -c "import rclpy, uav_msgs.msg, os; '
                  'print(os.environ[\'ROS_AUTOMATIC_DISCOVERY_RANGE\'])"')
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['LOCALHOST']


def test_env_sh_keeps_the_users_discovery_range_and_survives_set_u():
    """A range the user chose wins over the default; `set -u` callers are not broken."""
    env = dict(CLEAN_ENV, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    result = bash('set -u; source scripts/env.sh && echo "$ROS_AUTOMATIC_DISCOVERY_RANGE"',
                  env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['SUBNET']


def test_env_sh_without_a_build_says_what_to_run(tmp_path):
    """Sourcing env.sh in a checkout that was never set up names the fix."""
    (tmp_path / 'scripts').mkdir()
    shutil.copy(REPO_ROOT / 'scripts' / 'env.sh', tmp_path / 'scripts')
    result = bash('source scripts/env.sh; echo "rc=$?"', cwd=tmp_path)
    assert 'rc=1' in result.stdout
    assert 'run scripts/setup.sh first' in result.stderr


def test_setup_sh_again_changes_nothing():
    """With nothing changed, a second run installs and builds nothing."""
    stamp = REPO_ROOT / 'ros_ws' / 'install' / '.uav_build.sha256'
    before = stamp.stat().st_mtime_ns
    result = bash('scripts/setup.sh')
    assert result.returncode == 0, result.stderr
    assert 'installing' not in result.stdout and 'building' not in result.stdout
    assert stamp.stat().st_mtime_ns == before


def test_setup_sh_names_a_missing_prerequisite(tmp_path):
    """Without cmake on PATH, setup stops before touching anything and says what to install."""
    tools = tmp_path / 'bin'
    tools.mkdir()
    for directory in ('/usr/local/bin', '/usr/bin', '/bin'):
        for tool in Path(directory).iterdir():
            if tool.name != 'cmake' and not (tools / tool.name).exists():
                (tools / tool.name).symlink_to(tool)
    (tools / 'python3.11').unlink(missing_ok=True)
    (tools / 'python3.11').symlink_to(Path(sys.base_prefix) / 'bin' / 'python3.11')
    result = bash('scripts/setup.sh', env={'HOME': CLEAN_ENV['HOME'], 'PATH': str(tools)})
    assert result.returncode == 1
    assert 'missing prerequisites' in result.stderr and 'cmake' in result.stderr


def test_setup_sh_rejects_an_unknown_argument():
    """A typo in an option is an error, not a silent full run."""
    result = bash('scripts/setup.sh --rebiuld')
    assert result.returncode == 1
    assert "unknown argument '--rebiuld'" in result.stderr


def test_fix_cmake_prefixes_rewrites_once(tmp_path):
    """Both build-machine prefixes become this interpreter's; a second run changes nothing."""
    cmake_file = tmp_path / 'share' / 'pkg' / 'cmake' / 'pkgExport.cmake'
    cmake_file.parent.mkdir(parents=True)
    cmake_file.write_text(f'INTERFACE_INCLUDE_DIRECTORIES "{BUILD_INCLUDE};'
                          f'{BUILD_PURELIB}/numpy/_core/include"\n')
    assert fix_prefixes(tmp_path) == [cmake_file]
    text = cmake_file.read_text()
    assert '/opt/python' not in text
    assert sysconfig.get_paths()['include'] in text
    assert sysconfig.get_paths()['purelib'] + '/numpy/_core/include' in text
    assert fix_prefixes(tmp_path) == []


@pytest.mark.parametrize('prefix', [BUILD_INCLUDE, BUILD_PURELIB])
def test_venv_cmake_files_have_no_build_machine_paths(prefix):
    """setup.sh ran the fix-up on the real venv."""
    hits = [p for p in Path(sys.prefix, 'share').rglob('*.cmake') if prefix in p.read_text()]
    assert hits == []
