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
from matplotlib import font_manager  # noqa: E402,I100
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import ListedColormap, to_rgb  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image, ImageDraw, ImageFont  # noqa: E402

from uav_relay_sim.viz_markers import power_color, rate_color, RATE_FULL_MBPS  # noqa: E402

MAX_FRAMES = 200
"""The animation draws at most this many ticks (a long mission: its first ones)."""
# The colours of /viz/markers: UAVs by power level, relay links by the pair's rate.
SOURCE_COLOR, DESTINATION_COLOR = '#2666f2', '#ff8c1a'
RATE_BINS = 32
"""The animation's relay links take one of this many colours of their pair rate."""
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


def _rgb(color):
    """Return a colour (matplotlib's name, hex or (r, g, b) in [0, 1]) as 0-255 ints."""
    return tuple(int(round(255 * c)) for c in to_rgb(color))


def _font(size):
    """Return matplotlib's default sans-serif font at ``size`` pixels, for PIL."""
    return ImageFont.truetype(font_manager.findfont('DejaVu Sans'), size)


def animate_mission(data, path, max_frames=MAX_FRAMES, fps=8, dpi=72):
    """
    Write world 0 of a mission (the arrays of ``mission.npz``) as an animated GIF.

    matplotlib draws what stays (axes, jammers, legends, colour bar, the throughput trace)
    once; each frame is that image with the moving parts drawn on it by PIL at the pixels
    matplotlib's transforms give (drawing them with matplotlib, even blitted, was ~0.2 s
    a frame on a 2-core machine, mostly text).

    :param data: a mapping with the keys ``mission.npz`` has (``MissionTrace.arrays()``).
    :param path: the GIF to write (written beside, then moved into place).
    :return: ``path``.
    """
    path = Path(path)
    frames = min(len(data['uav_positions']), max_frames)
    if frames < 1:
        raise ValueError('the mission has no ticks to animate')
    levels = np.asarray(data['power_levels_w']) if 'power_levels_w' in data else None
    layout = _still_parts(data, frames, levels, dpi)
    palette = _frame_palette(layout['background'], levels)
    scale = dpi / 72
    style = {'label_font': _font(max(8, dpi * 9 // 72)),
             'title_font': _font(max(9, dpi * 11 // 72)),
             'uav_r': 5 * scale, 'user_r': 3 * scale, 'cursor_r': 3 * scale,
             'link_width': max(2, int(2 * scale))}
    frames_p = [_frame(data, t, levels, layout, palette, style) for t in range(frames)]
    tmp = path.with_name(path.stem + '.tmp' + path.suffix)
    # Whole frames, not PIL's per-frame difference search (optimize): ~2x the bytes (under
    # 1 MB for 100 ticks), a sixth of the time.
    frames_p[0].save(tmp, format='GIF', save_all=True, append_images=frames_p[1:],
                     duration=int(1000 / fps), loop=0, optimize=False)
    tmp.replace(path)
    return path


def _still_parts(data, frames, levels, dpi):
    """
    Draw what every frame shares with matplotlib; return it and where the rest goes.

    :return: ``{'background': PIL image, 'area': (data (..., 2) -> pixels of the area),
        'trace': (the same for the throughput trace), 'title_at': the title's pixel,
        'time_s', 'throughput'}``.
    """
    size, jammers = float(data['area_size_m']), np.asarray(data['jammer_positions'])
    throughput = np.asarray(data['throughput_mbps'])[:, 0]
    fig = plt.figure(figsize=(8.4, 4.6), dpi=dpi)
    ax = fig.add_axes((0.06, 0.1, 0.48, 0.82))
    trace = fig.add_axes((0.62, 0.56, 0.36, 0.34))
    ax.set(xlim=(0, size), ylim=(0, size), aspect='equal', xlabel='x (m)', ylabel='y (m)')
    radius = float(data['jammer_radius_m']) if 'jammer_radius_m' in data else 0.0
    for x, y, _ in jammers:
        ax.add_patch(plt.Circle((x, y), radius, color='red', alpha=0.12, lw=0))
    ax.plot(jammers[:, 0], jammers[:, 1], 'x', color='darkred', ms=9, mew=2)
    link_scale = LineCollection([], cmap=RATE_COLORMAP)  # the colour bar's scale only
    link_scale.set_clim(0.0, RATE_FULL_MBPS)
    # Empty artists in the frames' styles: they only fill the legend.
    ax.scatter([], [], marker='s', s=22, color=SOURCE_COLOR, label='source')
    ax.scatter([], [], marker='D', s=20, color=DESTINATION_COLOR, label='destination')
    ax.scatter([], [], marker='o', s=60, color='0.6', edgecolors='k', linewidths=0.6,
               label='UAV')
    ax.legend(loc='upper right', fontsize=7, framealpha=0.7)
    ax.set_title(' ', fontsize=9)  # room for the frame's title
    time_s = np.arange(1, len(throughput) + 1) * float(data['step_duration_s'])
    trace.plot(time_s[:frames], throughput[:frames], lw=1.0, color='0.4')
    trace.set(xlabel='simulated time (s)', ylabel='Mbit/s', title='sum throughput')
    trace.title.set_fontsize(9)
    trace.grid(alpha=0.3)
    fig.colorbar(link_scale, ax=trace, orientation='horizontal', pad=0.45, fraction=0.12,
                 label='relay link: pair rate (Mbit/s)')
    if levels is not None:
        fig.text(0.62, 0.2, 'UAV colour, by transmit power:', fontsize=8)
        for k, watts in enumerate(levels):
            fig.text(0.62 + 0.11 * k, 0.14, f'\u25cf {watts:g} W',
                     color=power_color(k, len(levels)), fontsize=9)
    fig.canvas.draw()  # fixes the layout (aspect, colour bar) the transforms below use
    background = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    height = background.height

    def pixels(axes):
        """Return data coordinates ``(..., 2)`` -> PIL pixel tuples (origin top left)."""
        def convert(xy):
            p = axes.transData.transform(np.asarray(xy, float).reshape(-1, 2))
            return [(float(x), float(height - y)) for x, y in p]
        return convert

    box = ax.get_window_extent()
    plt.close(fig)
    return {'background': background, 'area': pixels(ax), 'trace': pixels(trace),
            'title_at': ((box.x0 + box.x1) / 2, height - box.y1 - 4), 'time_s': time_s,
            'throughput': throughput}


def _frame_palette(background, levels):
    """
    Return the frames' one palette: the background's colours, then the moving parts'.

    Relay links are drawn in RATE_BINS steps of their rate. The frames are drawn in palette
    indices straight away, so no frame is quantized or converted.

    :return: ``{'base': the quantized background, 'index': {part: colour index},
        'power': [index per power level], 'rate_first': the first rate's index}``.
    """
    fixed = {'grey': _rgb('0.6'), 'pair': _rgb('0.75'), 'black': (0, 0, 0),
             'source': _rgb(SOURCE_COLOR), 'destination': _rgb(DESTINATION_COLOR),
             'cursor': _rgb('C3')}
    power_rgb = ([_rgb(power_color(k, len(levels))) for k in range(len(levels))]
                 if levels is not None else [])
    rate_rgb = [_rgb(rate_color(r)) for r in np.linspace(0, RATE_FULL_MBPS, RATE_BINS)]
    extra = [*fixed.values(), *power_rgb, *rate_rgb]
    base = background.quantize(colors=256 - len(extra), method=Image.Quantize.MEDIANCUT,
                               dither=Image.Dither.NONE)
    palette = base.getpalette()
    first = len(palette) // 3
    base.putpalette(palette + [c for rgb in extra for c in rgb])
    return {'base': base, 'index': {name: first + k for k, name in enumerate(fixed)},
            'power': [first + len(fixed) + k for k in range(len(power_rgb))],
            'rate_first': first + len(fixed) + len(power_rgb)}


def _frame(data, t, levels, layout, palette, style):
    """Return frame ``t``: the background with tick ``t``'s users, UAVs and links drawn."""
    index, user_r, uav_r = palette['index'], style['user_r'], style['uav_r']
    frame = palette['base'].copy()
    pen = ImageDraw.Draw(frame)
    area = layout['area']
    s_px = area(data['source_positions'][t][:, :2])
    d_px = area(data['destination_positions'][t][:, :2])
    u_px = area(data['uav_positions'][t][:, :2])
    for s_xy, d_xy in zip(s_px, d_px):
        pen.line([s_xy, d_xy], fill=index['pair'], width=1)
    if 'assignment' in data:
        assignment = np.asarray(data['assignment'][t])
        rates = np.asarray(data['pair_rate_mbps'][t])
        bins = np.clip(np.rint(rates / RATE_FULL_MBPS * (RATE_BINS - 1)), 0, RATE_BINS - 1)
        for n in np.flatnonzero(assignment >= 0):
            pen.line([s_px[n], u_px[assignment[n]], d_px[n]],
                     fill=palette['rate_first'] + int(bins[n]), width=style['link_width'])
    for x, y in s_px:
        pen.rectangle([x - user_r, y - user_r, x + user_r, y + user_r], fill=index['source'])
    for x, y in d_px:
        pen.polygon([(x, y - user_r - 1), (x + user_r + 1, y), (x, y + user_r + 1),
                     (x - user_r - 1, y)], fill=index['destination'])
    colors = [index['grey']] * len(u_px)
    if levels is not None:
        power = np.asarray(data['uav_tx_power'][t])
        level = np.abs(levels[None] - power[:, None]).argmin(axis=1)
        colors = [palette['power'][k] if p > 0 else index['grey']
                  for k, p in zip(level, power)]
    for i, ((x, y), color) in enumerate(zip(u_px, colors)):
        pen.ellipse([x - uav_r, y - uav_r, x + uav_r, y + uav_r], fill=color,
                    outline=index['black'])
        pen.text((x + uav_r + 1, y - uav_r - 1), str(i), fill=index['black'],
                 font=style['label_font'], anchor='lb')
    time_s, throughput = layout['time_s'], layout['throughput']
    pen.text(layout['title_at'], f'world 0, t = {time_s[t]:.0f} s: {throughput[t]:.2f} Mbit/s',
             fill=index['black'], font=style['title_font'], anchor='md')
    (cx, cy), = layout['trace']([(time_s[t], throughput[t])])
    cursor_r = style['cursor_r']
    pen.ellipse([cx - cursor_r, cy - cursor_r, cx + cursor_r, cy + cursor_r],
                fill=index['cursor'])
    return frame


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
