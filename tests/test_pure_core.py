"""The pure core (world, baselines, networks, replay, learner) never imports rclpy."""

import subprocess
import sys

import pytest
from workspace import pure_core_modules

pytestmark = pytest.mark.slow

PROBE = """
import importlib, sys
importlib.import_module(sys.argv[1])
leaked = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))
sys.exit('imports rclpy: ' + ', '.join(leaked[:5]) if leaked else 0)
"""


def run_probe(module):
    """Import ``module`` in a fresh interpreter; return the completed process."""
    return subprocess.run([sys.executable, '-c', PROBE, module],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize('module', pure_core_modules())
def test_imports_without_rclpy(module):
    """Import each pure-core module alone in a fresh interpreter; rclpy must stay out."""
    result = run_probe(module)
    assert result.returncode == 0, f'{module}: {result.stderr.strip()}'


def test_probe_detects_rclpy():
    """The probe itself fails when a module pulls rclpy in (here: rclpy.node)."""
    result = run_probe('rclpy.node')
    assert result.returncode != 0
    assert 'imports rclpy' in result.stderr
