"""The one learning path: update-to-data ratio, target clock, reward terms, curriculum."""

import math

import numpy as np
import pytest
import torch
from uav_common.curriculum_config import CurriculumConfig
from uav_common.learner_config import LearnerConfig
from uav_common.registry import resolve_sections
from uav_common.reward_terms import WEIGHT_NAMES
from uav_common.reward_terms import weighted_rewards
from uav_common.train_config import TrainConfig
from uav_common.world_config import WorldConfig
from uav_trainer.bag_training import TransitionTrainer
from uav_trainer.curriculum import HomeostaticController
from uav_trainer.learning import LearningCore
from uav_trainer.training import Trainer

pytestmark = pytest.mark.slow

WORLD = WorldConfig()
INITIAL = {k: getattr(WORLD, k) for k in WEIGHT_NAMES}


def synthetic_batch(rng, worlds, world=WORLD):
    """Return one tick of random transitions of ``worlds`` worlds."""
    n, o, s, a = world.num_uavs, world.obs_dim, world.state_dim, world.num_actions
    return {'state': rng.normal(size=(worlds, s)).astype(np.float32),
            'observations': rng.normal(size=(worlds, n, o)).astype(np.float32),
            'actions': rng.integers(0, a, (worlds, n)),
            'global_terms': rng.random((worlds, 4)).astype(np.float32),
            'individual_terms': rng.random((worlds, n, 3)).astype(np.float32),
            'next_state': rng.normal(size=(worlds, s)).astype(np.float32),
            'next_observations': rng.normal(size=(worlds, n, o)).astype(np.float32),
            'next_action_mask': np.ones((worlds, n, a), dtype=bool),
            'terminated': np.zeros(worlds, dtype=bool)}


def small_core(budget, worlds, ratio, learning_starts=0, clock='env_steps', every=200,
               curriculum=None):
    """Return a LearningCore with tiny networks."""
    learner = LearnerConfig(batch_size=8, actor_hidden=(4,), critic_hidden=(4,),
                            target_update_every=every, target_update_clock=clock)
    train = TrainConfig(total_env_steps=budget, num_worlds=worlds, buffer_size=4096,
                        update_to_data_ratio=ratio, learning_starts=learning_starts)
    return LearningCore(WORLD, learner, train, curriculum or CurriculumConfig(enabled=False))


@pytest.mark.parametrize('worlds, ratio, learning_starts, updates, soft_updates', [
    # 3,072 env steps: updates = ratio x (env steps once learning runs); Polyak steps
    # every 64 env steps counted from the first update, for any B and ratio.
    (16, 1 / 16, 0, 192, 48),
    (64, 1 / 16, 0, 192, 47),  # the first update comes at 64 env steps
    (16, 1 / 8, 0, 384, 48),
    (256, 1 / 16, 0, 192, 44),  # the first update comes at 256
    (16, 1 / 16, 512, 161, 40),  # learning starts with the tick that reaches 512
])
def test_updates_and_soft_updates_follow_env_steps(worlds, ratio, learning_starts, updates,
                                                   soft_updates):
    """The update count follows the ratio and the target clock env steps, whatever B is."""
    rng = np.random.default_rng(0)
    budget = 3072
    core = small_core(budget, worlds, ratio, learning_starts, every=64)
    while core.env_steps < budget:
        core.add(synthetic_batch(rng, worlds))
        core.learn_owed()
    assert core.learner.updates == updates
    assert core.learner.soft_updates == soft_updates


def test_the_literal_clock_counts_updates():
    """target_update_clock: updates keeps the old reading (every N learner updates)."""
    rng = np.random.default_rng(0)
    core = small_core(3072, 16, 1 / 8, clock='updates', every=64)
    while core.env_steps < 3072:
        core.add(synthetic_batch(rng, 16))
        core.learn_owed()
    assert core.learner.updates == 384 and core.learner.soft_updates == 6


