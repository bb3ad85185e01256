"""Observation batches as the one-step learners feed them to their networks."""

import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs

__all__ = ["cat_obs"]


def cat_obs(first: PyTorchObs, *others: PyTorchObs) -> PyTorchObs:
    """
    Stack observation batches along the batch axis, so that ``s`` and ``s'`` go through a network in one
    forward pass.

    :param first: a tensor, or a dict of tensors (``Dict`` observations)
    :param others: of the same kind and keys as ``first``
    :return: ``[first; others...]``, per key for a dict
    """
    if isinstance(first, dict):
        dicts = [first, *others]
        assert all(isinstance(batch, dict) for batch in dicts)
        return {key: th.cat([batch[key] for batch in dicts]) for key in first}  # type: ignore[index]
    assert all(isinstance(batch, th.Tensor) for batch in others)
    return th.cat((first, *others))  # type: ignore[arg-type]
