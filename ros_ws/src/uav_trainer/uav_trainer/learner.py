"""
The CTDE learner of the paper (Section III-B): advantage-informed Double-DQN actors.

For a prioritized minibatch of transitions (s, {o_i}, {a_i}, R, {r_i}, s', {o'_i}, done):

* critic target   y_v = R + gamma V_phi'(s')                  (IS-weighted Huber loss)
* advantage       A   = R + gamma V_phi'(s') - V_phi(s)
* Double DQN      a*  = argmax_a Q_theta_i(o'_i, a) over the actions allowed at s'
* actor target    y_q = r_i + lambda A + gamma Q_theta'_i(o'_i, a*) (IS-weighted Huber loss)
* targets         phi' <- tau phi + (1 - tau) phi', theta'_i likewise, every
                  ``target_update_every`` environment steps (the paper's table: "200 steps"
                  beside "1.2e6 total training steps"), whatever the number of worlds and the
                  update-to-data ratio; ``target_update_clock: updates`` counts learner
                  updates instead (the literal reading kept for ablation).

A terminated transition does not bootstrap (the gamma terms vanish); a truncated one does.
With ``n_step`` > 1 the transitions are n-step ones (``uav_trainer.n_step``): R and r_i
are discounted sums over up to n steps and gamma is each transition's own gamma^m.
With ``teacher`` labels (``learner.teacher``, not the paper's) the actors' loss adds
Hester et al.'s large-margin term on every transition, unweighted by the IS weights:
J_E = max_a [Q_theta_i(o_i, a) + margin [a != a_E,i]] - Q_theta_i(o_i, a_E,i), times the
teacher's weight now (``update``'s ``teacher_weight``). Priorities are the TD errors:
(|y_v - V(s)| + mean_i |y_q,i - Q_i(o_i, a_i)|) / 2. A batch
whose loss or gradients are not finite is skipped, counted, and never reaches the weights.
"""

import concurrent.futures
import copy

import torch
from torch.nn import functional
from uav_trainer.critic import Critic
from uav_trainer.q_network import masked_argmax, StackedQNetwork


STAT_NAMES = ('critic_loss', 'actor_loss', 'value', 'advantage', 'q_abs')
"""The scalar diagnostics of an update, in the order of ``update_tensors``'s ``stats``."""


def huber(error, delta):
    """Elementwise Huber loss of ``error`` with threshold ``delta``."""
    return functional.huber_loss(error, torch.zeros_like(error), reduction='none', delta=delta)


def adam(parameters, lr, fused=False):
    """
    Return Adam over ``parameters``: the for-each implementation, or the fused one.

    For-each gives the per-tensor loop's bits in fewer calls (0.68 against 0.86 ms for both
    optimizers of the released networks on one CPU thread); fused (``learner.fused_adam``)
    is the same update equal only to rounding, in 0.26 ms (``docs/learner_speed.md``).

    :raises ValueError: if fused is asked for where torch has no fused Adam.
    """
    parameters = list(parameters)
    if not fused:
        return torch.optim.Adam(parameters, lr=lr, foreach=True)
    try:
        return torch.optim.Adam(parameters, lr=lr, fused=True)
    except (RuntimeError, TypeError) as error:
        raise ValueError(f'learner.fused_adam: torch has no fused Adam here: {error}') from None


@torch.no_grad()
def polyak(target, source, tau):
    """Polyak step theta' <- tau theta + (1 - tau) theta' (buffers are copied)."""
    for t, s in zip(target.parameters(), source.parameters()):
        t.mul_(1.0 - tau).add_(s, alpha=tau)
    for t, s in zip(target.buffers(), source.buffers()):
        t.copy_(s)


