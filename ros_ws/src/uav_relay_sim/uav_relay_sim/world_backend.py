"""
The two implementations of the world's physics behind one small protocol.

``RelayWorld`` keeps the state (``world_state.WorldState``) and checks its arguments; a
``WorldBackend`` computes: ``observe`` (geometry, o_i, s and the safety mask at the current
positions), ``step`` (mask the actions, move, associate, rate, reward), ``jammer_distance``
and ``first_outside`` (the action range check). ``world_numpy.NumpyBackend`` is the numpy
reference; ``KernelBackend`` here calls the compiled kernel (``uav_relay_sim.world_kernel``,
numba), its full blocks of worlds shared by threads. Both build their Step through
``world_step.step_result``.
"""

from concurrent.futures import ThreadPoolExecutor
import os
from typing import Protocol

import numpy as np
from uav_common.reward_terms import WEIGHT_NAMES
from uav_relay_sim.world_step import Radio, Reset, step_result


class WorldBackend(Protocol):
    """What ``RelayWorld`` asks of the physics of its B worlds."""

    name: str
    """``'numpy'`` or ``'numba'``."""

    def observe(self, state):
        """Return the Reset (o_i, s, mask) at ``state``'s positions; keep the geometry."""

    def step(self, state, actions, mask, weights):
        """
        Step ``state`` in place under ``actions`` (int64, in range, step counters advanced).

        :param mask: the action mask of the last observation.
        :param weights: the reward weights, a mapping of ``reward_terms.WEIGHT_NAMES``.
        :return: ``(Step, Reset)``: the step and the observation at s_{t+1}.
        """

    def jammer_distance(self):
        """Return each UAV's distance to its nearest jammer ``(B, N_U)`` in m."""

    def first_outside(self, actions, count):
        """Return whether any of the int64 ``actions`` lies outside ``[0, count)``."""


class KernelBackend:
    """The compiled physics (``world_kernel``) of B worlds: a WorldBackend."""

    name = 'numba'

    def __init__(self, constants, num_worlds, threads):
        """
        Pack ``constants`` (a WorldConstants) for the kernel.

        :param threads: threads that share a step's full blocks (from two full blocks on);
            the count actually used is ``self.threads``.
        """
        from uav_relay_sim import world_kernel  # numba: imported only where it is used
        self._kernel = world_kernel
        self._packed = world_kernel.pack_constants(constants)
        self._power_levels = constants.power_levels
        self._wide = num_worlds // world_kernel.BLOCK * world_kernel.BLOCK
        self.threads = min(threads, self._wide // world_kernel.BLOCK) or 1
        self._weights, self._weight_vector = None, None
        self._jammer_d2 = None
        self._pool = None  # (pid, ThreadPoolExecutor) of the threads sharing the blocks

    def first_outside(self, actions, count):
        """Whether any of the int64 ``actions`` lies outside ``[0, count)`` (compiled)."""
        return self._kernel.first_outside(actions, count) >= 0

    def jammer_distance(self):
        """Each UAV's distance to its nearest jammer ``(B, N_U)``: inf without jammers."""
        return np.sqrt(self._jammer_d2)

    def observe(self, state):
        """Compute o_i, s and the mask at ``state``'s positions in one compiled call."""
        obs, s, mask, self._jammer_d2, _ = self._kernel.observe(*self._packed, state.uav,
                                                                state.users)
        return Reset(obs, s, mask)

    def step(self, state, actions, mask, weights):
        """Step ``state`` in place in one compiled call (or one per thread's blocks)."""
        if weights is not self._weights:  # a new mapping whenever the weights change
            self._weights = weights
            self._weight_vector = np.array([weights[name] for name in WEIGHT_NAMES])
        kernel = self._kernel.step if self.threads == 1 else self._step_threads
        (obs, s, new_mask, self._jammer_d2, any_alive, truncated, global_reward, individual,
         global_terms, individual_terms, safe, masked, uplink, downlink, pair_rate,
         throughput, uav_throughput, assignment, load, collision, collision_penalty,
         cooperation, flight_penalty, weighted, jammer_distance, energy) = kernel(
            *self._packed, self._power_levels, self._weight_vector, state.uav, state.users,
            state.waypoints, state.convoy_offset, state.tx_power, state.keys,
            state.step_count, actions, mask)
        seen = Reset(obs, s, new_mask)
        radio = Radio(uplink, downlink, pair_rate, throughput, uav_throughput, assignment,
                      load)
        terms = (collision, collision_penalty, flight_penalty, cooperation, global_terms,
                 individual_terms)
        return step_result(seen, (global_reward, individual), (~any_alive, truncated), radio,
                           terms, (jammer_distance, energy, safe, masked), weighted), seen

    def _step_threads(self, F, K, MOVES, RULE, JAMMERS, power_levels, weights, uav, users,
                      waypoints, convoy_offset, tx_power, keys, step_count, actions, mask):
        """
        ``world_kernel.step`` with its full blocks shared by ``self.threads`` threads.

        The kernel releases the GIL, and each block writes only its own worlds, so the
        threads' ranges of blocks give ``step``'s bits in any order.
        """
        k = self._kernel
        safe, masked, flight, alive, out = k.step_start(
            F, K, MOVES, power_levels, uav, users, waypoints, convoy_offset, tx_power, keys,
            step_count, actions, mask)
        common = (F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count,
                  alive, flight)
        blocks = self._wide // k.BLOCK
        bounds = [k.BLOCK * (blocks * t // self.threads) for t in range(self.threads + 1)]
        pool = self._thread_pool()
        others = [pool.submit(k.step_blocks, *common, first, stop, out)
                  for first, stop in zip(bounds[1:-1], bounds[2:])]
        k.step_blocks(*common, bounds[0], bounds[1], out)
        for other in others:
            other.result()
        return k.step_finish(*common, self._wide, out, safe, masked)

    def _thread_pool(self):
        """Return this process's pool of ``threads - 1`` helpers (a fork makes a new one)."""
        if self._pool is None or self._pool[0] != os.getpid():
            self._pool = (os.getpid(), ThreadPoolExecutor(self.threads - 1,
                                                          thread_name_prefix='world'))
        return self._pool[1]


def warm_kernel():
    """Compile every function of the numba step (or load numba's cache): step small worlds."""
    from uav_common.world_config import WorldConfig
    from uav_relay_sim import world_kernel
    from uav_relay_sim.world_constants import WorldConstants
    from uav_relay_sim.world_state import WorldState
    constants = WorldConstants.from_config(WorldConfig(
        credit='marginal', obs_mode='extended', user_mobility='convoy'))
    weights = {name: float(getattr(constants.config, name)) for name in WEIGHT_NAMES}
    for worlds, threads in ((2, 1), (2 * world_kernel.BLOCK + 1, 2)):  # step, step_blocks
        backend = KernelBackend(constants, worlds, threads)
        state = WorldState(constants, 0, np.arange(worlds))
        state.start_episodes(np.ones(worlds, dtype=bool))
        seen = backend.observe(state)
        state.step_count = state.step_count + 1
        actions = np.zeros((worlds, constants.config.num_uavs), dtype=np.int64)
        backend.step(state, actions, seen.action_mask, weights)
    backend.first_outside(np.zeros((1, 1), dtype=np.int64), 1)


if __name__ == '__main__':  # scripts/setup.sh: compile once, so no mission waits for it
    warm_kernel()
