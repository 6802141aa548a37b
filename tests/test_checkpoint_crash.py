"""A process killed while it writes a checkpoint or a policy file leaves the previous one."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
from uav_trainer.checkpoint_io import load_checkpoint
from uav_trainer.policy_file import load_actors, save_policy
from uav_trainer.q_network import StackedQNetwork

WRITER = """
import sys, torch
from uav_trainer.checkpoint_io import save_atomic
path = sys.argv[1]
big = {"format": "uav-relay-marl/checkpoint", "replay": torch.ones(400_000_000 // 4)}
print("writing", flush=True)
while True:  # until killed: every write is a fresh temp file
    save_atomic(big, path)
"""


def kill_mid_write(path, tmp_path):
    """Start a writer of a 400 MB payload to ``path``; SIGKILL it once its temp file grows."""
    process = subprocess.Popen([sys.executable, '-c', WRITER, str(path)],
                               stdout=subprocess.PIPE, text=True)
    tmp = path.with_name(f'.{path.name}.tmp')
    deadline = time.monotonic() + 120
    try:
        while not (tmp.exists() and tmp.stat().st_size > 10_000_000):
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.01)
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait()
    assert tmp.exists() and tmp.stat().st_size < 400_000_000  # the write was cut short


@pytest.mark.slow
def test_a_killed_checkpoint_write_leaves_the_previous_checkpoint(tmp_path):
    """latest.pt written, then a SIGKILL mid-way through the next write: it still loads."""
    from uav_trainer.checkpoint_io import save_atomic
    path = tmp_path / 'checkpoints' / 'latest.pt'
    save_atomic({'format': 'uav-relay-marl/checkpoint', 'env_steps': 123}, path)
    kill_mid_write(path, tmp_path)
    assert load_checkpoint(path)['env_steps'] == 123


@pytest.mark.slow
def test_a_killed_policy_write_leaves_the_previous_policy(tmp_path):
    """policy.pt likewise: the actors of the previous file load, bit for bit."""
    actors = StackedQNetwork(2, 6, 21, (8,))
    path = tmp_path / 'policy.pt'
    save_policy(path, actors, {'num_uavs': 2})
    kill_mid_write(path, tmp_path)
    loaded, world = load_actors(path)
    assert world == {'num_uavs': 2}
    for name, tensor in actors.state_dict().items():
        assert (loaded.state_dict()[name] == tensor).all(), name
    assert Path(path).stat().st_size < 1_000_000
