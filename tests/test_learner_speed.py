"""What makes training fast keeps it the same: kernel choice, Adam, caches, bad input."""

import numpy as np
import pytest
import torch
from uav_common.learner_config import LearnerConfig
from uav_common.params import ConfigError
from uav_common.world_config import WorldConfig
from uav_relay_sim.world import RelayWorld
from uav_tools.harness import pair_statistics
from uav_trainer import training, uav_train
from uav_trainer.learner import CTDELearner
from uav_trainer.q_network import RunningNorm

N, OBS, STATE, ACTIONS, B = 3, 6, 5, 4, 16


def test_world_kernel_is_a_config_value_the_environment_overrides(monkeypatch):
    """world.kernel picks the step; $UAV_WORLD_KERNEL wins; a kernel is not the world."""
    monkeypatch.delenv('UAV_WORLD_KERNEL', raising=False)
    assert RelayWorld(WorldConfig(), 1).kernel == 'numpy'  # the reference by default
    assert RelayWorld(WorldConfig(kernel='numba'), 1).kernel == 'numba'
    assert RelayWorld(WorldConfig(kernel='auto'), 1).kernel == 'numba'  # numba is installed
    assert RelayWorld(WorldConfig(kernel='numba'), 1, kernel='numpy').kernel == 'numpy'
    monkeypatch.setenv('UAV_WORLD_KERNEL', 'numpy')
    assert RelayWorld(WorldConfig(kernel='numba'), 1).kernel == 'numpy'
    monkeypatch.setenv('UAV_WORLD_KERNEL', 'fast')
    with pytest.raises(ValueError, match=r'\$UAV_WORLD_KERNEL must be one of'):
        RelayWorld(WorldConfig(kernel='numba'), 1)
    with pytest.raises(ConfigError, match='kernel: must be one of auto, numba, numpy'):
        WorldConfig(kernel='gpu')
    assert WorldConfig(kernel='numba') == WorldConfig()  # the same world, however stepped


def test_configured_kernels_fly_the_same_trajectories(monkeypatch):
    """The world.kernel route gives what the kernel argument gives: the same positions."""
    monkeypatch.delenv('UAV_WORLD_KERNEL', raising=False)
    worlds = [RelayWorld(WorldConfig(kernel=k, obs_mode='pairs', credit='marginal'), 5)
              for k in ('numpy', 'numba')]
    rng = np.random.default_rng(3)
    steps = [world.reset(7) for world in worlds]
    for _ in range(30):
        actions = (rng.random(steps[0].action_mask.shape) * steps[0].action_mask).argmax(-1)
        steps = [world.step(actions) for world in worlds]
        np.testing.assert_array_equal(steps[0].state, steps[1].state)
        np.testing.assert_array_equal(steps[0].observations, steps[1].observations)
        np.testing.assert_allclose(steps[0].global_reward, steps[1].global_reward, rtol=1e-12)


def test_pair_statistics():
    """The ratio is the geometric mean of the pairs; the interval is Student's t on logs."""
    same = pair_statistics([2.0, 4.0, 6.0], [1.0, 2.0, 3.0])
    assert same['ratio'] == pytest.approx(2.0) and same['pairs'] == 3
    assert same['low'] == pytest.approx(2.0) and same['high'] == pytest.approx(2.0)
    spread = pair_statistics([2.0, 3.0, 4.0, 3.0], [1.0, 1.0, 1.0, 1.0])
    logs = np.log([2.0, 3.0, 4.0, 3.0])
    half = 3.182 * logs.std(ddof=1) / 2.0
    assert spread['ratio'] == pytest.approx(np.exp(logs.mean()))
    assert spread['low'] == pytest.approx(np.exp(logs.mean() - half))
    assert spread['high'] == pytest.approx(np.exp(logs.mean() + half))
    one = pair_statistics([3.0], [2.0])
    assert one['ratio'] == pytest.approx(1.5) and one['low'] is None
    with pytest.raises(ValueError, match='as many runs'):
        pair_statistics([1.0, 2.0], [1.0])


def batch(rng):
    """Return random transitions as the learner takes them (numpy, batch-first)."""
    return {'state': rng.normal(size=(B, STATE)).astype(np.float32),
            'observations': rng.normal(size=(B, N, OBS)).astype(np.float32),
            'actions': rng.integers(0, ACTIONS, (B, N)),
            'global_reward': rng.normal(size=B).astype(np.float32),
            'individual_rewards': rng.normal(size=(B, N)).astype(np.float32),
            'next_state': rng.normal(size=(B, STATE)).astype(np.float32),
            'next_observations': rng.normal(size=(B, N, OBS)).astype(np.float32),
            'next_action_mask': rng.random((B, N, ACTIONS)) < 0.8,
            'terminated': rng.random(B) < 0.1}


