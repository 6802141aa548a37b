"""
Read a file written by ``torch.save`` without importing torch: tensors become numpy arrays.

An agent node loads its actor from a policy file or a training checkpoint
(``uav_trainer.checkpoint_io.save_atomic`` writes both with ``torch.save``); importing torch
for that costs several seconds of start-up on two cores and about 2.5 s of native
teardown at exit. This reader understands torch's zip format (``torch.save``'s default
since torch 1.6): ``<archive>/data.pkl`` is a pickle whose persistent ids name the raw
storages ``<archive>/data/<key>``, and whose tensors are rebuilt by
``torch._utils._rebuild_tensor_v2``. As with ``torch.load(weights_only=True)`` nothing
but an allow-list is unpickled: the rebuild function, the storage types below,
``collections.OrderedDict`` and plain values; anything else is a ValueError naming it.
"""

import collections
import pickle
import zipfile

import numpy as np

STORAGE_DTYPES = {
    'DoubleStorage': np.float64, 'FloatStorage': np.float32, 'HalfStorage': np.float16,
    'LongStorage': np.int64, 'IntStorage': np.int32, 'ShortStorage': np.int16,
    'CharStorage': np.int8, 'ByteStorage': np.uint8, 'BoolStorage': np.bool_,
}


class _StorageType:
    """What ``torch.<X>Storage`` unpickles to here: its element type."""

    def __init__(self, name):
        self.name, self.dtype = name, np.dtype(STORAGE_DTYPES[name])


def _rebuild_tensor_v2(storage, offset, size, stride, requires_grad, hooks, metadata=None):
    """Rebuild a tensor as torch does, as a numpy array (a copy, C-contiguous)."""
    del requires_grad, hooks, metadata  # not needed to read values
    if not size:
        return np.array(storage[offset])
    itemsize = storage.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=tuple(size),
                                           strides=tuple(s * itemsize for s in stride))
    return np.array(view)


class _Unpickler(pickle.Unpickler):
    """An allow-list unpickler that takes storages from the zip archive."""

    def __init__(self, handle, archive, prefix, byteorder):
        super().__init__(handle)
        self.archive, self.prefix, self.byteorder = archive, prefix, byteorder
        self.storages = {}

    def find_class(self, module, name):
        if (module, name) == ('torch._utils', '_rebuild_tensor_v2'):
            return _rebuild_tensor_v2
        if module == 'torch' and name in STORAGE_DTYPES:
            return _StorageType(name)
        if (module, name) == ('collections', 'OrderedDict'):
            return collections.OrderedDict
        raise pickle.UnpicklingError(f'{module}.{name} is not allowed')

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == 'storage'
                and isinstance(pid[1], _StorageType)):
            raise pickle.UnpicklingError(f'unknown persistent id {pid!r:.80}')
        _, storage_type, key, _, numel = pid
        if key not in self.storages:
            data = self.archive.read(f'{self.prefix}data/{key}')
            dtype = storage_type.dtype.newbyteorder('<' if self.byteorder == 'little' else '>')
            array = np.frombuffer(data, dtype=dtype, count=numel)
            self.storages[key] = array.astype(storage_type.dtype, copy=False)
        return self.storages[key]


def read_torch_file(path):
    """
    Return the object ``torch.save`` wrote to ``path``, with numpy arrays for tensors.

    :raises ValueError: naming the file, for one that is not a readable torch zip file
        (missing, truncated, a legacy format) or that pickles anything off the allow-list.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            pickles = [n for n in archive.namelist() if n.endswith('/data.pkl')]
            if len(pickles) != 1:
                raise ValueError('no data.pkl in the archive')
            prefix = pickles[0][:-len('data.pkl')]
            names = set(archive.namelist())
            byteorder = 'little'
            if f'{prefix}byteorder' in names:
                byteorder = archive.read(f'{prefix}byteorder').decode().strip()
            with archive.open(pickles[0]) as handle:
                return _Unpickler(handle, archive, prefix, byteorder).load()
    except (OSError, zipfile.BadZipFile, pickle.UnpicklingError, EOFError, KeyError,
            ValueError, TypeError, AttributeError, IndexError) as error:
        raise ValueError(f'{path}: not a readable torch file ({error})') from None
