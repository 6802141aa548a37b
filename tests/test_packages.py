"""The colcon packages are well formed: format 3, true dependencies, documented messages."""

import ast
import configparser
import re
import sys

from catkin_pkg.package import parse_package
import pytest
from workspace import python_modules, PYTHON_PACKAGES, SRC

# rosdep key of every third-party module our Python packages may import. An import missing
# here fails test_dependencies_are_true: add the module and its key when you add the import.
ROSDEP_KEYS = {
    'ament_index_python': 'ament_index_python',
    'builtin_interfaces': 'builtin_interfaces',
    'domain_coordinator': 'domain_coordinator',
    'geometry_msgs': 'geometry_msgs',
    'visualization_msgs': 'visualization_msgs',
    'benchmarl': 'python3-benchmarl-pip',
    'gymnasium': 'python3-gymnasium-pip',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'numba': 'python3-numba',
    'numpy': 'python3-numpy',
    'pettingzoo': 'python3-pettingzoo-pip',
    'PIL': 'python3-pil',
    'rclpy': 'rclpy',
    'rosbags': 'python3-rosbags-pip',
    'rosgraph_msgs': 'rosgraph_msgs',
    'std_msgs': 'std_msgs',
    'tensordict': 'python3-tensordict-pip',
    'torch': 'python3-torch',
    'torchrl': 'python3-torchrl-pip',
    'tqdm': 'python3-tqdm',
    'uav_agent': 'uav_agent',
    'uav_bringup': 'uav_bringup',
    'uav_common': 'uav_common',
    'uav_msgs': 'uav_msgs',
    'uav_recorder': 'uav_recorder',
    'uav_relay_sim': 'uav_relay_sim',
    'uav_tools': 'uav_tools',
    'uav_trainer': 'uav_trainer',
    'yaml': 'python3-yaml',
}
# Imported only by setup.py, which runs at build time.
BUILD_ONLY = {'setuptools', 'glob'}
# Needed at run time without a top-level import of their own.
RUNTIME_EXTRAS = {
    'uav_trainer': {'python3-tensorboard'},  # torch.utils.tensorboard needs the package
    'uav_bringup': {'uav_recorder'},  # the launcher starts recorder_node by module name
}


def imported_top_level(path):
    """Return the top-level module names a Python file imports (absolute imports only)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


ALL_PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))


def test_workspace_has_its_packages():
    """DESIGN.md's four packages, the shared plumbing, the recorder, the bring-up, the tools."""
    assert ALL_PACKAGES == sorted(('uav_msgs',) + PYTHON_PACKAGES)


@pytest.mark.parametrize('package', ALL_PACKAGES)
def test_package_xml_is_format_3(package):
    """Parsed by catkin_pkg (as colcon does), format 3, build type as the design says."""
    manifest = parse_package(str(SRC / package / 'package.xml'))
    manifest.validate()
    assert manifest.package_format == 3
    assert manifest.name == package
    want = 'ament_cmake' if package == 'uav_msgs' else 'ament_python'
    assert manifest.get_build_type() == want


def test_uav_msgs_is_an_interface_package():
    """The group membership makes rosidl generate type support for every language."""
    manifest = parse_package(str(SRC / 'uav_msgs' / 'package.xml'))
    assert [g.name for g in manifest.member_of_groups] == ['rosidl_interface_packages']
    assert 'rosidl_default_generators' in {d.name for d in manifest.buildtool_depends}
    assert 'rosidl_default_runtime' in {d.name for d in manifest.exec_depends}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_dependencies_are_true(package):
    """Every import is declared in package.xml, and every declared dependency is imported."""
    manifest = parse_package(str(SRC / package / 'package.xml'))
    declared = {d.name for d in manifest.exec_depends}
    imported = set()
    for _, path in python_modules(package):
        imported |= imported_top_level(path)
    imported -= set(sys.stdlib_module_names) | {package}
    unknown = imported - set(ROSDEP_KEYS)
    assert not unknown, f'{package} imports {sorted(unknown)}: add them to ROSDEP_KEYS'
    needed = {ROSDEP_KEYS[name] for name in imported} | RUNTIME_EXTRAS.get(package, set())
    assert needed - declared == set(), f'{package}/package.xml misses <exec_depend>s'
    assert declared - needed == set(), f'{package}/package.xml declares unused <exec_depend>s'
    setup_imports = imported_top_level(SRC / package / 'setup.py')
    assert setup_imports <= BUILD_ONLY | set(sys.stdlib_module_names)


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_console_scripts_name_their_modules(package):
    """STYLE.md item 2: executable name = module stem, and the module has main()."""
    setup_cfg = configparser.ConfigParser()
    setup_cfg.read(SRC / package / 'setup.cfg')
    assert setup_cfg['metadata']['name'] == package
    scripts = setup_cfg.get('options.entry_points', 'console_scripts', fallback='').split('\n')
    modules = dict(python_modules(package))
    for spec in filter(None, (line.strip() for line in scripts)):
        executable, target = (part.strip() for part in spec.split('='))
        module, function = target.split(':')
        assert function == 'main', spec
        assert module.split('.')[-1] == executable, spec
        assert module in modules, f'{spec}: no module {module}'
        assert 'def main(' in modules[module].read_text(), f'{spec}: no main()'
    assert setup_cfg['install']['install_scripts'] == f'$base/lib/{package}'


FIELD = re.compile(r'^[A-Za-z_][\w/]*(\[\d*\])?\s+\w+(\s*=.*)?$')


@pytest.mark.parametrize('msg_file', sorted((SRC / 'uav_msgs' / 'msg').glob('*.msg')),
                         ids=lambda p: p.stem)
def test_every_message_field_is_commented(msg_file):
    """Each field, or each group of adjacent fields, sits under a comment saying what it is."""
    lines = msg_file.read_text().splitlines()
    assert lines and lines[0].startswith('#'), 'a .msg file starts with what it is for'
    previous = ''
    for number, line in enumerate(lines, 1):
        stripped = line.strip()
        if stripped and not stripped.startswith('#'):
            assert FIELD.match(stripped), f'{msg_file.name}:{number}: not a field: {line}'
            assert previous.startswith('#') or FIELD.match(previous), (
                f'{msg_file.name}:{number}: field without a comment above it: {line}')
        previous = stripped
