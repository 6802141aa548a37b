"""
The checkpoint layout of a learning core: the one layout every trainer writes and reads.

``uav_train`` (in-process and ``--from-bag``) and ``trainer_node`` save a ``LearningCore``
with ``checkpoint_payload`` and restore it with ``load_core``; each adds its own counters.
"""

from uav_agent.actor_file import CHECKPOINT_FORMAT
from uav_agent.checkpoint_io import to_arrays, to_tensors
from uav_common.params import config_to_params


def checkpoint_payload(core, sections, extra):
    """
    Return the checkpoint of a learning core: the one layout every trainer writes.

    :param sections: the run's config sections (saved as plain values).
    :param extra: what the caller adds (its own counters and state).
    """
    actors = core.learner.actors
    state = core.state_dict()
    if 'n_step' in state:  # the open n-step windows, with the replay
        extra = {'n_step': to_tensors(state['n_step']), **extra}
    return {
        'format': CHECKPOINT_FORMAT,
        'env_steps': core.env_steps,
        'configs': {name: config_to_params(cfg) for name, cfg in sections.items()},
        'actors_meta': {'num_agents': actors.num_agents, 'obs_dim': actors.obs_dim,
                        'num_actions': actors.num_actions, 'hidden': list(actors.hidden)},
        'learner': state['learner'], 'replay': to_tensors(state['replay']),
        'curriculum': state['curriculum'],
        'counters': {k: state[k] for k in ('env_steps', 'learned_env_steps', 'attempted')},
        **extra,
    }


def load_core(core, payload, replay=True):
    """Restore a learning core from ``checkpoint_payload``'s layout."""
    state = {'learner': payload['learner'],
             'replay': to_arrays(payload['replay']) if replay else None,
             'curriculum': payload['curriculum'], **payload['counters']}
    if replay and 'n_step' in payload:
        state['n_step'] = to_arrays(payload['n_step'])
    core.load_state_dict(state, replay=replay)
