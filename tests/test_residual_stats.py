"""experiments/batched_seeds.py --residual-stats: the residual policy's log-std and its components along and
across the base action on fixed states, checked against a by-hand computation."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch as th

from sb3_irrl import IRRL
from sb3_irrl.controllers import SocialForcePolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.wrappers import ResidualActionWrapper

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "batched_seeds.py"


def _script():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("batched_seeds", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("frame", ["world", "base"])
def test_residual_stats_match_a_by_hand_projection(frame: str) -> None:
    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy(), residual_frame=frame)
    model = IRRL("GNNPolicy", env, seed=0, policy_kwargs={"log_std_init": -2.0})
    with th.no_grad():  # a residual that is easy to project by hand: tanh(mu) = (-0.5, 0.25) everywhere
        model.actor.mu.weight.zero_()
        model.actor.mu.bias.copy_(th.atanh(th.tensor([-0.5, 0.25])))
    stats = _script().ResidualStats(
        ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy(), residual_frame=frame), cases=2
    )(model)
    if frame == "base":  # the components are along and across already
        along, across = -0.5, 0.25
    else:  # the base's trips: along e = base / |base|, across its left normal
        obs = _script().ResidualStats(env, cases=2).obs
        base = obs["base_action"].astype(np.float64)
        e = base / np.linalg.norm(base, axis=1, keepdims=True)
        along = float((-0.5 * e[:, 0] + 0.25 * e[:, 1]).mean())
        across = float((0.5 * e[:, 1] + 0.25 * e[:, 0]).mean())
    assert stats["along"] == pytest.approx(along, abs=1e-5)
    assert stats["across"] == pytest.approx(across, abs=1e-5)
    # the averaged actor has not moved from its start (a copy of the initial actor), not the edited weights
    assert abs(stats["deployed_along"] - stats["along"]) > 0.1
    # the untrained log-std and temperature (log_std_init, ent_coef="auto_0.03")
    assert stats["log_std"] == pytest.approx(-2.0, abs=0.3) and stats["alpha"] == pytest.approx(0.03)
