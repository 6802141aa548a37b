"""The results page: runs grouped by scenario and method, evaluated once, drawn."""

import json
import shutil

from helpers import REPO_ROOT
import pytest
from uav_tools.results import results_page, seed_results

MODEL = REPO_ROOT / 'models' / 'ctde_default.pt'
CONFIG = REPO_ROOT / 'docs' / 'runs' / 'release' / 'seed_0' / 'config.yaml'


def ctde_run(path, curve=(1.0, 1.5)):
    """Make a finished ctde run folder: the released policy, its config, two metrics rows."""
    path.mkdir(parents=True)
    shutil.copy(MODEL, path / 'policy.pt')
    shutil.copy(CONFIG, path / 'config.yaml')
    rows = [f'{1000 * (i + 1)},{i},{10.0 * (i + 1)},{value}' for i, value in enumerate(curve)]
    (path / 'metrics.csv').write_text('env_steps,iteration,wall_s,eval/throughput_mbps\n'
                                      + '\n'.join(rows) + '\n')
    return path


def peer_run(path, algorithm):
    """Make a finished peer run folder: benchmarl.json, the long metrics.csv of uav_train."""
    path.mkdir(parents=True)
    shutil.copy(MODEL, path / 'policy.pt')
    (path / 'benchmarl.json').write_text(json.dumps({'algorithm': algorithm}))
    (path / 'metrics.csv').write_text('wall_s,env_steps,key,value\n'
                                      '5.0,1000,eval/throughput_mbps,0.9\n'
                                      '5.0,1000,eval/episode_reward,80.0\n'
                                      '60.0,2000,eval/throughput_mbps,1.2\n')
    return path


@pytest.mark.slow
def test_the_page_groups_evaluates_once_and_draws(tmp_path, monkeypatch):
    """Two ctde seeds and a peer: one row each with its seeds, references once, a cache."""
    runs = [ctde_run(tmp_path / 'ctde' / 'seed_0'), ctde_run(tmp_path / 'ctde' / 'seed_1'),
            peer_run(tmp_path / 'peers' / 'iql_paper_seed_0', 'iql'),
            tmp_path / 'unfinished']
    runs[-1].mkdir()
    out, cache, figures = tmp_path / 'results.md', tmp_path / 'cache', tmp_path / 'figures'
    argv = [*map(str, runs), '--episodes', '2', '--cache', str(cache), '--out', str(out),
            '--figures', str(figures)]
    assert results_page.main(argv) == 0
    page = out.read_text()
    assert '### `paper`' in page
    ctde = json.loads((cache / 'paper' / 'ctde.json').read_text())
    iql = json.loads((cache / 'paper' / 'iql.json').read_text())
    assert [r['name'] for r in ctde['runs']] == ['ctde (seed_0)', 'ctde (seed_1)']
    assert ctde['references'] and not iql['references']  # the references once per scenario
    # The same policy on the same episodes: both seeds and the peer fly the same numbers.
    thr = ctde['results']['ctde (seed_0)']['throughput_mbps']['mean']
    assert ctde['results']['ctde (seed_1)']['throughput_mbps']['mean'] == thr
    assert iql['ctde_across_seeds']['throughput_mbps']['mean'] == pytest.approx(thr)
    assert f'| **ctde** | 2 | {thr:.3f} ± 0.000 | {thr:.3f}, {thr:.3f} |' in page
    assert f'| **iql** | 1 | {thr:.3f} | {thr:.3f} ± ' in page and '(over episodes)' in page
    assert '| planner (reference) |' in page and '| safe_greedy |' in page
    best = ctde['best_heuristic']  # its ratio, and the paper's safe_greedy's where it differs
    assert f'| thr / {best} |' in page and '| thr / safe_greedy |' in page
    for name in ('results_paper.png', 'learning_curves_paper.png'):
        assert (figures / name).stat().st_size > 1000
        assert f'figures/{name}' in page
    # A second drawing takes every group from the cache: nothing is flown again.
    real_main = seed_results.main
    monkeypatch.setattr(seed_results, 'main', lambda argv: pytest.fail('evaluated again'))
    assert results_page.main(argv) == 0
    assert out.read_text() == page
    # A heuristic registered after the cache was written: the group with the references is
    # evaluated again (and shows it), the peer's is not.
    flown = []
    monkeypatch.setattr(seed_results, 'main', lambda argv: flown.append(argv) or real_main(argv))
    monkeypatch.setitem(seed_results.BASELINES, 'safe_greedy_again',
                        seed_results.BASELINES['safe_greedy'])
    assert results_page.main(argv) == 0
    assert len(flown) == 1 and '--no-references' not in flown[0]
    assert '| safe_greedy_again |' in out.read_text()


def test_curves_read_both_metrics_layouts(tmp_path):
    """The wide metrics.csv of ctde and a peer's long one give the same (steps, value) pairs."""
    wide = ctde_run(tmp_path / 'a', curve=(0.9, 1.2))
    long = peer_run(tmp_path / 'b', 'mappo')
    assert results_page.curve(wide).tolist() == [[1000.0, 0.9], [2000.0, 1.2]]
    assert results_page.curve(long).tolist() == [[1000.0, 0.9], [2000.0, 1.2]]


def test_labels_name_the_method(tmp_path):
    """A run's method: ctde, its critic ablation by config, a peer and its reward by its JSON."""
    release = ctde_run(tmp_path / 'release')
    assert seed_results.run_label(release) == 'ctde'
    ablation = ctde_run(tmp_path / 'ablation')
    text = CONFIG.read_text().replace('    learner:\n', '    learner:\n      critic: none\n', 1)
    (ablation / 'config.yaml').write_text(text)
    assert seed_results.run_label(ablation) == 'ctde_critic_none'
    taught = ctde_run(tmp_path / 'taught')
    text = CONFIG.read_text().replace('      teacher: none\n', '      teacher: fixed_pair\n', 1)
    (taught / 'config.yaml').write_text(text)
    assert seed_results.run_label(taught) == 'ctde_teacher_fixed_pair'
    assert seed_results.run_label(peer_run(tmp_path / 'peer', 'qmix')) == 'qmix_raw_state'
    normalized = peer_run(tmp_path / 'normalized', 'qmix')
    (normalized / 'benchmarl.json').write_text(json.dumps(
        {'algorithm': 'qmix', 'changes': {'task.state': 'normalized'}}))
    assert seed_results.run_label(normalized) == 'qmix'
    individual = peer_run(tmp_path / 'individual', 'mappo')
    (individual / 'benchmarl.json').write_text(json.dumps(
        {'algorithm': 'mappo', 'changes': {'task.state': 'normalized'},
         'task': {'scenario': 'paper', 'reward': 'individual'}}))
    assert seed_results.run_label(individual) == 'mappo_individual_reward'


def test_mixed_methods_without_a_label_are_refused(tmp_path, capsys):
    """Runs of two methods without --label: seed_results names both and asks for one."""
    runs = [ctde_run(tmp_path / 'a'), peer_run(tmp_path / 'b', 'iql')]
    assert seed_results.main([*map(str, runs), '--episodes', '1', '--no-references']) == 2
    assert 'different methods (ctde, iql): give --label' in capsys.readouterr().err
