"""The CTDE update, checked against a tiny example computed by hand."""

import numpy as np
import pytest
import torch
from uav_common.learner_config import LearnerConfig
from uav_trainer.learner import CTDELearner, polyak
from uav_trainer.q_network import epsilon_greedy, masked_argmax

N, OBS, STATE, ACTIONS, B = 2, 3, 4, 5, 2


def constant_networks(learner, critic_value, target_value, actor_bias, target_bias):
    """Zero every weight so V = critic_value, V' = target_value, Q_i = actor_bias[i], ..."""
    with torch.no_grad():
        for critic, value in ((learner.critic, critic_value),
                              (learner.target_critic, target_value)):
            for p in critic.parameters():
                p.zero_()
            critic.net[-1].bias.fill_(value)
        for actors, bias in ((learner.actors, actor_bias), (learner.target_actors, target_bias)):
            for w in actors.weights:
                w.zero_()
            for b in actors.biases:
                b.zero_()
            if actors.dueling:  # advantages = the row, V = its mean: Q = V + A - mean(A) = row
                bias = [row + [sum(row) / len(row)] for row in bias]
            actors.biases[-1][:, 0, :] = torch.tensor(bias, dtype=torch.float32)


def batch(terminated=(False, True), mask_best=False):
    """Two transitions of two agents; agent 0's best next action may be masked."""
    mask = torch.ones(B, N, ACTIONS, dtype=torch.bool)
    if mask_best:
        mask[:, 0, 3] = False
    return {
        'state': torch.zeros(B, STATE), 'observations': torch.zeros(B, N, OBS),
        'actions': torch.tensor([[0, 1], [2, 4]]),
        'global_reward': torch.tensor([1.0, -2.0]),
        'individual_rewards': torch.tensor([[0.5, 0.25], [1.0, -1.0]]),
        'next_state': torch.zeros(B, STATE), 'next_observations': torch.zeros(B, N, OBS),
        'next_action_mask': mask, 'terminated': torch.tensor(terminated),
    }


ONLINE = [[0.0, 1.0, 2.0, 9.0, 3.0], [5.0, 0.0, 0.0, 0.0, 1.0]]
TARGET = [[7.0, 0.0, 0.0, 4.0, 6.0], [2.0, 8.0, 0.0, 0.0, 0.0]]


@pytest.mark.parametrize('dueling', [False, True])
@pytest.mark.parametrize('mask_best', [False, True])
def test_targets_by_hand(mask_best, dueling):
    """y_v = R + g V'(s'), A = y_v - V(s), a* from the online Q, y_q from the target Q."""
    config = LearnerConfig(gamma=0.9, advantage_weight=0.5, actor_hidden=(4,),
                           critic_hidden=(4,), dueling=dueling)
    learner = CTDELearner(config, N, OBS, STATE, ACTIONS)
    constant_networks(learner, 0.25, 2.0, ONLINE, TARGET)
    target = learner.targets(batch(mask_best=mask_best))
    # world 0 bootstraps: y_v = 1 + 0.9 * 2; world 1 is terminated: y_v = -2.
    np.testing.assert_allclose(target['y_v'], [2.8, -2.0])
    np.testing.assert_allclose(target['advantage'], [2.55, -2.25])
    # Double DQN: the online net picks a* (agent 0: action 3, or 4 when 3 is masked; agent
    # 1: action 0); the target net scores it (4 or 6 for agent 0, 2 for agent 1).
    best0 = 4 if mask_best else 3
    assert target['next_action'].tolist() == [[best0, best0], [0, 0]]
    q0 = TARGET[0][best0]
    expected = [[0.5 + 0.5 * 2.55 + 0.9 * q0, 1.0 + 0.5 * -2.25],
                [0.25 + 0.5 * 2.55 + 0.9 * 2.0, -1.0 + 0.5 * -2.25]]
    np.testing.assert_allclose(target['y_q'], expected, rtol=1e-6)


