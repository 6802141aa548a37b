"""
The checkpoint layout of a learning core: the one layout every trainer writes and reads.

``uav_train`` (in-process and ``--from-bag``) and ``trainer_node`` save a ``LearningCore``
with ``checkpoint_payload`` and restore it with ``load_core``; each adds its own counters.
Since v3 a checkpoint also carries its actors as a published policy (``policy``, the
format of ``uav_agent.policy_format``), which is all an agent reads of it; a v2 file (the
same without it) still loads here, and ``checkpoint_policy`` builds its policy.
"""

from uav_agent.policy_format import make_policy
from uav_common.params import config_to_params
from uav_trainer.checkpoint_io import to_arrays, to_tensors

# v2: reward terms in the replay; v3: the actors as a published policy too (``policy``).
CHECKPOINT_FORMAT = 'uav-relay-marl/ctde-checkpoint-v3'
CHECKPOINT_FORMATS = ('uav-relay-marl/ctde-checkpoint-v2', CHECKPOINT_FORMAT)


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
    configs = {name: config_to_params(cfg) for name, cfg in sections.items()}
    return {
        'format': CHECKPOINT_FORMAT,
        'env_steps': core.env_steps,
        'configs': configs,
        'actors_meta': {'num_agents': actors.num_agents, 'obs_dim': actors.obs_dim,
                        'num_actions': actors.num_actions, 'hidden': list(actors.hidden)},
        'policy': make_policy(actors.num_agents, actors.obs_dim, actors.num_actions,
                              actors.hidden, state['learner']['actors'], configs['world'],
                              {'env_steps': core.env_steps}),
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


def checkpoint_policy(payload):
    """
    Return the published policy of a checkpoint payload (built for a v2 file).

    :raises KeyError: if the payload lacks the actors' sections.
    """
    if 'policy' in payload:
        return payload['policy']
    meta = payload['actors_meta']
    return make_policy(meta['num_agents'], meta['obs_dim'], meta['num_actions'],
                       meta['hidden'], payload['learner']['actors'],
                       payload['configs']['world'], {'env_steps': payload.get('env_steps')})
