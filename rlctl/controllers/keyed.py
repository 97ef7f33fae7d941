"""``KeyedModule``: TensorDict's ``TensorDictModule``, with plain tensor outputs written as
they are.

tensordict 0.14's ``TensorDictModule`` passes every output through ``TensorDict.from_any``,
which for a plain tensor falls through all its cases to ``importlib.util.find_spec("pandas")``:
a search of ``sys.path`` on every call where pandas is not installed (71 us each here; about
20 calls per control step of ``rlctl eval``, 55 000 in the main job). A tensor needs no
conversion, so this writes it directly; anything else takes the library's path.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule


class KeyedModule(TensorDictModule):
    """A ``TensorDictModule`` whose in-place writes of plain tensors skip ``from_any``."""

    def _write_to_tensordict(self, tensordict, tensors, tensordict_out=None, out_keys=None):
        keys = self.out_keys_source if out_keys is None else out_keys
        plain = all(type(t) is torch.Tensor for t in tensors) and len(keys) == len(tensors)
        if tensordict_out is not None or self.inplace is not True or not plain:
            # the library's path, and its own errors (more tensors than keys, ...)
            return super()._write_to_tensordict(tensordict, tensors, tensordict_out, out_keys)
        for key, tensor in zip(keys, tensors, strict=True):
            if key != "_":
                tensordict.set(key, tensor)
        return tensordict
