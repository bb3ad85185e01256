"""Observation batches as the one-step learners feed them to their networks."""

import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs

__all__ = ["cat_obs"]


def cat_obs(first: PyTorchObs, second: PyTorchObs) -> PyTorchObs:
    """
    Stack two observation batches along the batch axis, so that ``s`` and ``s'`` go through a network in one
    forward pass.

    :param first: a tensor, or a dict of tensors (``Dict`` observations)
    :param second: of the same kind and keys as ``first``
    :return: ``[first; second]``, per key for a dict
    """
    if isinstance(first, dict):
        assert isinstance(second, dict)
        return {key: th.cat((first[key], second[key])) for key in first}
    assert isinstance(second, th.Tensor)
    return th.cat((first, second))