def test_stored_terms_are_weighted_when_sampled():
    """Changing the weights re-weights every stored transition: no stale rewards."""
    rng = np.random.default_rng(1)
    core = small_core(1000, 4, 1.0)
    core.add(synthetic_batch(rng, 4))
    seen = []
    sample, update = core.replay.sample, core.learner.update_tensors

    def sample_spy(size, beta):
        drawn = sample(size, beta)
        seen.append({'indices': drawn.indices})
        return drawn

    def update_spy(batch, weights, env_steps=None, **kwargs):
        seen[-1].update(R=batch['global_reward'].copy(), r=batch['individual_rewards'].copy())
        return update(batch, weights, env_steps, **kwargs)
    core.replay.sample, core.learner.update_tensors = sample_spy, update_spy
    core.learn_one()
    changed = dict(INITIAL, w_thr=3.0, w_col=0.5, alpha_thr=2.0, alpha_col=0.25)
    core.curriculum.weights = lambda: changed
    core.learn_one()
    storage = core.replay.storage
    for drawn, weights in zip(seen, (INITIAL, changed)):
        at = drawn['indices']
        reward, individual = weighted_rewards(storage['global_terms'][at],
                                              storage['individual_terms'][at], weights)
        np.testing.assert_array_equal(drawn['R'], reward)
        np.testing.assert_array_equal(drawn['r'], individual)
    assert storage['global_terms'].shape[1:] == (4,)


def test_world_rewards_are_the_weighted_terms():
    """R_t and r_i of a world step equal weighted_rewards of its terms (one formula)."""
    from uav_relay_sim.world import RelayWorld
    for credit in ('relay', 'marginal'):
        world = RelayWorld(WorldConfig(credit=credit), 8)
        world.reset(3)
        step = world.step(np.random.default_rng(0).integers(0, 21, (8, 5)))
        reward, individual = weighted_rewards(step.info['global_terms'],
                                              step.info['individual_terms'], INITIAL)
        np.testing.assert_array_equal(reward, step.global_reward)
        np.testing.assert_array_equal(individual, step.individual_rewards)
        np.testing.assert_allclose(step.info['global_terms'][:, 0],
                                   step.info['throughput_mbps'])


@pytest.mark.parametrize('capacity', [WorldConfig().max_pairs_per_uav, 1])
def test_marginal_credit_is_the_team_loss_without_the_uav(capacity):
    """credit: marginal = team throughput minus the team's throughput with that UAV gone."""
    from uav_relay_sim.world import RelayWorld
    config = WorldConfig(credit='marginal', max_pairs_per_uav=capacity)
    world = RelayWorld(config, 4)
    world.reset(5)
    step = world.step(np.full((4, 5), 20))
    credit = step.info['individual_terms'][..., 0]
    for i in range(5):
        # The same step with UAV i's battery empty: it relays nothing.
        alone = RelayWorld(config, 4)
        alone.reset(5)
        state = alone.state_dict()
        state['uav'][3, i] = 0.0
        alone.load_state_dict(state)
        without = alone.step(np.full((4, 5), 20)).info['throughput_mbps']
        np.testing.assert_allclose(credit[:, i], step.info['throughput_mbps'] - without,
                                   atol=1e-9)


@pytest.mark.parametrize('capacity', [WorldConfig().max_pairs_per_uav, 1])
def test_fused_counterfactuals_equal_one_radio_call_per_uav_bit_for_bit(capacity):
    """The N "UAV i silent" radios in one call over N batch copies == N calls, exactly."""
    from uav_relay_sim.world import RelayWorld
    world = RelayWorld(WorldConfig(credit='marginal', max_pairs_per_uav=capacity), 7,
                       kernel='numpy')
    world.reset(11)
    backend = world.backend  # world_numpy.NumpyBackend
    rng = np.random.default_rng(2)
    for _ in range(30):
        world.step(rng.integers(0, 21, (7, 5)))
        alive = backend._alive
        team = backend.radio(alive, alive.any(axis=0))['throughput_mbps']
        one_by_one = []
        for i in range(5):
            without = alive.copy()
            without[i] = False
            one_by_one.append(team - backend.radio(without, without.any(axis=0))[
                'throughput_mbps'])
        assert np.array_equal(backend.marginal_throughput(alive, team), np.stack(one_by_one))


