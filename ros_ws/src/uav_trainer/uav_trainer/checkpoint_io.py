"""
Checkpoints as plain tensors and values, written atomically, read with weights_only=True.

numpy arrays become torch tensors (uint64 ones travel as int64 bit patterns) and come
back as numpy arrays; nothing is pickled but tensors, numbers, strings, lists and dicts.
"""

import os
from pathlib import Path

import numpy as np
import torch

_UINT64 = '__uint64__'


def to_tensors(value):
    """Return ``value`` with every numpy array (nested in dicts/lists) as a torch tensor."""
    if isinstance(value, dict):
        return {k: to_tensors(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_tensors(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype == np.uint64:
            return {_UINT64: torch.from_numpy(value.view(np.int64).copy())}
        return torch.from_numpy(np.ascontiguousarray(value).copy())
    if isinstance(value, np.generic):
        return value.item()
    return value


def to_arrays(value):
    """Inverse of ``to_tensors``: every tensor back to a numpy array."""
    if isinstance(value, dict):
        if set(value) == {_UINT64}:
            return value[_UINT64].numpy().view(np.uint64).copy()
        return {k: to_arrays(v) for k, v in value.items()}
    if isinstance(value, list):
        return [to_arrays(v) for v in value]
    if isinstance(value, torch.Tensor):
        return value.numpy().copy()
    return value


def save_atomic(payload, path):
    """
    Write ``payload`` with torch.save to ``path`` via a temp file, fsync and a rename.

    A process killed mid-write leaves the previous ``path`` whole (and a ``.tmp`` that the
    next save overwrites); the fsyncs keep the rename from reaching the disk before the
    data after a power loss.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f'.{path.name}.tmp')
    with open(tmp, 'wb') as f:
        torch.save(payload, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def load_checkpoint(path, kind=None):
    """
    Read a checkpoint written by this project (weights_only: no code is unpickled).

    :param kind: expected ``format`` field (or a tuple of them), or None for any of ours.
    :raises ValueError: for a missing, truncated or foreign file, naming it.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f'{path}: no such checkpoint')
    try:
        payload = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as error:  # noqa: B902 - torch raises many types for a bad file
        raise ValueError(f'{path}: not a readable checkpoint ({error})') from None
    fmt = payload.get('format', '') if isinstance(payload, dict) else ''
    if not fmt.startswith('uav-relay-marl/'):
        raise ValueError(f'{path}: not a uav-relay-marl checkpoint')
    kinds = (kind,) if isinstance(kind, str) else kind
    if kinds is not None and fmt not in kinds:
        raise ValueError(f'{path}: a {fmt} file, expected {" or ".join(kinds)}')
    return payload
