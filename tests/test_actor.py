"""The torch-free actor an agent flies, the published policy format and its reader."""

import collections
import datetime
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from uav_agent.actor import Actor, masked_argmax
from uav_agent.policy_format import load_agent_actor, NoPolicy, read_policy
from uav_agent.torch_file import read_torch_file
from uav_common.policy_interface import PolicyView
from uav_trainer.checkpoint_io import load_checkpoint, save_atomic
from uav_trainer.policy_file import agent_actor, GreedyActorPolicy, load_actors, save_policy
from uav_trainer.q_network import StackedQNetwork

from workspace import python_modules, REPO_ROOT

MODEL = REPO_ROOT / 'models' / 'ctde_default.pt'


def trained_like_actors(num_agents=3, obs_dim=6, hidden=(16, 8), seed=1, dueling=False):
    """Stacked actors with random weights and observation statistics set."""
    generator = torch.Generator().manual_seed(seed)
    stacked = StackedQNetwork(num_agents, obs_dim, 21, hidden, generator=generator,
                              dueling=dueling)
    stacked.obs_norm.update(torch.randn(50, num_agents, obs_dim, generator=generator) * 4 + 2)
    return stacked


def same(ours, reference, where='payload'):
    """Assert ``ours`` (read without torch) equals ``reference`` (torch.load), exactly."""
    if isinstance(reference, torch.Tensor):
        reference = reference.numpy()
        assert isinstance(ours, np.ndarray), where
        assert (ours.dtype, ours.shape) == (reference.dtype, reference.shape), where
        assert np.array_equal(ours, reference, equal_nan=True), where
    elif isinstance(reference, dict):
        assert type(ours) is type(reference) and list(ours) == list(reference), where
        for key in reference:
            same(ours[key], reference[key], f'{where}/{key}')
    elif isinstance(reference, (list, tuple)):
        assert type(ours) is type(reference) and len(ours) == len(reference), where
        for index, (a, b) in enumerate(zip(ours, reference)):
            same(a, b, f'{where}[{index}]')
    else:
        assert ours == reference or (ours != ours and reference != reference), where


def test_actor_equals_the_stacked_forward_of_its_agent():
    """An agent's exported slice, flown in numpy, gives that agent's stacked Q-values."""
    stacked = trained_like_actors()
    obs = torch.randn(3, 10, 6) * 3
    with torch.no_grad():
        q = stacked(obs).numpy()
    for agent in range(3):
        actor = agent_actor(stacked, agent)
        np.testing.assert_allclose(actor.q_values(obs[agent].numpy()), q[agent],
                                   rtol=1e-5, atol=1e-5)
        assert actor.q_values(obs[agent].numpy()).dtype == np.float32


def test_a_dueling_head_flies_folded_as_the_same_plain_actor(tmp_path):
    """learner.dueling: Q = V + A - mean(A) exports as one plain layer, through every path."""
    stacked = trained_like_actors(dueling=True)
    assert stacked.weights[-1].shape == (3, 8, 22)  # the 21 advantages, then V
    obs = torch.randn(3, 200, 6) * 3
    with torch.no_grad():
        q = stacked(obs).numpy()
        advantage = q - q.mean(axis=-1, keepdims=True)  # Q's mean over actions is V
    np.testing.assert_allclose(advantage.mean(axis=-1), 0, atol=1e-5)
    path = tmp_path / 'policy.pt'
    save_policy(path, stacked, {'num_uavs': 3})
    loaded, _ = load_actors(path)
    assert loaded.dueling and loaded.weights[-1].shape == (3, 8, 22)
    mask = np.ones(21, dtype=bool)
    for agent in range(3):
        for actor in (agent_actor(stacked, agent), load_agent_actor(path, agent)[0]):
            assert actor.layers[-1][0].shape == (8, 21)  # a plain layer: what agents fly
            ours = actor.q_values(obs[agent].numpy())
            np.testing.assert_allclose(ours, q[agent], rtol=1e-5, atol=1e-5)
            agree = (masked_argmax(ours, mask) == q[agent].argmax(axis=-1)).mean()
            assert agree > 0.99
    plain = trained_like_actors()  # the paper's head is exported as before
    assert not plain.dueling and plain.weights[-1].shape == (3, 8, 21)


def test_actor_rejects_bad_tensors_and_keeps_its_weights():
    """Wrong shape, missing tensor, NaN, negative variance: a ValueError, nothing loaded."""
    actor = agent_actor(trained_like_actors(1, hidden=(16,)), 0)
    good = {k: v.numpy() for k, v in trained_like_actors(1, hidden=(16,), seed=2)
            .agent_tensors(0).items()}
    obs = np.random.default_rng(0).normal(size=(5, 6))
    before = actor.q_values(obs)
    for broken, message in (({**good, 'net.0.weight': np.zeros((16, 7))}, 'shape'),
                            ({k: v for k, v in good.items() if k != 'net.2.bias'}, 'missing'),
                            ({**good, 'extra': np.zeros(3)}, 'extra'),
                            ({**good, 'net.2.bias': np.full(21, np.nan)}, 'non-finite'),
                            ({**good, 'obs_norm.var': -np.ones(6)}, 'negative')):
        with pytest.raises(ValueError, match=message):
            actor.load_tensors(broken)
        assert np.array_equal(actor.q_values(obs), before)
    with pytest.raises(ValueError, match=r'expected \(B, 6\)'):
        actor.q_values(np.zeros((5, 7)))