def test_for_each_adam_and_the_shared_norms_give_the_loops_bits():
    """The default learner's updates equal those of per-tensor Adam, bit for bit."""
    config = LearnerConfig(actor_hidden=(8, 8), critic_hidden=(8,), target_update_every=16)
    fast, loop = (CTDELearner(config, N, OBS, STATE, ACTIONS, seed=4) for _ in range(2))
    loop.actor_optimizer = torch.optim.Adam(loop.actors.parameters(), lr=config.actor_lr,
                                            foreach=False)
    loop.critic_optimizer = torch.optim.Adam(loop.critic.parameters(), lr=config.critic_lr,
                                             foreach=False)
    rng = np.random.default_rng(0)
    for step in range(6):
        data = batch(rng)
        for learner in (fast, loop):
            learner.observe(data['next_state'], data['next_observations'])
        results = [learner.update(data, np.linspace(0.5, 1.0, B), env_steps=16 * step)
                   for learner in (fast, loop)]
        np.testing.assert_array_equal(results[0]['td_errors'], results[1]['td_errors'])
        assert results[0]['critic_loss'] == results[1]['critic_loss']
    for mine, theirs in ((fast.actors, loop.actors), (fast.target_critic, loop.target_critic)):
        for (name, a), b in zip(mine.state_dict().items(), theirs.state_dict().values()):
            assert torch.equal(a, b), name


def test_fused_adam_stays_fused_after_a_resume():
    """A checkpoint's optimizer groups do not switch the implementation it was loaded into."""
    plain = CTDELearner(LearnerConfig(actor_hidden=(4,), critic_hidden=(4,)), N, OBS, STATE,
                        ACTIONS)
    fused = CTDELearner(LearnerConfig(actor_hidden=(4,), critic_hidden=(4,), fused_adam=True),
                        N, OBS, STATE, ACTIONS)
    fused.load_state_dict(plain.state_dict())
    assert all(group['fused'] for group in fused.actor_optimizer.param_groups)
    rng = np.random.default_rng(1)
    assert not fused.update(batch(rng), np.ones(B))['skipped']


def test_normalisation_follows_every_change_of_the_statistics():
    """The cached mean and scale are recomputed after update, copy_ and load_state_dict."""
    norm = RunningNorm((N, OBS))
    x = torch.randn(B, N, OBS)

    def by_hand():
        scale = torch.sqrt(norm.var + 1e-8).float()
        return ((x - norm.mean.float()) / scale).clamp(-10, 10)
    assert torch.equal(norm.normalize(x), by_hand())
    norm.update(torch.randn(7, N, OBS) * 3 + 1)
    assert torch.equal(norm.normalize(x), by_hand())
    norm.var.copy_(torch.full_like(norm.var, 4.0))
    assert torch.equal(norm.normalize(x), by_hand())
    other = RunningNorm((N, OBS))
    other.update(torch.randn(5, N, OBS))
    norm.load_state_dict(other.state_dict())
    assert torch.equal(norm.normalize(x), by_hand())


@pytest.mark.skipif(torch.cuda.is_available(), reason='CUDA is there')
def test_device_cuda_without_cuda_is_one_line_before_anything_is_written(tmp_path, capsys):
    """uav_train --device cuda on a machine without CUDA: one line, no run folder."""
    assert uav_train.main(['--device', 'cuda', '--run-dir', str(tmp_path / 'run')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ['uav_train: error: training.device is cuda but no CUDA device is available']
    assert not (tmp_path / 'run').exists()


def test_bad_thread_counts_are_one_line(tmp_path, capsys, monkeypatch):
    """A negative count is a config error; one torch refuses names itself and the cause."""
    run = tmp_path / 'run'
    assert uav_train.main(['--set', 'training.torch_threads=-1', '--run-dir', str(run)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        'uav_train: error: training.torch_threads: must be >= 0 (0: torch chooses)']

    def refuse(count):
        raise RuntimeError('set_num_threads: the pool is already running')
    monkeypatch.setattr(torch, 'set_num_threads', refuse)
    count = torch.get_num_threads() + 1
    assert uav_train.main(['--set', f'training.torch_threads={count}',
                           '--run-dir', str(run)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f'uav_train: error: training.torch_threads={count} cannot be set: '
        'set_num_threads: the pool is already running']
    assert not run.exists()
    training.set_torch_threads(0)  # 0 leaves torch's choice: nothing is called


def test_the_critics_half_on_its_own_thread_gives_the_same_bits():
    """update_threads = 2 runs the critic's half beside the actors': the same updates."""
    config = LearnerConfig(actor_hidden=(8, 8), critic_hidden=(8,), target_update_every=16,
                           advantage_weight=0.5)
    joint, split = (CTDELearner(config, N, OBS, STATE, ACTIONS, seed=5) for _ in range(2))
    split.update_threads = 2
    rng = np.random.default_rng(2)
    for step in range(6):
        data = batch(rng)
        for learner in (joint, split):
            learner.observe(data['next_state'], data['next_observations'])
        results = [learner.update(data, np.linspace(0.5, 1.0, B), env_steps=16 * step)
                   for learner in (joint, split)]
        np.testing.assert_array_equal(results[0]['td_errors'], results[1]['td_errors'])
        for key in ('critic_loss', 'actor_loss', 'value', 'advantage', 'q_abs'):
            assert results[0][key] == results[1][key], key
    for mine, theirs in ((joint.actors, split.actors), (joint.critic, split.critic),
                         (joint.target_actors, split.target_actors)):
        for (name, a), b in zip(mine.state_dict().items(), theirs.state_dict().values()):
            assert torch.equal(a, b), name
    bad = batch(rng)
    bad['global_reward'][0] = np.nan
    assert split.update(bad, np.ones(B))['skipped'] and split.skipped_batches == 1
