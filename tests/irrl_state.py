"""Every piece of an IRRL learner's state, to compare a saved-and-loaded model with the one that kept running."""

from typing import Any

import torch as th

from sb3_irrl import IRRL


def learner_state(model: IRRL) -> dict[str, Any]:
    """Policy state (weights, averaged actor, input statistics), the three Adam states, log alpha, TD statistics,
    the exploration noise and the counters, as copies."""
    state: dict[str, Any] = {f"policy.{k}": v.clone() for k, v in model.policy.state_dict().items()}
    for name, opt in (
        ("actor", model.actor.optimizer),
        ("critic", model.critic.optimizer),
        ("alpha", model.ent_coef_optimizer),
    ):
        assert opt is not None
        for i, st in enumerate(opt.state_dict()["state"].values()):
            for key, value in st.items():
                state[f"{name}.opt.{i}.{key}"] = value.clone()
    state["log_alpha"] = model.log_ent_coef.detach().clone()  # type: ignore[union-attr]
    state["td"] = model.td_scaler.state_dict()
    state["noise"] = None if model.exploration_noise is None else model.exploration_noise.clone()
    state["residual_mean"] = None if model.residual_mean is None else model.residual_mean.clone()
    state["counters"] = (model.num_timesteps, model._n_updates, model.episode_return)
    return state


def assert_same_state(a: dict[str, Any], b: dict[str, Any]) -> None:
    """Bit-for-bit equality of two :func:`learner_state` results."""
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], th.Tensor):
            assert th.equal(a[key], b[key]), key
        else:
            assert a[key] == b[key], key