@pytest.mark.parametrize('epsilon', [0.0, 0.5, 1.0])
def test_actor_never_chooses_a_masked_action(epsilon):
    """Greedy and epsilon-greedy pick only allowed actions; at epsilon 1, uniformly."""
    rng = np.random.default_rng(0)
    actor = Actor(4, 21, (8,))
    actor.load_tensors({k: rng.normal(size=s) for k, s in actor.expected_shapes().items()
                        if k != 'obs_norm.var'} | {'obs_norm.var': np.ones(4)})
    obs = rng.normal(size=(4000, 4)) * 5
    mask = rng.random((4000, 21)) < 0.3
    mask[:, 0] = True
    actions = actor.explore(obs, mask, epsilon, np.random.default_rng(1))
    assert mask[np.arange(4000), actions].all()
    if epsilon == 0.0:
        assert np.array_equal(actions, masked_argmax(actor.q_values(obs), mask))
    if epsilon == 1.0:
        counts = np.bincount(actions, minlength=21)
        expected = (mask / mask.sum(1, keepdims=True)).sum(0)
        np.testing.assert_allclose(counts, expected, rtol=0.15, atol=15)


def test_the_torch_free_reader_reads_what_torch_load_reads(tmp_path):
    """Every dtype we save, views, shared storage, 0-d tensors, nested containers."""
    base = torch.arange(24, dtype=torch.float64).reshape(4, 6)
    payload = {
        'format': 'uav-relay-marl/test', 'numbers': [1, 2.5, True, None, 'text'],
        'tensors': collections.OrderedDict([
            ('f64', base), ('f32', torch.randn(3, 5)), ('i64', torch.arange(7)),
            ('i32', torch.arange(4, dtype=torch.int32)), ('u8', torch.arange(9).byte()),
            ('bool', torch.rand(6) < 0.5), ('f16', torch.randn(4).half()),
            ('transposed', base.t()), ('slice', base[1:3, ::2]), ('scalar', torch.tensor(2.5)),
            ('empty', torch.zeros(0, 3))]),
        'nested': {'a': (torch.ones(2), {'b': torch.zeros(1, 1, 2)})},
        'shared': [base, base[2]],
    }
    path = tmp_path / 'file.pt'
    save_atomic(payload, path)
    same(read_torch_file(path), torch.load(path, weights_only=True))
    for released in (MODEL, REPO_ROOT / 'models' / 'one_pair_per_uav.pt'):
        same(read_torch_file(released), load_checkpoint(released))


def test_the_torch_free_reader_refuses_bad_files(tmp_path):
    """A truncated file, a non-zip, a pickled object off the allow-list: errors naming it."""
    truncated = tmp_path / 'truncated.pt'
    truncated.write_bytes(MODEL.read_bytes()[:4000])
    text = tmp_path / 'text.pt'
    text.write_text('not a torch file')
    foreign = tmp_path / 'foreign.pt'
    torch.save({'when': datetime.date(2026, 12, 16)}, foreign)
    for path, reason in ((truncated, 'not a readable torch file'), (text, 'zip'),
                         (foreign, 'datetime.date is not allowed'),
                         (tmp_path / 'missing.pt', 'No such file')):
        with pytest.raises(ValueError, match=reason) as error:
            read_torch_file(path)
        assert str(path) in str(error.value)


def test_an_agent_reads_its_own_slice_as_the_evaluation_does(tmp_path):
    """load_agent_actor (no torch) flies what the actors torch.load reads fly, exactly."""
    payload = torch.load(MODEL, weights_only=True)  # the reference: torch's own reading
    actors = StackedQNetwork(payload['num_agents'], payload['obs_dim'],
                             payload['num_actions'], tuple(payload['hidden']))
    actors.load_state_dict(payload['actors'])
    world = payload['world']
    assert load_actors(MODEL)[1] == world
    rng = np.random.default_rng(3)
    obs = rng.normal(size=(64, actors.obs_dim)).astype(np.float32) * 30
    mask = rng.random((64, actors.num_actions)) < 0.5
    mask[:, 0] = True
    for agent in range(actors.num_agents):
        actor, meta, trained_world = load_agent_actor(MODEL, agent)
        assert trained_world == world and meta['hidden'] == tuple(actors.hidden)
        reference = agent_actor(actors, agent)
        assert np.array_equal(actor.q_values(obs), reference.q_values(obs))
        assert np.array_equal(actor.greedy(obs, mask), reference.greedy(obs, mask))
    view_obs = np.stack([obs] * actors.num_agents, axis=1)
    view_mask = np.stack([mask] * actors.num_agents, axis=1)
    chosen = GreedyActorPolicy(actors)(PolicyView(view_obs, view_mask, {}))
    assert np.array_equal(chosen[:, 2], load_agent_actor(MODEL, 2)[0].greedy(obs, mask))
    with pytest.raises(ValueError, match='no agent 9'):
        load_agent_actor(MODEL, 9)
    small = trained_like_actors(2, hidden=(8,))
    policy = tmp_path / 'policy.pt'
    save_policy(policy, small, {'num_uavs': 2})
    assert np.array_equal(load_agent_actor(policy, 1)[0].q_values(obs[:, :6]),
                          agent_actor(small, 1).q_values(obs[:, :6]))
    not_ours = tmp_path / 'other.pt'
    torch.save({'format': 'something-else'}, not_ours)
    with pytest.raises(ValueError, match='not a uav-relay-marl policy or checkpoint'):
        load_agent_actor(not_ours, 0)


