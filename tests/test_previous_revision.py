"""``uav_tools.previous_revision``: a file as it was at a git revision, imported."""

import pytest
from uav_tools import previous_revision


def test_a_file_at_a_revision_imports_as_a_module_of_its_own(tmp_path):
    module = previous_revision.load_previous(
        'bench_test', 'ros_ws/src/uav_common/uav_common/cdr.py', 'HEAD', tmp_path)
    assert module.__name__ == 'previous_cdr' and (tmp_path / 'previous_cdr.py').is_file()
    from uav_common import cdr
    assert module is not cdr and module.pad.__doc__ == cdr.pad.__doc__


def test_a_revision_without_the_file_is_named():
    with pytest.raises(SystemExit, match="bench_test: no scripts/none.py at 'HEAD'"):
        previous_revision.load_previous('bench_test', 'scripts/none.py', 'HEAD', '/tmp')
