"""
Plots of a mission from its run folder: trajectories, throughput in time, an animation.

    python -m uav_bringup.mission_plots RUN_DIR

Reads ``mission.npz`` (written by sim_node) and writes ``trajectories.png`` (world 0's
first episode: UAV paths, ground users' paths, jammers, over the area),
``throughput.png`` (sum rate per tick, world 0 and the mean over all worlds) and
``mission.gif`` (world 0 tick by tick, at most ``MAX_FRAMES`` ticks: UAVs coloured by
power level, sources and destinations, each pair's relay links coloured by its rate, the
jammers with the sphere where they dominate (``uav_relay_sim.viz_markers``), and the
throughput trace). ``uav_evaluate --animate OUT.gif`` draws the same from an in-process
episode (``uav_relay_sim.evaluation.MissionTrace``).
"""

import argparse
from pathlib import Path
import sys
import time

import matplotlib
matplotlib.use('Agg')  # files only: no display needed
from matplotlib.collections import LineCollection  # noqa: E402,I100
from matplotlib.colors import ListedColormap  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from uav_relay_sim.viz_markers import power_color, rate_color, RATE_FULL_MBPS  # noqa: E402

MAX_FRAMES = 200
"""The animation draws at most this many ticks (a long mission: its first ones)."""
# The colours of /viz/markers: UAVs by power level, relay links by the pair's rate.
RATE_COLORMAP = ListedColormap([rate_color(r) for r in np.linspace(0, RATE_FULL_MBPS, 64)])


def plot_mission(run_dir):
    """Write the mission's PNGs and its GIF into ``run_dir``; return their paths."""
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
    return paths + [animate_mission(np.load(run_dir / 'mission.npz'), run_dir / 'mission.gif')]