class CTDELearner:
    """Critic, stacked actors, their targets and optimizers, and the update."""

    def __init__(self, config, num_agents, obs_dim, state_dim, num_actions, device='cpu',
                 seed=0):
        """
        Create the networks (initial weights from ``seed``) on ``device``.

        :param config: a LearnerConfig.
        """
        self.config = config
        self.device = torch.device(device)
        generator = torch.Generator().manual_seed(seed)
        torch.manual_seed(seed)  # nn.Linear of the critic draws from the global generator
        self.actors = StackedQNetwork(num_agents, obs_dim, num_actions, config.actor_hidden,
                                      generator=generator,
                                      dueling=config.dueling).to(self.device)
        self.critic = Critic(state_dim, config.critic_hidden).to(self.device)
        self.target_actors = copy.deepcopy(self.actors)
        self.target_critic = copy.deepcopy(self.critic)
        for network in (self.target_actors, self.target_critic):
            network.requires_grad_(False)
        self.actor_optimizer = adam(self.actors.parameters(), config.actor_lr,
                                    config.fused_adam)
        self.critic_optimizer = adam(self.critic.parameters(), config.critic_lr,
                                     config.fused_adam)
        self.updates = 0
        self.skipped_batches = 0
        self.soft_updates = 0
        self.clock = None  # env steps at the last update (for the env-step target clock)
        self.update_threads = 1  # 2: the critic's half of an update on a thread of its own
        self._pool = None

    def observe(self, states, observations):
        """
        Update the online normalisation statistics with newly collected data.

        :param states: ``(batch, state_dim)``.
        :param observations: ``(batch, N, obs_dim)``.
        """
        states = torch.as_tensor(states, device=self.device)
        observations = torch.as_tensor(observations, device=self.device)
        # The targets hold the same statistics: merged once, copied (the same bits).
        for online, target in ((self.critic.state_norm, self.target_critic.state_norm),
                               (self.actors.obs_norm, self.target_actors.obs_norm)):
            online.update(states if online is self.critic.state_norm else observations)
            for name in ('mean', 'var', 'count'):
                getattr(target, name).copy_(getattr(online, name))

    def targets(self, batch, value=None, next_q_online=None):
        """
        Compute y_v, A, a* and y_q for a batch of tensors (no gradients).

        :param batch: dict with ``state (B, S)``, ``observations (B, N, O)``,
            ``global_reward (B,)``, ``individual_rewards (B, N)``, ``next_state``,
            ``next_observations``, ``next_action_mask (B, N, A)`` and ``terminated (B,)``.
        :param value: V_phi(s) ``(B,)`` if already computed (it is detached here).
        :param next_q_online: Q_theta(o', .) ``(N, B, A)`` if already computed.
        :return: dict of ``y_v (B,)``, ``advantage (B,)``, ``next_action (N, B)``,
            ``y_q (N, B)``.
        """
        gamma = self.config.gamma
        with torch.no_grad():
            not_done = 1.0 - batch['terminated'].float()
            # gamma, or each n-step transition's own gamma^m (m <= n): 0 where terminated.
            discount = gamma * not_done if 'discount' not in batch else (
                batch['discount'] * not_done)
            bootstrap_v = self.target_critic(batch['next_state'])
            y_v = batch['global_reward'] + discount * bootstrap_v
            if value is None:
                value = self.critic(batch['state'])
            advantage = y_v - value.detach()
            next_obs = batch['next_observations'].transpose(0, 1)  # (N, B, O)
            next_mask = batch['next_action_mask'].transpose(0, 1)
            if next_q_online is None:
                next_q_online = self.actors(next_obs)
            next_action = masked_argmax(next_q_online.detach(), next_mask)  # (N, B)
            next_q = self.target_actors(next_obs).gather(-1, next_action[..., None])[..., 0]
            y_q = (batch['individual_rewards'].t() + self.config.advantage_weight * advantage
                   + discount * next_q)
        return {'y_v': y_v, 'advantage': advantage, 'next_action': next_action, 'y_q': y_q}

    def update(self, batch, weights, env_steps=None, teacher_weight=0.0):
        """
        One critic and one actor step on a minibatch, then the Polyak steps now due.

        :param batch: dict of tensors as in ``targets`` plus ``actions (B, N)`` int64, and
            ``teacher_actions (B, N)`` int64 when ``teacher_weight`` > 0.
        :param weights: ``(B,)`` importance-sampling weights.
        :param env_steps: environment steps collected so far: the target clock when
            ``target_update_clock`` is 'env_steps' (None: the clock does not move).
        :return: dict of ``td_errors (B,)`` (for the priorities, None if skipped) and
            scalar diagnostics: ``critic_loss``, ``actor_loss``, ``agent_losses (N,)``,
            ``value``, ``advantage``, ``q_abs`` (mean |Q_theta_i(o_i, a_i)|, the Q scale),
            ``skipped`` (bool); with a teacher also ``teacher_loss`` and
            ``teacher_agreement`` (the share of unmasked argmax actions equal to the
            teacher's: the batch holds no mask at s).
        """
        result = self.update_tensors(batch, weights, env_steps, teacher_weight)
        if result['skipped']:
            return {'td_errors': None, 'skipped': True, 'critic_loss': float('nan'),
                    'actor_loss': float('nan'), 'agent_losses': None,
                    'value': float('nan'), 'advantage': float('nan'), 'q_abs': float('nan')}
        stats = result['stats'].tolist()
        out = dict(zip(STAT_NAMES, stats), td_errors=result['td_errors'], skipped=False,
                   agent_losses=result['stats'][len(STAT_NAMES):].numpy())
        if 'teacher' in result:
            out['teacher_loss'], out['teacher_agreement'] = result['teacher'].tolist()
        return out

    def update_tensors(self, batch, weights, env_steps=None, teacher_weight=0.0):
        """
        ``update`` with its diagnostics left as one tensor (no conversion to Python numbers).

        :return: dict of ``skipped`` (bool), and unless skipped ``td_errors (B,)`` (numpy),
            ``stats`` ``(len(STAT_NAMES) + N,)`` (the means of ``STAT_NAMES``, then each
            agent's loss) and with a teacher ``teacher`` ``(2,)`` (loss, agreement).
        """
        device = self.device
        batch = {k: torch.as_tensor(v, device=device) for k, v in batch.items()}
        weights = torch.as_tensor(weights, device=device, dtype=torch.float32)
        delta = self.config.huber_delta

        independent = self.config.critic == 'none'
        if self.update_threads > 1 and teacher_weight <= 0 and not independent:
            value, target, critic_error, critic_loss, q, actor_error, agent_losses, \
                actor_loss, total = self._split_backward(batch, weights, delta)
            teacher = None
        else:
            value, target, critic_error, critic_loss, q, actor_error, agent_losses, \
                actor_loss, total, teacher = self._joint_backward(batch, weights, delta,
                                                                  teacher_weight)
        if not self._step_optimizers(total, env_steps):
            return {'skipped': True}
        with torch.no_grad():
            td = (actor_error.abs().mean(dim=0) if independent
                  else 0.5 * (critic_error.abs() + actor_error.abs().mean(dim=0)))
            stats = torch.cat((torch.stack((critic_loss, actor_loss, value.mean(),
                                            target['advantage'].mean(), q.abs().mean())),
                               agent_losses)).detach().double()
        out = {'td_errors': td.cpu().numpy(), 'skipped': False, 'stats': stats.cpu()}
        if teacher is not None:
            out['teacher'] = torch.stack((teacher['loss'].detach(),
                                          teacher['agreement'])).cpu()
        return out

    def _joint_backward(self, batch, weights, delta, teacher_weight):
        """
        Compute both losses (and the teacher's term) and run one backward pass of their sum.

        :return: what ``_split_backward`` returns, then the teacher's term (or None).
        """
        independent = self.config.critic == 'none'
        value = self.critic(batch['state'])
        # o' only selects a*: its forward stays out of the graph, so the backward pass
        # covers the B rows of o alone (a forward of o and o' together backpropagated 2B).
        q_all = self.actors(batch['observations'].transpose(0, 1))  # (N, B, A)
        target = self.targets(batch, value=value)
        critic_error = target['y_v'] - value
        critic_loss = (weights * huber(critic_error, delta)).mean()
        q = q_all.gather(-1, batch['actions'].t()[..., None].long())[..., 0]
        actor_error = target['y_q'] - q  # (N, B)
        agent_losses = (weights * huber(actor_error, delta)).mean(dim=1)
        actor_loss = agent_losses.sum()  # each agent's loss touches only its own theta_i
        if independent:  # no critic step: its loss is reported, never minimized
            critic_loss, critic_error = critic_loss.detach(), critic_error.detach()
        teacher, total = None, (actor_loss if independent else critic_loss + actor_loss)
        if teacher_weight > 0:
            teacher = self._teacher_term(q_all, batch['teacher_actions'].t().long())
            total = total + teacher_weight * teacher['loss']
        self.critic_optimizer.zero_grad(set_to_none=True)
        self.actor_optimizer.zero_grad(set_to_none=True)
        total.backward()
        return (value, target, critic_error, critic_loss, q, actor_error, agent_losses,
                actor_loss, total, teacher)

    def _step_optimizers(self, total, env_steps):
        """
        Clip and apply the gradients, count the update and its soft updates due.

        :return: False, with nothing applied (counted in ``skipped_batches``), if the loss
            or a gradient is not finite.
        """
        # One norm per network serves both the finiteness check and the clipping (the
        # norms clip_grad_norm_ computes): a non-finite norm sends the batch to the exact
        # check, as a finite gradient's norm can still overflow.
        grads = [[p.grad for p in network.parameters() if p.grad is not None]
                 for network in (self.critic, self.actors)]
        norms = [torch.nn.utils.get_total_norm(g) for g in grads]
        finite = torch.isfinite(torch.stack([total.detach(), *norms])).all()
        if not bool(finite) and not self._finite(total):
            self.skipped_batches += 1
            self.critic_optimizer.zero_grad(set_to_none=True)
            self.actor_optimizer.zero_grad(set_to_none=True)
            return False
        if self.config.max_grad_norm > 0:
            for network, norm in zip((self.critic, self.actors), norms):
                torch.nn.utils.clip_grads_with_norm_(network.parameters(),
                                                     self.config.max_grad_norm, norm)
        self.critic_optimizer.step()
        self.actor_optimizer.step()
        self.updates += 1
        for _ in range(self._soft_updates_due(env_steps)):
            self.soft_update()
        return True

    def _split_backward(self, batch, weights, delta):
        """
        Compute both losses and run both backward passes, the critic's on a thread.

        The two graphs share no parameter (A enters y_q detached), so each backward pass
        alone gives what ``total.backward()`` gives, bit for bit, and the two halves can
        run at once, on two cores, while torch runs each one's operations on one thread.
        The actors' forward on o and o' runs while the critic's half computes A.

        :return: what the joint path computes, in the same operations.
        """
        gamma = self.config.gamma

        def critic_half():
            value = self.critic(batch['state'])
            with torch.no_grad():
                not_done = 1.0 - batch['terminated'].float()
                discount = gamma * not_done if 'discount' not in batch else (
                    batch['discount'] * not_done)
                y_v = batch['global_reward'] + discount * self.target_critic(
                    batch['next_state'])
                advantage = y_v - value.detach()
            critic_error = y_v - value
            critic_loss = (weights * huber(critic_error, delta)).mean()
            self.critic_optimizer.zero_grad(set_to_none=True)
            critic_loss.backward()
            return value, y_v, advantage, discount, critic_error, critic_loss

        if self._pool is None:
            self._pool = concurrent.futures.ThreadPoolExecutor(
                max_workers=1, thread_name_prefix='critic')
        critic = self._pool.submit(critic_half)
        try:
            q_all = self.actors(batch['observations'].transpose(0, 1))  # (N, B, A)
            with torch.no_grad():
                next_obs = batch['next_observations'].transpose(0, 1)  # (N, B, O)
                next_mask = batch['next_action_mask'].transpose(0, 1)
                next_q_online = self.actors(next_obs)
                next_action = masked_argmax(next_q_online.detach(), next_mask)  # (N, B)
                next_q = self.target_actors(next_obs).gather(-1, next_action[..., None])[..., 0]
        finally:
            value, y_v, advantage, discount, critic_error, critic_loss = critic.result()
        with torch.no_grad():
            y_q = (batch['individual_rewards'].t() + self.config.advantage_weight * advantage
                   + discount * next_q)
        q = q_all.gather(-1, batch['actions'].t()[..., None].long())[..., 0]
        actor_error = y_q - q  # (N, B)
        agent_losses = (weights * huber(actor_error, delta)).mean(dim=1)
        actor_loss = agent_losses.sum()
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward()
        target = {'y_v': y_v, 'advantage': advantage, 'next_action': next_action, 'y_q': y_q}
        total = critic_loss.detach() + actor_loss.detach()
        return (value, target, critic_error, critic_loss, q, actor_error, agent_losses,
                actor_loss, total)

    def _teacher_term(self, q_all, teacher_actions):
        """
        Return the large-margin term (mean over the batch, summed over agents), agreement.

        :param q_all: ``(N, B, A)`` online Q-values of o.
        :param teacher_actions: ``(N, B)`` the teacher's actions a_E.
        """
        margin = torch.full_like(q_all, self.config.teacher_margin)
        margin.scatter_(-1, teacher_actions[..., None], 0.0)
        q_teacher = q_all.gather(-1, teacher_actions[..., None])[..., 0]
        loss = ((q_all + margin).max(dim=-1).values - q_teacher).mean(dim=1).sum()
        agreement = (q_all.detach().argmax(dim=-1) == teacher_actions).float().mean()
        return {'loss': loss, 'agreement': agreement}

    def _soft_updates_due(self, env_steps):
        """Polyak steps owed after this update: multiples of the period crossed since the last."""
        every = self.config.target_update_every
        if self.config.target_update_clock == 'updates':
            return int(self.updates % every == 0)
        if env_steps is None:
            return 0  # no env steps given: the clock does not move (e.g. a lone update)
        previous, self.clock = self.clock, int(env_steps)
        return 0 if previous is None else max(0, env_steps // every - previous // every)

    def soft_update(self):
        """One Polyak step of both targets: phi' <- tau phi + (1 - tau) phi', theta' likewise."""
        polyak(self.target_critic, self.critic, self.config.tau)
        polyak(self.target_actors, self.actors, self.config.tau)
        self.soft_updates += 1

    def _finite(self, *losses):
        """Return True when every loss and every gradient is finite."""
        if not all(torch.isfinite(loss) for loss in losses):
            return False
        for network in (self.critic, self.actors):
            for parameter in network.parameters():
                if parameter.grad is not None and not torch.isfinite(parameter.grad).all():
                    return False
        return True

    @torch.no_grad()
    def act(self, observations):
        """Q-values ``(B, N, A)`` of the online actors for observations ``(B, N, O)``."""
        obs = torch.as_tensor(observations, device=self.device).transpose(0, 1)
        return self.actors(obs).transpose(0, 1)

    def state_dict(self):
        """Everything needed to resume: networks, targets, optimizers, counters."""
        return {'actors': self.actors.state_dict(), 'critic': self.critic.state_dict(),
                'target_actors': self.target_actors.state_dict(),
                'target_critic': self.target_critic.state_dict(),
                'actor_optimizer': self.actor_optimizer.state_dict(),
                'critic_optimizer': self.critic_optimizer.state_dict(),
                'updates': self.updates, 'skipped_batches': self.skipped_batches,
                'soft_updates': self.soft_updates, 'clock': self.clock}

    def load_state_dict(self, state):
        """Restore what ``state_dict`` returned."""
        self.actors.load_state_dict(state['actors'])
        self.critic.load_state_dict(state['critic'])
        self.target_actors.load_state_dict(state['target_actors'])
        self.target_critic.load_state_dict(state['target_critic'])
        for optimizer, key in ((self.actor_optimizer, 'actor_optimizer'),
                               (self.critic_optimizer, 'critic_optimizer')):
            flags = [{k: group[k] for k in ('fused', 'foreach')} for group in
                     optimizer.param_groups]
            optimizer.load_state_dict(state[key])
            for group, flag in zip(optimizer.param_groups, flags):
                group.update(flag)  # a saved group's own flags would replace them
        self.updates = int(state['updates'])
        self.skipped_batches = int(state['skipped_batches'])
        self.soft_updates = int(state.get('soft_updates', 0))
        clock = state.get('clock')
        self.clock = None if clock is None else int(clock)