def test_curriculum_shifts_to_performance_once_safe_and_back_only_above_the_set_point():
    """A synthetic P_col trace: safe -> weights move to throughput; risky -> back."""
    config = CurriculumConfig(enable_fraction=0.5, gain=5.0, set_point_margin=1.25)
    controller = HomeostaticController(config, INITIAL, total_steps=2000)
    for step in range(1000):  # before the start: nothing moves, the P_col level is 0.2
        weights = controller.update(step, 0.2)
    assert weights == controller.initial
    weights = controller.update(1000, 0.2)
    assert controller.set_point() == pytest.approx(1.25 * controller.ema)
    for step in range(1001, 1400):  # as safe as before the start: performance
        weights = controller.update(step, 0.2)
    assert weights['w_thr'] > INITIAL['w_thr'] and weights['w_col'] < INITIAL['w_col']
    assert weights['alpha_thr'] > INITIAL['alpha_thr']
    assert weights['alpha_col'] < INITIAL['alpha_col']
    peak = weights['w_thr']
    for step in range(1400, 1500):  # a little riskier, still below the set point
        weights = controller.update(step, 0.24)
    assert weights['w_thr'] >= peak
    for step in range(1500, 2000):  # well above the set point: back toward safety
        weights = controller.update(step, 0.6)
    assert weights['w_thr'] < peak and weights['w_col'] > INITIAL['w_col'] / 4


def test_fixed_set_point_keeps_the_old_rule():
    """set_point_mode: fixed uses the configured value from the start."""
    config = CurriculumConfig(enable_fraction=0.0, set_point_mode='fixed', set_point=0.1,
                              gain=5.0)
    controller = HomeostaticController(config, INITIAL, total_steps=100)
    for step in range(100):
        weights = controller.update(step, 0.3)
    assert controller.set_point() == 0.1 and weights['w_col'] > INITIAL['w_col']


TINY = ['training.total_env_steps=640', 'training.num_worlds=8',
        'training.learning_starts=96', 'training.buffer_size=2000',
        'training.log_every=160', 'training.eval_every=320', 'training.eval_episodes=2',
        'training.checkpoint_every=320', 'learner.batch_size=32',
        'learner.actor_hidden=[16]', 'learner.critic_hidden=[16]',
        'learner.target_update_every=40', 'world.episode_length=20',
        'curriculum.enable_fraction=0.5', 'curriculum.gain=50.0',
        'training.update_to_data_ratio=0.25']


def train_recording(sections, run_dir):
    """Run in-process training; return the trainer and a copy of every tick it learned from."""
    trainer, recorded = Trainer(sections, run_dir), []
    add = trainer.core.add

    def record(batch):
        recorded.append({k: np.array(v, copy=True) for k, v in batch.items()})
        add(batch)
    trainer.core.add = record
    trainer.run()
    return trainer, recorded


def test_in_process_and_transition_trainers_share_one_path(tmp_path):
    """The same transitions give the same updates in uav_train and in the offline trainer."""
    sections = resolve_sections([], TINY)
    online, recorded = train_recording(sections, tmp_path / 'online')
    offline = TransitionTrainer(sections, tmp_path / 'offline', iter(recorded))
    offline.run()
    assert online.learner.updates == offline.learner.updates == 138  # (640 - 96 + 8) / 4
    assert online.learner.soft_updates == offline.learner.soft_updates > 0
    assert online.curriculum.weights() == offline.curriculum.weights()
    assert online.curriculum.weights() != online.curriculum.initial
    for (name, a), b in zip(online.learner.state_dict()['actors'].items(),
                            offline.learner.state_dict()['actors'].values()):
        assert torch.equal(a, b), name
    for a, b in zip(online.learner.critic.parameters(), offline.learner.critic.parameters()):
        assert torch.equal(a, b)


def test_metrics_log_value_calibration_and_soft_updates(tmp_path):
    """metrics.csv carries V(s_0), the Monte-Carlo return, their ratio and the Polyak count."""
    import csv
    trainer = Trainer(resolve_sections([], TINY), tmp_path / 'run')
    trainer.run()
    rows = list(csv.DictReader(open(tmp_path / 'run' / 'metrics.csv')))
    last = rows[-1]
    assert int(last['train/soft_updates']) == trainer.learner.soft_updates > 0
    value, mc = float(last['eval/value_s0']), float(last['eval/mc_return'])
    assert math.isfinite(value) and mc > 0
    assert float(last['eval/value_calibration']) == pytest.approx(value / mc)
    assert float(last['train/q_abs']) > 0


