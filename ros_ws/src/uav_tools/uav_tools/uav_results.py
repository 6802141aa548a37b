"""
``uav_results COMMAND ...``: result tables, the results page, figures and diagnostics.

Run from the repository's root with ``scripts/env.sh`` sourced (the defaults name
``docs/...`` and ``models/...``); ``uav_results COMMAND --help`` for a tool's own arguments.
"""

import sys

from uav_tools.subcommands import dispatch

COMMANDS = {
    'seeds': ('uav_tools.results.seed_results',
              'training runs of several seeds on held-out episodes, beside the references'),
    'page': ('uav_tools.results.results_page',
             'docs/results.md and its figures, from the committed runs (cached)'),
    'scenarios': ('uav_tools.results.scenario_table',
                  'every heuristic, the planner and the trained policies on every scenario'),
    'ablations': ('uav_tools.results.ablation_table',
                  'the ablation table: each switch at one budget, from run folders'),
    'auth': ('uav_tools.results.auth_table',
             "the key's cost over the recorded `uav_bench swarm --only auth` runs"),
    'plot': ('uav_tools.results.plot_results',
             "the paper's four figures and the results table from training runs"),
    'compare': ('uav_tools.results.compare_runs',
                'groups of training seeds side by side: an ablation as a figure'),
    'calibration': ('uav_tools.results.value_calibration',
                    "a checkpoint's V(s_0) against the Monte-Carlo return"),
    'behaviour': ('uav_tools.results.policy_behaviour',
                  'how each policy flies: altitude, stays, power levels, relays, hop rates'),
    'imitation': ('uav_tools.results.imitation_probe',
                  'can an actor imitate a heuristic (or the planner) from its o_i'),
}
"""Each subcommand: its module (whose ``main(argv)`` runs it) and what it gives."""


def main(argv=None):
    """Run the tool named first in ``argv``."""
    return dispatch('uav_results', 'Result tables, the results page, figures and diagnostics, '
                    'from run folders and policy files.', COMMANDS, argv)


if __name__ == '__main__':
    sys.exit(main())
