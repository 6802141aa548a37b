"""
Offline training: the CTDE learner fed transitions from recorded bags, no simulator.

``uav_train --from-bag RUN/bag [MORE ...]`` reads every ``/transition`` message (one per
tick, all B worlds; recorded by ``run_swarm.sh --record`` in any mode, baselines included)
in tick order, bag after bag, and trains exactly as ``trainer_node`` does online: each
message goes through the one learning path (``uav_trainer.learning.LearningCore``: replay,
curriculum, ``training.update_to_data_ratio`` updates per env step once
``training.learning_starts`` are stored, paid at once). The run folder, logs, checkpoints
and ``policy.pt`` are those of ``uav_train``. Transitions carry the unweighted reward
terms, so the curriculum weights them here exactly as it does online.
"""

from pathlib import Path

import numpy as np
from uav_common.bags import BagError, read_metadata, typestore, unreadable
from uav_common.swarm_messages import MessageError, read_transition
from uav_trainer.training import Trainer

TRANSITION_TOPIC = '/transition'
TRANSITION_TYPE = 'uav_msgs/msg/Transition'


def transition_topic(path):
    """
    Return the metadata entry of a bag's /transition topic, checked.

    :raises BagError: if the bag is unreadable or holds no transitions.
    """
    meta = read_metadata(path)
    for entry in meta['topics_with_message_count']:
        topic = entry['topic_metadata']
        if topic['name'] == TRANSITION_TOPIC:
            if topic['type'] != TRANSITION_TYPE:
                raise BagError(f'{path}: {TRANSITION_TOPIC} is {topic["type"]}, expected '
                               f'{TRANSITION_TYPE}')
            if entry['message_count'] == 0:
                break
            return entry
    raise BagError(f'{path}: no {TRANSITION_TOPIC} messages, which offline training needs '
                   '(record a mission with: run_swarm.sh ... --record)')


def bag_transitions(paths, world_config):
    """
    Yield the transition batches of bags, in tick order within each bag, bag after bag.

    :param world_config: the world the learner is built for (its dimensions are checked).
    :raises BagError: naming the bag, for an unreadable file, a message of other
        dimensions, or a gap in the ticks.
    """
    from rosbags.highlevel import AnyReader
    wc = world_config
    store = typestore()
    for path in paths:
        transition_topic(path)
        try:
            with AnyReader([Path(path)], default_typestore=store) as reader:
                connections = [c for c in reader.connections if c.topic == TRANSITION_TOPIC]
                previous = None
                for _, _, raw in reader.messages(connections=connections):
                    message = store.deserialize_cdr(raw, TRANSITION_TYPE)
                    if previous is not None and message.tick != previous + 1:
                        raise BagError(f'{path}: ticks jump from {previous} to '
                                       f'{message.tick} (messages missing)')
                    previous = message.tick
                    try:
                        batch = read_transition(message, wc.num_uavs, wc.state_dim,
                                                wc.obs_dim, wc.num_actions)
                    except MessageError as error:
                        raise BagError(f'{path}: tick {message.tick}: {error}') from None
                    yield batch
        except BagError:
            raise
        except Exception as error:  # noqa: B902  (rosbags raises several kinds)
            raise unreadable(path, error) from None


def check_bags(paths, world_config):
    """
    Read every transition of the bags once, checking them; return the env steps they hold.

    Done before a run folder is made, so a bad bag stops the run before anything is written.

    :raises BagError: as ``bag_transitions`` does.
    """
    return sum(len(batch['global_reward']) for batch in bag_transitions(paths, world_config))


class TransitionTrainer(Trainer):
    """A Trainer whose data come from an iterator of transition batches, not a world."""

    labels_transitions = False  # bags carry no teacher labels: LearningCore refuses a teacher

    def __init__(self, sections, run_dir, transitions, progress=None):
        """
        Set the run up; ``transitions`` yields ``read_transition`` batches.

        ``training.total_env_steps`` must be the env steps the iterator holds.
        """
        super().__init__(sections, run_dir, progress=progress)
        self.transitions = iter(transitions)

    def iterate(self):
        """Store the next recorded tick's transitions and learn, as trainer_node does."""
        batch = next(self.transitions, None)
        if batch is None:
            raise BagError(f'the bags end at {self.env_steps} env steps, before '
                           f'training.total_env_steps = {self.config.total_env_steps}')
        self.core.add({**batch, 'actions': batch['actions'].astype(np.int64)})
        self.iteration += 1
        self.core.learn_owed()
        return []