def test_a_single_uav_learns_to_beat_random(tmp_path):
    """A short run on one UAV and one pair: the greedy policy clearly beats random."""
    from uav_agent.baselines import make_baseline
    from uav_relay_sim.evaluation import evaluate
    sets = ['world.num_uavs=1', 'world.num_pairs=1', 'world.obs_num_users=2',
            'training.total_env_steps=12000', 'training.num_worlds=16',
            'training.learning_starts=1000', 'training.update_to_data_ratio=0.125',
            'training.epsilon_fraction=0.4', 'training.eval_every=100000',
            'training.eval_episodes=16', 'training.log_every=4000', 'learner.batch_size=64',
            'learner.actor_hidden=[32,32]', 'learner.critic_hidden=[32,32]',
            'learner.target_update_every=50', 'learner.tau=0.05',
            'world.episode_length=50', 'curriculum.enabled=false']
    sections = resolve_sections([], sets)
    trainer = Trainer(sections, tmp_path / 'run')
    trainer.run()
    greedy = trainer.evaluate_greedy()['throughput_mbps']['mean']
    _, random = evaluate(make_baseline('random', sections['world'], seed=0),
                         sections['world'], 16, sections['training'].eval_seed)
    assert greedy > 1.5 * random['throughput_mbps']['mean'], (greedy, random)


def reference_n_step(ticks, n, gamma):
    """Fold each world's steps into n-step transitions one world and one step at a time."""
    worlds = len(ticks[0]['terminated'])
    out = []
    for b in range(worlds):
        episode = []
        for t, tick in enumerate(ticks):
            episode.append(t)
            done = tick['terminated'][b] or tick['truncated'][b]
            starts = [episode[0]] if len(episode) == n else []
            if done:
                starts = episode[-n:] if len(episode) >= n else episode
            for start in starts:
                window = list(range(start, t + 1))
                terms = sum(gamma ** k * ticks[s]['global_terms'][b].astype(np.float64)
                            for k, s in enumerate(window))
                out.append({'world': b, 'start': start, 'end': t, 'global_terms': terms,
                            'discount': gamma ** len(window),
                            'terminated': bool(tick['terminated'][b])})
            if len(episode) == n:
                episode.pop(0)
            if done:
                episode = []
    return out


@pytest.mark.parametrize('n', [1, 2, 4])
def test_n_step_windows_fold_each_episode_and_never_cross_its_end(n):
    """Against a step-by-step reference: every step starts exactly one window, ends cut."""
    from uav_trainer.n_step import NStepAssembler
    rng = np.random.default_rng(n)
    ticks = []
    for t in range(40):
        tick = synthetic_batch(rng, 5)
        tick['state'][:, 0] = t  # the step a row starts at, to find it again
        tick['next_state'][:, 0] = t
        tick['terminated'] = rng.random(5) < 0.08
        tick['truncated'] = ~tick['terminated'] & (rng.random(5) < 0.08)
        ticks.append(tick)
    assembler, got = NStepAssembler(n, 0.9), []
    for index, tick in enumerate(ticks):
        if index == 20:  # a checkpoint in the middle: the open windows go with it
            state = assembler.state_dict()
            assembler = NStepAssembler(n, 0.9)
            assembler.load_state_dict(state)
        got.append(assembler.add(tick))
    rows = {k: np.concatenate([g[k] for g in got]) for k in got[0]}
    expected = reference_n_step(ticks, n, 0.9)
    assert len(rows['terminated']) == len(expected) > 0
    key = sorted(zip(rows['state'][:, 0].astype(int), rows['next_state'][:, 0].astype(int),
                     range(len(rows['terminated']))))
    reference = sorted(expected, key=lambda r: (r['start'], r['end'], r['world']))
    for (start, end, row), ref in zip(key, reference):
        assert (start, end) == (ref['start'], ref['end'])
        np.testing.assert_allclose(rows['global_terms'][row], ref['global_terms'], rtol=1e-6)
        assert rows['discount'][row] == np.float32(ref['discount'])
        assert rows['terminated'][row] == ref['terminated']
    # Every step of every world started one window, except the last n - 1 of open episodes.
    open_steps = sum(min(int(c), n - 1) for c in assembler.count)
    assert len(expected) == 40 * 5 - open_steps