def animate_mission(data, path, max_frames=MAX_FRAMES, fps=8, dpi=72):
    """
    Write world 0 of a mission (the arrays of ``mission.npz``) as an animated GIF.

    :param data: a mapping with the keys ``mission.npz`` has (``MissionTrace.arrays()``).
    :param path: the GIF to write (written beside, then moved into place).
    :return: ``path``.
    """
    path = Path(path)
    uavs, sources = data['uav_positions'], data['source_positions']
    destinations = data['destination_positions']
    frames = min(len(uavs), max_frames)
    if frames < 1:
        raise ValueError('the mission has no ticks to animate')
    size, jammers = float(data['area_size_m']), np.asarray(data['jammer_positions'])
    throughput = np.asarray(data['throughput_mbps'])[:, 0]
    dt = float(data['step_duration_s'])
    levels = np.asarray(data['power_levels_w']) if 'power_levels_w' in data else None
    has_links = 'assignment' in data
    fig = plt.figure(figsize=(8.4, 4.6))
    ax = fig.add_axes((0.06, 0.1, 0.48, 0.82))
    trace = fig.add_axes((0.62, 0.56, 0.36, 0.34))
    ax.set(xlim=(0, size), ylim=(0, size), aspect='equal', xlabel='x (m)', ylabel='y (m)')
    radius = float(data['jammer_radius_m']) if 'jammer_radius_m' in data else 0.0
    for x, y, _ in jammers:
        ax.add_patch(plt.Circle((x, y), radius, color='red', alpha=0.12, lw=0))
    ax.plot(jammers[:, 0], jammers[:, 1], 'x', color='darkred', ms=9, mew=2)
    pair_lines = LineCollection([], colors='0.7', lw=0.6, linestyles=':')
    link_lines = LineCollection([], cmap=RATE_COLORMAP, lw=1.6)
    link_lines.set_clim(0.0, RATE_FULL_MBPS)
    ax.add_collection(pair_lines)
    ax.add_collection(link_lines)
    source_dots = ax.scatter([], [], marker='s', s=22, color='#2666f2', label='source', zorder=3)
    dest_dots = ax.scatter([], [], marker='D', s=20, color='#ff8c1a', label='destination',
                           zorder=3)
    uav_dots = ax.scatter([], [], marker='o', s=60, color='0.6', edgecolors='k',
                          linewidths=0.6, label='UAV', zorder=4)
    labels = [ax.text(0, 0, str(i), fontsize=7, zorder=5) for i in range(uavs.shape[1])]
    ax.legend(loc='upper right', fontsize=7, framealpha=0.7)
    title = ax.set_title('', fontsize=9)
    time_s = np.arange(1, len(throughput) + 1) * dt
    trace.plot(time_s[:frames], throughput[:frames], lw=1.0, color='0.4')
    cursor, = trace.plot([], [], 'o', color='C3', ms=4)
    trace.set(xlabel='simulated time (s)', ylabel='Mbit/s', title='sum throughput')
    trace.title.set_fontsize(9)
    trace.grid(alpha=0.3)
    fig.colorbar(link_lines, ax=trace, orientation='horizontal', pad=0.45, fraction=0.12,
                 label='relay link: pair rate (Mbit/s)')
    if levels is not None:
        fig.text(0.62, 0.2, 'UAV colour, by transmit power:', fontsize=8)
        for k, watts in enumerate(levels):
            fig.text(0.62 + 0.11 * k, 0.14, f'\u25cf {watts:g} W',
                     color=power_color(k, len(levels)), fontsize=9)

    def draw(t):
        u, s_t, d_t = uavs[t], sources[t], destinations[t]
        source_dots.set_offsets(s_t[:, :2])
        dest_dots.set_offsets(d_t[:, :2])
        pair_lines.set_segments(np.stack((s_t[:, :2], d_t[:, :2]), axis=1))
        uav_dots.set_offsets(u[:, :2])
        if levels is not None:
            power = np.asarray(data['uav_tx_power'][t])
            level = np.abs(levels[None] - power[:, None]).argmin(axis=1)
            uav_dots.set_facecolors([power_color(k, len(levels)) if p > 0 else '0.6'
                                     for k, p in zip(level, power)])
        for i, label in enumerate(labels):
            label.set_position((u[i, 0] + 2.0, u[i, 1] + 2.0))
        if has_links:
            assignment = np.asarray(data['assignment'][t])
            served = np.flatnonzero(assignment >= 0)
            relay = u[assignment[served], :2]
            segments = np.concatenate((np.stack((s_t[served, :2], relay), 1),
                                       np.stack((relay, d_t[served, :2]), 1)))
            link_lines.set_segments(segments)
            link_lines.set_array(np.tile(np.asarray(data['pair_rate_mbps'][t])[served], 2))
        title.set_text(f'world 0, t = {time_s[t]:.0f} s: {throughput[t]:.2f} Mbit/s')
        cursor.set_data([time_s[t]], [throughput[t]])

    # Blitting: the axes, ticks, legend and colour bar are drawn once; each frame restores
    # that background and draws only the artists that move (a full redraw per frame costs
    # ~0.5 s on a 2-core machine, mostly tick labels).
    moving = [pair_lines, link_lines, source_dots, dest_dots, uav_dots, *labels, title,
              cursor]
    for artist in moving:
        artist.set_animated(True)
    fig.set_dpi(dpi)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for t in range(frames):
        draw(t)
        canvas.restore_region(background)
        for artist in moving:
            artist.axes.draw_artist(artist)
        canvas.blit(fig.bbox)
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3]))
    plt.close(fig)
    # One palette for every frame (from the first), no dithering: small, stable colours.
    palette = images[0].quantize(colors=96, method=Image.Quantize.MEDIANCUT)
    frames_p = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    tmp = path.with_name(path.stem + '.tmp' + path.suffix)
    frames_p[0].save(tmp, format='GIF', save_all=True, append_images=frames_p[1:],
                     duration=int(1000 / fps), loop=0)
    tmp.replace(path)
    return path


def main(argv=None):
    """Plot the run folder given on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('run_dir', type=Path)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    for path in plot_mission(args.run_dir):
        print(f'wrote {path} ({path.stat().st_size / 1e3:,.0f} kB)')
    print(f'mission_plots: {time.perf_counter() - start:.1f} s (imports excluded)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
