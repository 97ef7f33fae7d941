"""``KeyedModule`` writes what ``TensorDictModule`` writes, without ``from_any`` on tensors."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from rlctl.controllers.keyed import KeyedModule


class _Split(nn.Module):
    def forward(self, x):
        return x * 2, x.sum(-1, keepdim=True)


def test_plain_tensors_are_written_as_they_are(monkeypatch):
    td = TensorDict({"x": torch.arange(6.0).reshape(3, 2)}, batch_size=[3])
    expected = TensorDictModule(_Split(), in_keys=["x"], out_keys=["double", "total"])(td.clone())

    def refuse(*args, **kwargs):
        raise AssertionError("from_any called on a plain tensor")

    monkeypatch.setattr(TensorDict, "from_any", classmethod(refuse))
    got = KeyedModule(_Split(), in_keys=["x"], out_keys=["double", "total"])(td.clone())
    assert set(got.keys()) == set(expected.keys())
    for key in expected.keys(True, True):
        assert torch.equal(got[key], expected[key])


def test_anything_else_takes_the_librarys_path():
    td = TensorDict({"x": torch.ones(3, 2)}, batch_size=[3])
    with pytest.raises(RuntimeError, match="more tensors"):
        KeyedModule(_Split(), in_keys=["x"], out_keys=["double"])(td)
    dict_out = KeyedModule(lambda x: {"a": x}, in_keys=["x"], out_keys=["nested"])(td.clone())
    assert torch.equal(dict_out["nested", "a"], td["x"])
