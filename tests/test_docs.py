"""
The README and the manual: links that resolve, prose of the project, a front page.

Every relative link and image resolves inside the repository, the prose speaks of the
project alone, the front page stays a front page, the Foxglove layout names real interfaces.
Pure file reads (no ROS graph): the Markdown is parsed just enough to find links, images and
fenced code, the way GitHub renders them.
"""

import json
import re
from urllib.parse import unquote

import pytest
from uav_common import graph
from workspace import REPO_ROOT, SRC

PAGES = sorted([REPO_ROOT / 'README.md', REPO_ROOT / 'CHANGELOG.md',
                REPO_ROOT / 'models' / 'README.md', *(REPO_ROOT / 'docs').rglob('*.md')])
"""Every Markdown page a user reads: the front page, the changelog and the manual."""

EXTERNAL = {'https://arxiv.org/abs/2512.08341'}
"""The only links out of the repository: the paper."""

FENCE = re.compile(r'^\s*(```|~~~)')
INLINE_CODE = re.compile(r'`[^`]*`')
MARKDOWN_LINK = re.compile(r'!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
HTML_LINK = re.compile(r'<(?:a|img)\b[^>]*\b(?:href|src)\s*=\s*"([^"]+)"', re.IGNORECASE)

HISTORY = {
    'an issue number': re.compile(r'\bissues?\s*#?\d', re.IGNORECASE),
    'a session': re.compile(r'\bsessions?\b', re.IGNORECASE),
    'a numbered stop': re.compile(r'\bstops?\s+\d', re.IGNORECASE),
    '"this machine"': re.compile(r'\bthis (?:\w+ )?machine\b', re.IGNORECASE),
    '"a later ..."': re.compile(r'\ba later (?:run|machine|day|one)\b', re.IGNORECASE),
    '"today"': re.compile(r'\btoday\b', re.IGNORECASE),
    'a run named by its id': re.compile(
        r'\b(?:bench|soak)_[a-z_]*\d+[a-z]?\b|\b1\d[a-n]\b|_1\d[a-n]?\b'),
}
"""Words of how the project was made rather than of the project, and what they look like."""


def prose_lines(path):
    """Yield ``(line number, text)`` of a page outside its fenced code blocks."""
    fenced = False
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield number, line


def links(path):
    """Yield ``(line number, target)`` of every link and image of a page (not in code)."""
    for number, line in prose_lines(path):
        text = INLINE_CODE.sub('', line)
        for pattern in (MARKDOWN_LINK, HTML_LINK):
            for match in pattern.finditer(text):
                yield number, match.group(1)


def slug(heading):
    """Return GitHub's anchor for a heading: lower case, punctuation dropped, '-' for ' '."""
    text = INLINE_CODE.sub(lambda m: m.group(0)[1:-1], heading.strip().lower())
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


def anchors(path):
    """Return the anchors of a page's headings."""
    return {slug(line.lstrip('#')) for _, line in prose_lines(path) if line.startswith('#')}


def name(path):
    """Return a page's path relative to the repository, for messages."""
    return path.relative_to(REPO_ROOT).as_posix()


@pytest.mark.parametrize('page', PAGES, ids=name)
def test_every_link_and_image_resolves_inside_the_repository(page):
    """A relative link names a file or folder of the repository; the paper is the one URL."""
    broken = []
    for number, target in links(page):
        where = f'{name(page)}:{number}: {target}'
        if re.match(r'[a-z][a-z0-9+.-]*:', target, re.IGNORECASE):
            if target not in EXTERNAL:
                broken.append(f'{where} (a link out of the repository)')
            continue
        file, _, anchor = unquote(target).partition('#')
        resolved = (page.parent / file).resolve() if file else page
        if file.startswith('/') or not resolved.is_relative_to(REPO_ROOT):
            broken.append(f'{where} (outside the repository)')
        elif not resolved.exists():
            broken.append(f'{where} (no such file)')
        elif anchor and resolved.suffix == '.md' and anchor not in anchors(resolved):
            broken.append(f'{where} (no such heading)')
    assert not broken, '\n'.join(broken)


@pytest.mark.parametrize('page', PAGES, ids=name)
def test_the_prose_speaks_of_the_project_alone(page):
    """No issue numbers, sessions, stops, 'this machine' or runs narrated by their ids."""
    found = [f'{name(page)}:{number}: {what}: {line.strip()[:120]}'
             for number, line in prose_lines(page)
             for what, pattern in HISTORY.items() if pattern.search(line)]
    assert not found, '\n'.join(found)


@pytest.mark.parametrize('text, found', [
    ('as issue 14 asked', True), ('a later session', True), ('after stop 25', True),
    ('on this machine', True), ('in `bench_swarm_14k`', True), ('runs 14k and 14l', True),
    ('`docs/runs/teardown_hang_14`', True), ('stopped at 170k steps', False),
    ('400k-step runs', False), ('seed_0 and graph_1', False), ('the issues of bags', False),
])
def test_the_history_patterns_catch_what_they_should(text, found):
    """The patterns above find history and leave ordinary prose alone."""
    assert any(pattern.search(text) for pattern in HISTORY.values()) == found


def test_the_readme_is_a_front_page():
    """At most 250 lines, the first image in the first 20, the results table in the first 80."""
    lines = (REPO_ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= 250
    first_image = next(i for i, line in enumerate(lines, 1) if '![' in line)
    assert first_image <= 20
    begin = lines.index('<!-- results:begin -->') + 1
    end = lines.index('<!-- results:end -->') + 1
    table = next(i for i in range(begin, end) if lines[i - 1].startswith('| policy'))
    assert table <= 80
    assert any('docs/results.md' in line for line in lines), 'the full results page'


def test_the_readme_keeps_its_two_commands_on_top():
    """The first code block is the main job and the test suite, in that order, nothing else."""
    text = (REPO_ROOT / 'README.md').read_text()
    block = text.split('```bash\n', 1)[1].split('```', 1)[0].splitlines()
    assert [line.split()[0] for line in block] == ['scripts/run_swarm.sh', 'scripts/test.sh']


LAYOUT = REPO_ROOT / 'docs' / 'foxglove' / 'uav_relay_mission.json'


def metric_keys_in_the_code():
    """Return every quoted string of the nodes' sources that looks like a metric key."""
    text = '\n'.join(path.read_text() for path in SRC.rglob('*.py'))
    return set(re.findall(r"['\"]([a-z_]+/[a-z0-9_]+)['\"]", text))


def test_the_foxglove_layout_shows_the_markers_and_real_metrics():
    """A 3D panel on /viz/markers in frame map; every plotted key is published on /metrics."""
    layout = json.loads(LAYOUT.read_text())
    panels = layout['configById']
    three_d = [config for key, config in panels.items() if key.startswith('3D!')]
    assert three_d and all(config['followTf'] == 'map' for config in three_d)
    assert any('/viz/markers' in config['topics'] for config in three_d)
    topics = {graph.full_name(name) for name, spec in graph.TOPICS.items()
              if not spec.per_agent}
    assert '/viz/markers' in topics and '/metrics' in topics
    keys = metric_keys_in_the_code()
    plotted = [path['value'] for key, config in panels.items() if key.startswith('Plot!')
               for path in config['paths']]
    assert plotted
    for value in plotted:
        match = re.fullmatch(r'(/[\w/]+)\.metrics\[:\]\{key=="([\w/]+)"\}\.value', value)
        assert match, value
        assert match.group(1) == '/metrics', value
        assert match.group(2) in keys, f'{value}: no node publishes {match.group(2)}'
    ids = set(panels)
    tree = json.dumps(layout['layout'])
    assert all(f'"{panel}"' in tree for panel in ids), 'a panel the layout does not place'