@pytest.mark.parametrize('dueling', [False, True])
def test_losses_are_is_weighted_huber(dueling):
    """Critic loss = mean(w * Huber(y_v - V)); actor loss = sum_i mean(w * Huber(...))."""
    config = LearnerConfig(gamma=0.9, advantage_weight=0.5, actor_hidden=(4,),
                           critic_hidden=(4,), huber_delta=1.0, max_grad_norm=0.0,
                           dueling=dueling)
    learner = CTDELearner(config, N, OBS, STATE, ACTIONS)
    constant_networks(learner, 0.25, 2.0, ONLINE, TARGET)
    weights = np.array([1.0, 0.5])
    result = learner.update(batch(), weights)

    def huber(x):
        return np.where(np.abs(x) <= 1, 0.5 * x * x, np.abs(x) - 0.5)
    critic_errors = np.array([2.8, -2.0]) - 0.25
    assert result['critic_loss'] == pytest.approx(np.mean(weights * huber(critic_errors)))
    y_q = np.array([[0.5 + 1.275 + 0.9 * 4.0, 1.0 - 1.125],
                    [0.25 + 1.275 + 0.9 * 2.0, -1.0 - 1.125]])
    q_taken = np.array([[ONLINE[0][0], ONLINE[0][2]], [ONLINE[1][1], ONLINE[1][4]]])
    agent_losses = (weights * huber(y_q - q_taken)).mean(axis=1)
    np.testing.assert_allclose(result['agent_losses'], agent_losses, rtol=1e-6)
    assert result['actor_loss'] == pytest.approx(agent_losses.sum(), rel=1e-6)
    expected_td = 0.5 * (np.abs(critic_errors) + np.abs(y_q - q_taken).mean(axis=0))
    np.testing.assert_allclose(result['td_errors'], expected_td, rtol=1e-6)


def test_polyak_every_target_update_every_steps():
    """Polyak theta' <- tau theta + (1 - tau) theta', every target_update_every updates."""
    source, target = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    with torch.no_grad():
        for p in source.parameters():
            p.fill_(1.0)
        for p in target.parameters():
            p.fill_(0.0)
    polyak(target, source, 0.01)
    assert all(torch.allclose(p, torch.full_like(p, 0.01)) for p in target.parameters())
    config = LearnerConfig(target_update_every=3, tau=0.5, actor_hidden=(4,),
                           critic_hidden=(4,), target_update_clock='updates')
    learner = CTDELearner(config, N, OBS, STATE, ACTIONS)
    before = learner.target_critic.net[0].weight.clone()
    data = batch()
    data['state'] = torch.randn(B, STATE, generator=torch.Generator().manual_seed(3))
    for update in range(1, 4):
        learner.update(data, np.ones(B))
        changed = not torch.equal(before, learner.target_critic.net[0].weight)
        assert changed == (update == 3)
    assert learner.soft_updates == 1


@pytest.mark.parametrize('env_steps, soft_updates', [
    # (env steps at each update, Polyak steps done after each): every 200 env steps,
    # counted from the first update, however many worlds a tick has and however many
    # updates each tick pays.
    ((10_000, 10_016, 10_192, 10_208, 10_400), (0, 0, 0, 1, 2)),
    ((256, 256, 512, 512, 768), (0, 0, 1, 1, 2)),  # B = 256, 2 updates per tick
    ((0, 1_000, 1_000), (0, 5, 5)),  # a tick of 1,000 env steps owes 5 at once
])
def test_target_clock_counts_env_steps(env_steps, soft_updates):
    """With the env-step clock, Polyak steps follow env steps, not updates."""
    config = LearnerConfig(target_update_every=200, actor_hidden=(4,), critic_hidden=(4,))
    learner = CTDELearner(config, N, OBS, STATE, ACTIONS)
    done = []
    for steps in env_steps:
        learner.update(batch(), np.ones(B), env_steps=steps)
        done.append(learner.soft_updates)
    assert tuple(done) == soft_updates


def test_non_finite_batch_is_skipped():
    """A NaN reward: no step is taken, nothing changes, the skip is counted."""
    learner = CTDELearner(LearnerConfig(actor_hidden=(4,), critic_hidden=(4,)),
                          N, OBS, STATE, ACTIONS)
    before = {k: v.clone() for k, v in learner.actors.state_dict().items()}
    critic_before = {k: v.clone() for k, v in learner.critic.state_dict().items()}
    bad = batch()
    bad['global_reward'] = torch.tensor([np.nan, 1.0])
    result = learner.update(bad, np.ones(B))
    assert result['skipped'] and learner.skipped_batches == 1 and learner.updates == 0
    for k, v in learner.actors.state_dict().items():
        assert torch.equal(v, before[k])
    for k, v in learner.critic.state_dict().items():
        assert torch.equal(v, critic_before[k])
    assert not learner.update(batch(), np.ones(B))['skipped']


@pytest.mark.parametrize('epsilon', [0.0, 0.5, 1.0])
def test_masked_actions_are_never_chosen(epsilon):
    """Greedy and epsilon-greedy pick only allowed actions, whatever the Q-values."""
    generator = torch.Generator().manual_seed(0)
    q = torch.randn(4000, 21, generator=generator) * 10
    mask = torch.rand(4000, 21, generator=generator) < 0.3
    mask[:, 0] = True
    actions = epsilon_greedy(q, mask, epsilon, generator)
    assert mask.gather(1, actions[:, None]).all()
    if epsilon == 0.0:
        torch.testing.assert_close(actions, masked_argmax(q, mask))
    if epsilon == 1.0:  # uniform over the allowed actions of each row
        counts = torch.bincount(actions, minlength=21).float()
        expected = (mask.float() / mask.sum(1, keepdim=True)).sum(0)
        assert torch.allclose(counts, expected, rtol=0.15, atol=15)


