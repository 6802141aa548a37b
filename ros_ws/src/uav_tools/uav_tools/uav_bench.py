"""
``uav_bench COMMAND ...``: the benchmarks; each prints its figures and writes ``--json``.

Run with ``scripts/env.sh`` sourced; ``uav_bench COMMAND --help`` for a benchmark's own
arguments, ``--help`` for the list.
"""

import sys

from uav_tools.subcommands import dispatch

COMMANDS = {
    'world': ('uav_tools.bench.world',
              'the batched world: compiled, numpy and a naive per-world loop'),
    'actor': ('uav_tools.bench.actor',
              "an agent's forward pass against a previous revision's"),
    'learner': ('uav_tools.bench.learner',
                'stacked actors, the CTDE update, replay, the training loop (--baseline REV)'),
    'profile': ('uav_tools.bench.profile_learner',
                "where an in-process training run's time goes, by part"),
    'dds': ('uav_tools.bench.dds',
            'one observation -> action exchange through Fast DDS, beside in-process'),
    'bags': ('uav_tools.bench.bags', 'recording cost and offline ingestion of bags'),
    'torchrl': ('uav_tools.bench.torchrl_env',
                'the TorchRL environment against RelayWorld.step'),
    'swarm': ('uav_tools.bench.swarm.cli',
              'the swarm through the graph against in-process, part by part (--only PART)'),
}
"""Each subcommand: its module (whose ``main(argv)`` runs it) and what it measures."""


def main(argv=None):
    """Run the benchmark named first in ``argv``."""
    return dispatch('uav_bench', 'The benchmarks: each prints its figures and, with --json '
                    'PATH, writes them.', COMMANDS, argv)


if __name__ == '__main__':
    sys.exit(main())