def test_n_step_targets_bootstrap_with_each_transitions_discount(tmp_path):
    """learner.n_step = 3: gamma^m in the targets; the offline path learns the same."""
    sections = resolve_sections([], TINY + ['learner.n_step=3'])
    online, recorded = train_recording(sections, tmp_path / 'online')
    discounts = online.replay.storage['discount'][:len(online.replay)]
    gamma = sections['learner'].gamma
    assert set(discounts.tolist()) <= {float(np.float32(gamma ** m)) for m in (1, 2, 3)}
    assert (discounts == np.float32(gamma ** 3)).mean() > 0.7  # most windows are whole
    offline = TransitionTrainer(sections, tmp_path / 'offline', iter(recorded))
    offline.run()
    for a, b in zip(online.learner.critic.parameters(), offline.learner.critic.parameters()):
        assert torch.equal(a, b)
    learner = online.learner
    batch = {k: torch.as_tensor(v[:4]) for k, v in online.replay.storage.items()}
    global_reward, individual = weighted_rewards(batch.pop('global_terms').numpy(),
                                                 batch.pop('individual_terms').numpy(),
                                                 online.core.reward_weights())
    batch['global_reward'] = torch.as_tensor(global_reward)
    batch['individual_rewards'] = torch.as_tensor(individual)
    target = learner.targets(batch)
    with torch.no_grad():
        bootstrap = learner.target_critic(batch['next_state'])
    not_done = 1.0 - batch['terminated'].float()
    torch.testing.assert_close(target['y_v'], batch['global_reward']
                               + batch['discount'] * not_done * bootstrap)


def test_adding_queued_ticks_at_once_is_adding_them_one_by_one():
    """The trainer node's add_ticks: the same replay, counters and curriculum as add."""
    rng = np.random.default_rng(5)
    ticks = [synthetic_batch(rng, 4) for _ in range(30)]
    curriculum = CurriculumConfig(enabled=True, enable_fraction=0.0, gain=50.0)
    one, many = (small_core(120, 4, 1 / 16, learning_starts=40, curriculum=curriculum)
                 for _ in range(2))
    for tick in ticks:
        one.add(tick)
    many.add_ticks(ticks[:1])
    many.add_ticks(ticks[1:20])
    many.add_ticks(ticks[20:])
    for key, value in one.replay.storage.items():
        np.testing.assert_array_equal(value, many.replay.storage[key])
    assert (one.env_steps, one.learned_env_steps, one.owed) == (
        many.env_steps, many.learned_env_steps, many.owed) == (120, 84, 5)
    assert one.curriculum.weights() == many.curriculum.weights() != one.curriculum.initial
    for a, b in zip(one.learner.critic.buffers(), many.learner.critic.buffers()):
        torch.testing.assert_close(a, b)
    for a, b in zip(one.learner.actors.buffers(), many.learner.actors.buffers()):
        torch.testing.assert_close(a, b)


def test_a_teacher_needs_labels_and_its_weight_follows_the_budget():
    """No labels, no teacher (a clear error); the weight moves linearly, then holds."""
    learner = LearnerConfig(batch_size=8, actor_hidden=(4,), critic_hidden=(4,),
                            teacher='safe_greedy', teacher_weight=2.0,
                            teacher_weight_end=0.5, teacher_fraction=0.25)
    train = TrainConfig(total_env_steps=4096, num_worlds=16, buffer_size=4096,
                        learning_starts=0)
    with pytest.raises(ValueError, match='no teacher labels: only in-process'):
        LearningCore(WORLD, learner, train, CurriculumConfig(enabled=False))
    core = LearningCore(WORLD, learner, train, CurriculumConfig(enabled=False),
                        teacher_labels=True)
    rng = np.random.default_rng(0)
    weights = {}
    while core.env_steps < 4096:
        weights[core.env_steps] = core.teacher_weight_now()
        tick = synthetic_batch(rng, 16)
        tick['teacher_actions'] = rng.integers(0, WORLD.num_actions, (16, WORLD.num_uavs))
        core.add(tick)
        core.learn_owed()
    assert weights[0] == 2.0 and weights[512] == pytest.approx(1.25)
    assert weights[1024] == weights[4080] == 0.5
    stats, _ = core.take_window()
    assert 0 <= stats['train/teacher_agreement'] <= 1 and stats['losses/teacher'] > 0
    assert core.replay.state_dict()  # the labels are part of what a checkpoint keeps
    with pytest.raises(KeyError):
        core.add(synthetic_batch(rng, 16))  # a tick without labels is refused


def test_bad_teacher_settings_name_the_field():
    """An unknown teacher or one combined with n-step targets is a ConfigError."""
    from uav_common.params import ConfigError
    with pytest.raises(ConfigError, match='teacher.*fixed_pair'):
        LearnerConfig(teacher='planer')
    assert LearnerConfig(teacher='fixed_pair').teacher == 'fixed_pair'  # any heuristic
    with pytest.raises(ConfigError, match='n_step'):
        LearnerConfig(teacher='safe_greedy', n_step=3)
    with pytest.raises(ConfigError, match='teacher_fraction'):
        LearnerConfig(teacher_fraction=0.0)