def test_teacher_term_by_hand():
    """J_E = max_a [Q(o, a) + margin [a != a_E]] - Q(o, a_E), mean over rows, sum over agents."""
    config = LearnerConfig(gamma=0.9, actor_hidden=(4,), critic_hidden=(4,),
                           teacher='safe_greedy', teacher_margin=0.8)
    learner = CTDELearner(config, N, OBS, STATE, ACTIONS)
    constant_networks(learner, 0.25, 2.0, ONLINE, TARGET)
    data = batch()
    data['teacher_actions'] = torch.tensor([[3, 0], [1, 4]])  # (B, N)
    result = learner.update(data, np.ones(B), teacher_weight=1.0)
    # agent 0 (Q = 0 1 2 9 3): a_E = 3 is the best by more than the margin (0); a_E = 1
    # loses to 9 + 0.8 (8.8). Agent 1 (5 0 0 0 1): a_E = 0 (0); a_E = 4: 5.8 - 1 = 4.8.
    assert result['teacher_loss'] == pytest.approx((0 + 8.8) / 2 + (0 + 4.8) / 2)
    assert result['teacher_agreement'] == pytest.approx(0.5)  # row 0 agrees, row 1 not
    assert result['actor_loss'] == pytest.approx(
        learner_without_teacher_loss(), rel=1e-6)  # the TD part alone, reported apart


def learner_without_teacher_loss():
    """Return the actor loss of the same update without a teacher (the TD part)."""
    config = LearnerConfig(gamma=0.9, actor_hidden=(4,), critic_hidden=(4,))
    learner = CTDELearner(config, N, OBS, STATE, ACTIONS)
    constant_networks(learner, 0.25, 2.0, ONLINE, TARGET)
    return learner.update(batch(), np.ones(B))['actor_loss']


def test_teacher_term_pulls_the_teachers_action_up_and_weight_zero_is_the_paper():
    """The margin term raises Q(o, a_E) over the rest; at weight 0 the update is the paper's."""
    def run(teacher_weight, teacher='safe_greedy', steps=200):
        config = LearnerConfig(actor_hidden=(8,), critic_hidden=(4,), actor_lr=1e-2,
                               teacher=teacher)
        learner = CTDELearner(config, N, OBS, STATE, ACTIONS, seed=1)
        data = batch()
        data['observations'] = torch.randn(B, N, OBS, generator=torch.Generator().manual_seed(2))
        data['teacher_actions'] = torch.tensor([[1, 2], [4, 0]])
        for _ in range(steps):
            learner.update(data, np.ones(B), teacher_weight=teacher_weight)
        return learner

    paper = run(0.0, teacher='none')
    for a, b in zip(paper.actors.parameters(), run(0.0).actors.parameters()):
        assert torch.equal(a, b)
    taught = run(5.0).act(batch()['observations'] * 0 + torch.randn(
        B, N, OBS, generator=torch.Generator().manual_seed(2)))
    assert taught.argmax(-1).tolist() == [[1, 2], [4, 0]]


def test_no_critic_leaves_it_untrained_and_ranks_by_the_actors_errors():
    """learner.critic 'none': the critic never moves; priorities are the actors' |TD|."""
    from uav_common.params import ConfigError
    with pytest.raises(ConfigError, match="'none' needs learner.advantage_weight 0"):
        LearnerConfig(critic='none', advantage_weight=0.5)
    config = LearnerConfig(gamma=0.9, advantage_weight=0.0, critic='none', actor_hidden=(4,),
                           critic_hidden=(4,), huber_delta=1.0, max_grad_norm=0.0)
    learner = CTDELearner(config, N, OBS, STATE, ACTIONS)
    constant_networks(learner, 0.25, 2.0, ONLINE, TARGET)
    before = {k: v.clone() for k, v in learner.critic.state_dict().items()}
    actors_before = [w.detach().clone() for w in learner.actors.parameters()]
    result = learner.update(batch(), np.array([1.0, 0.5]))
    for name, value in learner.critic.state_dict().items():
        if not name.startswith('state_norm'):  # the normalizer's statistics still count
            assert torch.equal(value, before[name]), name
    after = list(learner.actors.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(actors_before, after))
    y_q = np.array([[0.5 + 0.9 * 4.0, 1.0], [0.25 + 0.9 * 2.0, -1.0]])
    q_taken = np.array([[ONLINE[0][0], ONLINE[0][2]], [ONLINE[1][1], ONLINE[1][4]]])
    np.testing.assert_allclose(result['td_errors'], np.abs(y_q - q_taken).mean(axis=0),
                               rtol=1e-6)
