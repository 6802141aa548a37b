"""
Import a repository file as it was at a git revision, for a benchmark's side-by-side run.

``uav_bench actor`` and ``uav_bench world`` time today's code beside a previous revision's:
``load_previous`` takes that file from git (``git show REV:PATH``) into a folder and imports
it as a module of its own, beside today's.
"""

import importlib.util
from pathlib import Path
import subprocess

from uav_tools.harness import REPO


def load_previous(program, repo_path, revision, folder):
    """
    Return ``repo_path`` (relative to the repository) as it was at ``revision``, imported.

    :param program: the benchmark's name, for the error.
    :raises SystemExit: naming the file and the revision, if git has no such file there.
    """
    source = subprocess.run(['git', 'show', f'{revision}:{repo_path}'], cwd=REPO,
                            capture_output=True, text=True)
    if source.returncode != 0:
        raise SystemExit(f'{program}: no {repo_path} at {revision!r}: {source.stderr.strip()}')
    name = f'previous_{Path(repo_path).stem}'
    path = Path(folder) / f'{name}.py'
    path.write_text(source.stdout)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
