"""
PNG plots of a mission from its run folder: trajectories over the area, throughput in time.

    python -m uav_bringup.mission_plots RUN_DIR

Reads ``mission.npz`` (written by sim_node) and writes ``trajectories.png`` (world 0's
first episode: UAV paths, ground users' paths, jammers, over the area) and
``throughput.png`` (sum rate per tick, world 0 and the mean over all worlds).
"""

import argparse
from pathlib import Path
import sys

import matplotlib
matplotlib.use('Agg')  # files only: no display needed
import matplotlib.pyplot as plt  # noqa: E402,I100
import numpy as np  # noqa: E402


def plot_mission(run_dir):
    """Write the mission's PNGs into ``run_dir``; return their paths."""
    run_dir = Path(run_dir)
    data = np.load(run_dir / 'mission.npz')
    uavs, sources = data['uav_positions'], data['source_positions']
    destinations, jammers = data['destination_positions'], data['jammer_positions']
    ends = np.flatnonzero(data['episode_ends']) if 'episode_ends' in data else []
    if len(ends):  # world 0's first episode only: later ones start elsewhere
        last = ends[0] + 1
        uavs, sources, destinations = uavs[:last], sources[:last], destinations[:last]
    size = float(data['area_size_m'])
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    for n in range(sources.shape[1]):
        for users, marker in ((sources, 's'), (destinations, 'D')):
            ax.plot(users[:, n, 0], users[:, n, 1], color='0.6', lw=0.8)
            ax.plot(users[-1, n, 0], users[-1, n, 1], marker, color='0.4', ms=4)
    for i in range(uavs.shape[1]):
        line, = ax.plot(uavs[:, i, 0], uavs[:, i, 1], lw=1.5, label=f'UAV {i}')
        ax.plot(uavs[0, i, 0], uavs[0, i, 1], 'o', color=line.get_color(), ms=4)
        ax.plot(uavs[-1, i, 0], uavs[-1, i, 1], '^', color=line.get_color(), ms=7)
    ax.plot(jammers[:, 0], jammers[:, 1], 'rx', ms=10, mew=2, label='jammer')
    ax.set(xlim=(0, size), ylim=(0, size), xlabel='x (m)', ylabel='y (m)', aspect='equal',
           title='World 0, first episode: UAVs (o start, ^ end), users (grey)')
    ax.legend(loc='upper right', fontsize=7)
    paths = [run_dir / 'trajectories.png', run_dir / 'throughput.png']
    fig.tight_layout()
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    throughput = data['throughput_mbps']
    time_s = np.arange(1, len(throughput) + 1) * float(data['step_duration_s'])
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    ax.plot(time_s, throughput[:, 0], lw=1.0, label='world 0')
    if throughput.shape[1] > 1:
        ax.plot(time_s, throughput.mean(axis=1), lw=1.5,
                label=f'mean of {throughput.shape[1]} worlds')
    ax.set(xlabel='simulated time (s)', ylabel='sum throughput (Mbit/s)',
           title='Throughput during the mission')
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths


def main(argv=None):
    """Plot the run folder given on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('run_dir', type=Path)
    args = parser.parse_args(argv)
    for path in plot_mission(args.run_dir):
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
