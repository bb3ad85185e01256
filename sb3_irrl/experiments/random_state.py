"""The random state of a run, saved with each checkpoint so that a resumed run continues as an uninterrupted one.

A checkpoint holds, next to the model (whose ``.zip`` has no generator state), every generator the training draws
from: Python's ``random``, NumPy's global generator (SB3's replay-buffer sampling and Gaussian action noise), torch's
CPU generator (the policies' samples), the action space's generator (SB3's warm-up actions), IRRL's own noise
generator when it has one, and the training environment's generator **as it was before its latest reset**. A resume
replays that reset, which rebuilds the episode the checkpoint is in (pedestrians, base controller, time) and leaves
the environment's generator where the uninterrupted run's is.
"""

from __future__ import annotations

import copy
import os
import pickle
import random
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

__all__ = ["RANDOM_STATE_FILE", "ResetRecorder", "restore_random_state", "save_random_state"]

#: The file of a checkpoint folder that holds the random state.
RANDOM_STATE_FILE = "random_state.pkl"


class ResetRecorder(gym.Wrapper):
    """
    Remembers how the environment's latest reset was made (its seed and options, and the state of the environment's
    generator just before it), so that :func:`restore_random_state` repeats it draw for draw.

    :param env: the environment (its ``unwrapped.np_random`` is the generator that is recorded)
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.last_reset: dict[str, Any] | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        # a seeded reset replaces the generator: the seed alone repeats it
        generator = None if seed is not None else copy.deepcopy(self.unwrapped.np_random.bit_generator.state)
        self.last_reset = {"seed": seed, "options": copy.deepcopy(options), "generator": generator}
        return self.env.reset(seed=seed, options=options)


def _dummy_vec_env(env: Any) -> Any:
    """The innermost ``VecEnv`` of ``env`` (under ``VecNormalize`` and other wrappers)."""
    while hasattr(env, "venv"):
        env = env.venv
    return env


def _recorder(env: Any) -> ResetRecorder | None:
    """The :class:`ResetRecorder` of the single environment of ``env`` (a ``DummyVecEnv``, maybe wrapped), or None."""
    inner = getattr(_dummy_vec_env(env), "envs", [None])[0]
    while isinstance(inner, gym.Wrapper):
        if isinstance(inner, ResetRecorder):
            return inner
        inner = inner.env
    return None


def save_random_state(folder: str, model: Any, env: Any) -> None:
    """
    Write ``<folder>/random_state.pkl``: the global generators, the model's own ones and the training environment's
    latest reset.

    :param folder: the checkpoint folder
    :param model: the learner
    :param env: its training environment (a ``DummyVecEnv`` of one environment wrapped in :class:`ResetRecorder`,
        maybe inside ``VecNormalize``)
    """
    noise_generator = getattr(model, "noise_generator", None)
    recorder = _recorder(env)
    state = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": th.get_rng_state(),
        "action_space": copy.deepcopy(model.action_space.np_random.bit_generator.state),
        "noise_generator": None if noise_generator is None else noise_generator.get_state(),
        "env_reset": None if recorder is None else recorder.last_reset,
    }
    with open(os.path.join(folder, RANDOM_STATE_FILE), "wb") as file:
        pickle.dump(state, file)


def restore_random_state(folder: str, model: Any, env: Any) -> bool:
    """
    Restore what :func:`save_random_state` wrote, after the model was loaded (``load()`` reseeds every generator
    with the model's seed). If the environment had been reset, that reset is replayed and the model's latest
    observation is set from it (normalised if ``env`` is a ``VecNormalize``), so that ``learn()`` continues the
    episode instead of starting one.

    :param folder: the checkpoint folder
    :param model: the loaded learner (its environment is ``env``)
    :param env: the training environment
    :return: False if the checkpoint has no random state (made by an older version): nothing is changed
    """
    path = os.path.join(folder, RANDOM_STATE_FILE)
    if not os.path.isfile(path):
        return False
    with open(path, "rb") as file:
        state = pickle.load(file)  # a file of this run (the checkpoint folder)
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    th.set_rng_state(state["torch"])
    model.action_space.np_random.bit_generator.state = state["action_space"]
    if state["noise_generator"] is not None:
        generator = th.Generator()
        generator.set_state(state["noise_generator"])
        model.noise_generator = generator
    recorder = _recorder(env)
    if state["env_reset"] is None or recorder is None:
        return True  # no step taken yet: learn() resets the environment with the model's seed, as it did first
    last_reset = state["env_reset"]
    if last_reset["generator"] is not None:
        recorder.unwrapped.np_random.bit_generator.state = copy.deepcopy(last_reset["generator"])
    vec_env = _dummy_vec_env(env)
    # through the wrappers outside the recorder too (Monitor), as the recorded reset went
    raw, _ = vec_env.envs[0].reset(seed=last_reset["seed"], options=copy.deepcopy(last_reset["options"]))
    vec_env._save_obs(0, raw)
    obs = vec_env._obs_from_buf()  # batched as DummyVecEnv returns it
    vec_env._reset_seeds()  # the seed that load() left pending would start the episode stream again
    from stable_baselines3.common.vec_env import VecNormalize

    if isinstance(env, VecNormalize):
        env.old_obs = obs
        model._last_original_obs = obs
        model._last_obs = env.normalize_obs(obs)
    else:
        model._last_obs = obs
    model._last_episode_starts = np.ones((1,), dtype=bool)
    return True
