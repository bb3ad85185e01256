"""Capabilities every algorithm of the package shares with SB3's own (in the style of SB3's and sb3-contrib's
tests): bad data refused, save/load, parameters, policies, determinism, callbacks, observation spaces, logging."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

from tests.conftest import BadData, SnapshotAt, all_finite, assert_same_state, learner_state, make_model, pendulum

BAD_STEP = 27  # inside the second 20-step episode: an ordinary step, after some updates


# ------------------------------------------------------------------------------------------------ bad data
@pytest.mark.parametrize("value", [math.nan, math.inf], ids=["nan", "inf"])
@pytest.mark.parametrize("what", ["observation", "reward"])
def test_non_finite_data_is_refused_before_any_learner_state_changes(
    algo: type[BaseAlgorithm], what: str, value: float, tmp_path: Path
) -> None:
    env = BadData(pendulum(), what, value, at_step=BAD_STEP)
    model = make_model(algo, env)
    snapshot = SnapshotAt(BAD_STEP)
    with pytest.raises(ValueError, match=rf"^{algo.__name__}: the (next )?{what} at step {BAD_STEP} is not finite"):
        model.learn(60, callback=snapshot)
    assert snapshot.state is not None
    assert_same_state(snapshot.state, learner_state(model))
    assert all_finite(snapshot.state)

    # still usable: learning goes on with valid data (a new episode), and what is saved is undamaged
    model.learn(30)
    after = learner_state(model)
    assert all_finite(after)
    before_policy = snapshot.state["params.policy"]
    assert any(not th.equal(value, before_policy[key]) for key, value in after["params.policy"].items())
    model.save(tmp_path / "model.zip")
    loaded = type(model).load(tmp_path / "model.zip", device="cpu")
    assert all_finite(learner_state(loaded))
    action, _ = loaded.predict(np.zeros(3, np.float32), deterministic=True)
    assert np.isfinite(action).all()