def test_the_policy_format_is_versioned(tmp_path):
    """Released files (no version field) read as version 1; an unknown version is refused."""
    released = read_torch_file(MODEL)
    assert 'format_version' not in released  # written before the field was
    assert read_policy(MODEL)[0]['num_agents'] == released['num_agents']
    small = trained_like_actors(2, hidden=(8,))
    path = tmp_path / 'policy.pt'
    save_policy(path, small, {'num_uavs': 2})
    assert read_torch_file(path)['format_version'] == 1
    future = tmp_path / 'future.pt'
    save_atomic({**torch.load(path, weights_only=True), 'format_version': 2}, future)
    with pytest.raises(ValueError, match='format version 2; this reader knows version 1'):
        load_agent_actor(future, 0)
    with pytest.raises(NoPolicy, match='carries no published policy'):
        read_policy(_write(tmp_path / 'other.pt', {'format': 'uav-relay-marl/ctde-foo'}))


def _write(path, payload):
    """Save ``payload`` with torch.save; return ``path``."""
    torch.save(payload, path)
    return path


def test_every_uav_agent_module_imports_without_torch():
    """A UAV host installs no torch: no module of uav_agent (its node included) imports it."""
    modules = [name for name, _ in python_modules('uav_agent')]
    assert 'uav_agent.agent_node' in modules and 'uav_agent.policy_format' in modules
    code = ('import importlib, sys\n'
            f'for name in {modules!r}:\n'
            '    importlib.import_module(name)\n'
            'leaked = sorted(m for m in sys.modules if m.split(".")[0] == "torch")\n'
            'sys.exit("torch imported: " + ", ".join(leaked[:5]) if leaked else 0)\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    probe = subprocess.run([sys.executable, '-c', code.replace(
        f'{modules!r}', "['uav_trainer.q_network']")], capture_output=True, text=True,
        timeout=120)
    assert 'torch imported' in probe.stderr  # the probe sees torch when a module imports it


def test_q_values_do_not_depend_on_the_blas_thread_count():
    """An agent runs one OpenBLAS thread, an evaluation the default: the same bits."""
    code = ('import hashlib, numpy as np\n'
            'from uav_agent.policy_format import load_agent_actor\n'
            f'actor = load_agent_actor({str(MODEL)!r}, 2)[0]\n'
            'rng, digest = np.random.default_rng(0), hashlib.sha256()\n'
            'for b in (1, 3, 64, 256, 1024):\n'
            '    x = (rng.normal(size=(b, actor.obs_dim)) * 30).astype(np.float32)\n'
            '    digest.update(actor.q_values(x).tobytes())\n'
            'print(digest.hexdigest())\n')
    digests = {subprocess.run([sys.executable, '-c', code], check=True, timeout=120, text=True,
                              capture_output=True, env={**os.environ,
                                                        'OPENBLAS_NUM_THREADS': threads}
                              ).stdout for threads in ('1', '2')}
    assert len(digests) == 1


def test_stacked_blocks_give_the_bits_of_one_block_at_a_time():
    """The whole blocks go through a layer as one stack: each row's Q as its block alone."""
    actor = load_agent_actor(MODEL, 1)[0]
    rows = actor._block_rows
    assert 1 < rows < 256
    rng = np.random.default_rng(3)
    for b in (1, rows - 1, rows, rows + 1, 3 * rows, 8 * rows + 5):
        x = (rng.normal(size=(b, actor.obs_dim)) * 30).astype(np.float32)
        normalised = np.clip((x - actor.obs_mean) / actor.obs_scale, -10.0, 10.0)
        one_by_one = np.concatenate([actor._forward(normalised[start:start + rows])
                                     for start in range(0, b, rows)])
        ours = actor.q_values(x)
        assert ours.shape == (b, actor.num_actions) and ours.dtype == np.float32
        assert np.array_equal(ours, one_by_one), b
