"""Where the workspace's packages and modules are, for tests that check all of them."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
SRC = REPO_ROOT / 'ros_ws' / 'src'
PYTHON_PACKAGES = ('uav_common', 'uav_relay_sim', 'uav_agent', 'uav_trainer', 'uav_recorder',
                   'uav_bringup', 'uav_tools')
TOOLS = 'uav_tools'
"""The tools' package: it imports the others, none imports it, and it is no pure core."""


def python_modules(package):
    """Yield ``(dotted_name, path)`` of every module of an ament_python package."""
    root = SRC / package
    for path in sorted((root / package).rglob('*.py')):
        parts = path.relative_to(root).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        yield '.'.join(parts), path


def pure_core_modules():
    """Return the dotted names of all modules that must not import rclpy (not ``*_node``)."""
    return [name for package in PYTHON_PACKAGES if package != TOOLS
            for name, path in python_modules(package) if not path.stem.endswith('_node')]
