"""
n-step transitions: each world's last n steps folded into one transition for the replay.

A transition starting at step t of world b holds the start (s_t, {o_i,t}, {a_i,t}), the
discounted sums of the unweighted reward terms over the next m <= n steps,
sum_{k<m} gamma^k terms_{t+k} (the weighting is linear, so weighting the sums when a batch
is sampled gives sum_k gamma^k R_{t+k} under the weights of that moment), the end of the
window (s_{t+m}, {o_i,t+m}, the mask there, whether the episode terminated there) and its
``discount`` gamma^m, which the learner's targets use in place of gamma. m = n inside an
episode; where an episode ends (terminated or truncated) the shorter windows of its last
n - 1 steps are emitted at once, so every step starts exactly one transition and no window
crosses an episode's end. n = 1 gives back the one-step transitions with discount gamma.

Windows still open when the data stop (the end of a mission or a bag: at most n - 1 steps
per world) are not stored. The open windows are part of ``state_dict``, so a resumed run
continues exactly as an uninterrupted one.
"""

import numpy as np

START_KEYS = ('state', 'observations', 'actions')
END_KEYS = ('next_state', 'next_observations', 'next_action_mask', 'terminated')
TERM_KEYS = ('global_terms', 'individual_terms')


class NStepAssembler:
    """Folds the ticks of B worlds into n-step transitions (see the module docstring)."""

    def __init__(self, n, gamma):
        """Fold ``n`` >= 1 steps with discount ``gamma``."""
        if n < 1:
            raise ValueError(f'n-step needs n >= 1, got {n}')
        self.n, self.gamma = int(n), float(gamma)
        self.history = []  # the last n ticks' transitions, oldest first
        self.count = None  # (B,) steps of the running episode in history, at most n

    def add(self, batch):
        """
        Take one tick's transitions of every world; return the transitions now complete.

        :param batch: batch-first arrays of START_KEYS, END_KEYS, TERM_KEYS and
            ``truncated`` (B,).
        :return: a dict of those keys (without ``truncated``) plus ``discount``, with one row
            per transition emitted (possibly none), in the order (window start, world).
        """
        tick = {k: np.asarray(batch[k]) for k in (*START_KEYS, *END_KEYS, *TERM_KEYS)}
        done = tick['terminated'] | np.asarray(batch['truncated'], dtype=bool)
        if self.count is None or len(self.count) != len(done):
            self.history, self.count = [], np.zeros(len(done), dtype=np.int64)
        self.history = (self.history + [tick])[-self.n:]
        self.count = np.minimum(self.count + 1, self.n)
        m, last = len(self.history), self.history[-1]
        rows = []
        for i in range(m):  # a window from history[i] to the newest tick
            length = m - i
            emit = (self.count >= length) & ((length == self.n) | done)
            if not emit.any():
                continue
            worlds = np.flatnonzero(emit)
            start = self.history[i]
            row = {k: start[k][worlds] for k in START_KEYS}
            row.update({k: last[k][worlds] for k in END_KEYS})
            for k in TERM_KEYS:
                total = start[k][worlds].astype(np.float64)
                for lag in range(1, length):
                    total = total + self.gamma ** lag * self.history[i + lag][k][worlds]
                row[k] = total.astype(start[k].dtype)
            row['discount'] = np.full(len(worlds), self.gamma ** length, dtype=np.float32)
            rows.append(row)
        self.count[done] = 0
        if not rows:
            return {k: v[:0] for k, v in _empty(last).items()}
        return {k: np.concatenate([row[k] for row in rows]) for k in rows[0]}

    def state_dict(self):
        """Return the open windows (for a checkpoint)."""
        return {'history': self.history, 'count': self.count}

    def load_state_dict(self, state):
        """Restore what ``state_dict`` returned."""
        self.history = [dict(tick) for tick in state['history']]
        self.count = None if state['count'] is None else np.asarray(state['count'])


def _empty(tick):
    """Return the keys of an emitted transition with no rows."""
    empty = {k: tick[k] for k in (*START_KEYS, *END_KEYS, *TERM_KEYS)}
    empty['discount'] = np.zeros(0, dtype=np.float32)
    return empty
