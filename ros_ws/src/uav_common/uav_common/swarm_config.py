"""The ``swarm`` section: how the simulator node runs a mission over the ROS 2 graph."""

import dataclasses

from uav_common.params import build_config, check
from uav_common.scheduling import POLICIES as SCHEDULING

FALLBACKS = ('hover',)


@dataclasses.dataclass(frozen=True)
class SwarmConfig:
    """
    The mission through the graph: waiting, fallbacks, metrics and weights periods.

    Its batch, length and seed are the run's one budget: ``training.num_worlds`` (B),
    ``training.total_env_steps`` (a mission is ``training.mission_ticks`` ticks of B worlds)
    and ``training.seed`` (world b of a mission is world b of this seed, as in uav_evaluate).
    """

    action_timeout_s: float = 1.0
    """Wall time the simulator waits for an agent's action of a tick before the fallback."""
    startup_timeout_s: float = 60.0
    """Wall time to wait for the graph (and for the first actions) before giving up."""
    weights_timeout_s: float = 10.0
    """A training agent that holds no valid trainer weights this long after its first
    observation ends the mission, naming why (what it dropped): it cannot fly without them."""
    stall_fraction: float = 0.5
    """A tick in which more than this fraction of the actions fell back counts as stalled."""
    stall_timeout_s: float = 30.0
    """The simulator ends the mission, naming the silent agents, when every tick for this
    long (wall time, after tick 0) was stalled: a mission that cannot progress fails."""
    trainer_lag_ticks: int = 4
    """In train mode the simulator steps tick t only once the trainer has learned from tick
    t - trainer_lag_ticks (paid every update owed for it; ``trainer/progress``), so the
    agents' data keeps pace with the learner and training.update_to_data_ratio holds during
    the mission, as in uav_train. 0 = never wait: the simulator runs ahead and the trainer
    pays what it owes after the last tick, on data of ever older weights."""
    resend_s: float = 0.25
    """Wall time after which the simulator sends a tick's observation again (the same
    bytes) to an agent whose action has not come, and then again as often until
    action_timeout_s: a stranger flooding a topic can push a message out of a reader's
    queue, and the agent answers a repeat with the action it sent for that tick."""
    fallback: str = 'hover'
    """What a missing action becomes: 'hover' = Stay at the power level that UAV used last
    (the lowest level before its first action). Every fallback is counted in sim/fallbacks."""
    metrics_period_s: float = 0.5
    """Wall time between two Metrics messages of the simulator and of the trainer."""
    weights_every_updates: int = 100
    """The trainer publishes new weights to every agent after this many learner updates."""
    transition_depth: int = 1000
    """History depth of /transition (reliable, keep_last): ticks a slow trainer may lag."""
    checkpoint_period_s: float = 60.0
    """The trainer node also checkpoints this often (wall time, when it has new data), on
    top of ``training.checkpoint_every`` env steps: a crashed trainer loses no more work.
    These replace checkpoints/latest.pt; step_<n>.pt files come at checkpoint_every only."""
    key_file: str = ''
    """The mission key (32 random bytes, mode 0600) that tags every message a node acts on
    (uav_common.auth); run_swarm.sh makes one per mission or takes --key-file.
    '' = unauthenticated (nodes started by hand; each logs a warning)."""
    mission_id: str = ''
    """The mission's id, inside every tag: the same on every host of one mission, new for
    each mission (run_swarm.sh draws one or takes --mission-id)."""
    scheduling: str = 'inherit'
    """Linux scheduling policy of the threads of the agents, the trainer and the recorder
    (uav_common.scheduling; the simulator keeps the launcher's): 'inherit' = leave the
    threads as started (e.g. under chrt); 'batch' = SCHED_BATCH, a node woken by the tick's
    messages does not preempt the simulator still publishing them (a shorter tick on an
    otherwise idle machine, the same results); 'normal' = SCHED_OTHER. Both 'batch' and
    'normal' replace a policy set from outside."""

    def __post_init__(self):
        """Check ranges; a bad value is a ConfigError naming the field."""
        for key in ('weights_every_updates', 'transition_depth'):
            check(getattr(self, key) >= 1, key, 'must be >= 1')
        for key in ('action_timeout_s', 'startup_timeout_s', 'metrics_period_s', 'resend_s',
                    'checkpoint_period_s', 'weights_timeout_s', 'stall_timeout_s'):
            check(getattr(self, key) > 0, key, 'must be > 0')
        check(0 <= self.stall_fraction < 1, 'stall_fraction', 'must be in [0, 1)')
        check(self.trainer_lag_ticks >= 0, 'trainer_lag_ticks', 'must be >= 0')
        check(self.fallback in FALLBACKS, 'fallback', f'must be one of {FALLBACKS}')
        check(self.scheduling in SCHEDULING, 'scheduling',
              f'must be one of {SCHEDULING}')
        check(not self.key_file or self.mission_id, 'mission_id',
              'must be set when key_file is (the same id on every host of the mission)')


def load_swarm_config(values):
    """Build a SwarmConfig from the ``swarm:`` mapping of a parameter file."""
    return build_config(SwarmConfig, values, 'swarm')
