"""Another commit of this repository, checked out and built beside it, for side-by-side runs."""

import os
from pathlib import Path
import subprocess

from uav_tools.harness import BenchError, REPO, run_logged


class Baseline:
    """
    Another commit of this repository, checked out and built beside this one (part 8).

    ``git worktree add`` puts REF in ``path``; its ``.venv`` is this checkout's (so the two
    must pin the same packages: refused otherwise), and its own ``scripts/setup.sh`` builds
    its ``ros_ws``. Its runs start from a clean environment that sources its
    ``scripts/env.sh``, so its nodes import its code only.
    """

    def __init__(self, ref, root):
        """Check ``ref`` out under ``root`` and build it (a few minutes the first time)."""
        self.ref, self.path = ref, root / 'baseline_tree'
        git = ['git', '-C', str(REPO)]
        self.commit = subprocess.run([*git, 'rev-parse', '--short', ref], check=True,
                                     capture_output=True, text=True).stdout.strip()
        for pinned in ('requirements/requirements.txt', 'requirements/constraints.txt'):
            theirs = subprocess.run([*git, 'show', f'{ref}:{pinned}'], check=True,
                                    capture_output=True).stdout
            if theirs != (REPO / pinned).read_bytes():
                raise BenchError(f'--baseline {ref}: its {pinned} differs from this '
                                 "checkout's; the two cannot share .venv")
        run_logged([*git, 'worktree', 'add', '--detach', '--force', str(self.path), ref],
                   root / 'baseline_worktree.log')
        (self.path / '.venv').symlink_to(REPO / '.venv')
        run_logged([str(self.path / 'scripts' / 'setup.sh')], root / 'baseline_setup.log',
                   timeout=1200)

    @staticmethod
    def clean_env():
        """Return the ``env -i ...`` prefix its commands run under (none of this checkout's)."""
        return ['env', '-i', f'HOME={Path.home()}', 'PATH=/usr/local/bin:/usr/bin:/bin',
                f'LANG={os.environ.get("LANG", "C.UTF-8")}']

    def command(self, command):
        """Return ``command`` (``sys.executable -m ...``) run in this tree's environment."""
        return [*self.clean_env(), 'bash', '-c', 'source scripts/env.sh && exec python "$@"',
                'bash', *command[1:]]

    def remove(self):
        """Remove the worktree (its build goes with it)."""
        subprocess.run(['git', '-C', str(REPO), 'worktree', 'remove', '--force',
                        str(self.path)], capture_output=True)
