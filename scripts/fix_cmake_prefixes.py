#!/usr/bin/env python3
"""
Point the ROS wheels' exported CMake files at this interpreter's paths.

The ``ros-*`` wheels on PyPI are built in a manylinux container, and their exported CMake
targets name that machine's Python include and site-packages folders
(``/opt/python/cp311-cp311/...``), which CMake rejects as non-existent include paths.
This rewrites those two prefixes, in every ``*.cmake`` file under ``PREFIX/share``, to the
running interpreter's ``sysconfig`` ``include`` and ``purelib`` paths. Run it with the
venv's own python after every install; a second run finds nothing left to change.
"""

import argparse
from pathlib import Path
import sys
import sysconfig

BUILD_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
BUILD_PURELIB = '/opt/python/cp311-cp311/lib/python3.11/site-packages'


def fix_prefixes(prefix):
    """
    Rewrite the build machine's Python paths in ``prefix/share/**/*.cmake``.

    :param prefix: the venv (install prefix of the wheels).
    :return: the list of files that were changed.
    """
    paths = sysconfig.get_paths()
    replacements = ((BUILD_INCLUDE, paths['include']), (BUILD_PURELIB, paths['purelib']))
    changed = []
    for cmake_file in sorted(Path(prefix, 'share').rglob('*.cmake')):
        text = cmake_file.read_text()
        new_text = text
        for old, new in replacements:
            new_text = new_text.replace(old, new)
        if new_text != text:
            cmake_file.write_text(new_text)
            changed.append(cmake_file)
    return changed


def main(argv=None):
    """Fix the prefixes of the venv given on the command line (default: sys.prefix)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('prefix', nargs='?', default=sys.prefix, help='the venv to fix')
    args = parser.parse_args(argv)
    changed = fix_prefixes(args.prefix)
    print(f'fix_cmake_prefixes: {len(changed)} CMake file(s) rewritten under {args.prefix}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
