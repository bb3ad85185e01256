"""Capabilities every algorithm of the package shares with SB3's own (in the style of SB3's and sb3-contrib's
tests): bad data refused, save/load, parameters, policies, determinism, callbacks, observation spaces, logging."""

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
from conftest import (
    ALGORITHMS,
    BadData,
    ObservationKindsEnv,
    SnapshotAt,
    all_finite,
    assert_same_state,
    learner_state,
    make_model,
    pendulum,
)
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_irrl import IRRL, StreamAC
from sb3_irrl.algorithms.irrl import step as irrl_step
from sb3_irrl.algorithms.stock import ZooPPO, ZooSAC, ZooTD3
from sb3_irrl.common.finite import check_finite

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


@pytest.mark.parametrize("what", ["observation", "reward"])
def test_irrl_input_statistics_are_untouched_by_non_finite_data(what: str) -> None:
    env = BadData(pendulum(), what, math.nan, at_step=BAD_STEP)
    model = IRRL("MlpPolicy", env, seed=0, policy_kwargs={"net_arch": [8, 8], "normalize_inputs": True}, device="cpu")
    assert model.policy.obs_normalizer is not None
    snapshot = SnapshotAt(BAD_STEP)
    with pytest.raises(ValueError, match=rf"^IRRL: the (next )?{what} at step {BAD_STEP}"):
        model.learn(60, callback=snapshot)
    assert snapshot.state is not None
    statistics = [key for key in snapshot.state["params.policy"] if key.startswith("obs_normalizer.")]
    assert statistics  # the input statistics are part of the compared state
    assert_same_state(snapshot.state, learner_state(model))
    model.learn(10)
    assert all_finite(learner_state(model))


def test_non_finite_first_observation_is_refused(algo: type[BaseAlgorithm]) -> None:
    class NaNReset(BadData):
        def reset(self, **kwargs: Any) -> tuple[Any, dict]:
            obs, info = self.env.reset(**kwargs)
            return np.full_like(obs, np.nan), info

    model = make_model(algo, NaNReset(pendulum(), "reward", 0.0, at_step=-1))
    before = learner_state(model)
    with pytest.raises(ValueError, match=rf"^{algo.__name__}: the observation at step 0 is not finite"):
        model.learn(10)
    assert_same_state(before, learner_state(model))


class NaNSecondReset(BadData):
    """Every observation as the environment gives it, but the one of the second ``reset()`` is NaN."""

    resets = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self.resets += 1
        return (np.full_like(obs, np.nan) if self.resets == 2 else obs), info


class SnapshotBeforeActing(SnapshotAt):
    """Record :func:`learner_state` before the action that follows environment step ``step`` (after its update)."""

    def _on_rollout_start(self) -> None:
        if self.num_timesteps == self.step:
            self.state = learner_state(self.model)


def test_irrl_refuses_a_non_finite_observation_after_an_episode_end() -> None:
    """The observation a new episode starts with is no transition's next observation: acting checks it."""
    env = NaNSecondReset(pendulum(), "reward", 0.0, at_step=-1)
    model = IRRL("MlpPolicy", env, seed=0, policy_kwargs={"net_arch": [8, 8], "normalize_inputs": True}, device="cpu")
    snapshot = SnapshotBeforeActing(20)
    with pytest.raises(ValueError, match=r"^IRRL: the observation at step 20 is not finite"):
        model.learn(60, callback=snapshot)
    assert model._n_updates == 20  # the first episode's transitions, all finite, were learned from
    assert snapshot.state is not None
    assert_same_state(snapshot.state, learner_state(model))  # the input statistics included
    model.learn(10)
    assert model._n_updates == 30 and all_finite(learner_state(model))


def test_irrl_checks_each_observation_and_reward_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The update checks the next observation; acting checks only the first one of learn() and reset ones."""
    checked: list[tuple[str, int]] = []

    def counted_check(value: Any, what: str, algorithm: str, step: int) -> None:
        checked.append((what, step))
        check_finite(value, what, algorithm, step)

    monkeypatch.setattr(irrl_step, "check_finite", counted_check)
    model = make_model(IRRL, pendulum())  # 20-step episodes
    model.learn(45)
    assert model._n_updates == 45
    assert Counter(what for what, _ in checked) == {"reward": 45, "next observation": 45, "observation": 3}
    assert [step for what, step in checked if what == "observation"] == [0, 20, 40]
    checked.clear()
    model.learn(5, reset_num_timesteps=False)  # a new learn() checks the observation it starts from again
    assert [step for what, step in checked if what == "observation"] == [45]
    assert len(checked) == 11


# ------------------------------------------------------------------------------------------------ save/load
def test_save_load_restores_every_piece_of_state(algo: type[BaseAlgorithm], tmp_path: Path) -> None:
    model = make_model(algo, pendulum())
    model.learn(45)
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip", env=pendulum(), device="cpu")
    assert_same_state(learner_state(model), learner_state(loaded))
    obs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -2.0]], np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    loaded.learn(10, reset_num_timesteps=False)
    assert loaded.num_timesteps == 55


def test_load_without_env_predicts_and_refuses_to_learn_clearly(algo: type[BaseAlgorithm], tmp_path: Path) -> None:
    model = make_model(algo, pendulum())
    model.learn(25)
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip", env=None, device="cpu")
    assert loaded.env is None
    obs = np.array([0.3, -0.2, 1.0], np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match=rf"{algo.__name__}\.learn\(\) needs an environment.*set_env"):
        loaded.learn(10)
    loaded.set_env(pendulum())
    loaded.learn(10)
    assert loaded.num_timesteps == 10


@pytest.mark.parametrize("saved_by", ["IRRL", "SAC1", "TD3_1", "StreamAC"])
def test_loading_another_algorithms_file_names_that_algorithm(
    algo: type[BaseAlgorithm], saved_by: str, tmp_path: Path
) -> None:
    saver = {cls.__name__: cls for cls in ALGORITHMS}[saved_by]
    make_model(saver, pendulum()).save(tmp_path / "model.zip")
    if saver is algo:
        assert isinstance(algo.load(tmp_path / "model", device="cpu"), algo)  # ".zip" may be left out, as in SB3
        return
    with pytest.raises(ValueError, match=rf"^{algo.__name__}\.load\(\): .* was saved by {saved_by}\b"):
        algo.load(tmp_path / "model.zip", device="cpu")
    with open(tmp_path / "model.zip", "rb") as file, pytest.raises(ValueError, match=f"saved by {saved_by}"):
        algo.load(file, device="cpu")


def test_get_and_set_parameters(algo: type[BaseAlgorithm]) -> None:
    trained = make_model(algo, pendulum(), seed=1)
    trained.learn(30)
    params = trained.get_parameters()
    assert params.keys() == set(trained._get_torch_save_params()[0])
    for name, state in params.items():
        if "param_groups" in state:  # an optimizer: its per-parameter state holds tensors
            assert all(isinstance(v, th.Tensor) for s in state["state"].values() for v in s.values()), name
        else:  # a module: tensors only, so that tools walking the parameters can
            assert all(isinstance(value, th.Tensor) for value in state.values()), name
    fresh = make_model(algo, pendulum(), seed=2)
    obs = np.array([0.1, 0.9, -0.3], np.float32)
    assert not np.array_equal(fresh.predict(obs, deterministic=True)[0], trained.predict(obs, deterministic=True)[0])
    fresh.set_parameters(params, exact_match=True)
    np.testing.assert_array_equal(fresh.predict(obs, deterministic=True)[0], trained.predict(obs, deterministic=True)[0])
    assert_same_state(
        {key: value for key, value in learner_state(fresh).items() if key.startswith("params.")},
        {key: value for key, value in learner_state(trained).items() if key.startswith("params.")},
    )
    with pytest.raises(ValueError):
        fresh.set_parameters({"policy": params["policy"]}, exact_match=True)


def test_stream_ac_loads_the_reward_statistics_of_earlier_files() -> None:
    model = make_model(StreamAC, pendulum())
    model.learn(30)
    scaler = model.reward_scaler
    expected = (scaler.trace, scaler.count, scaler.mean, scaler.m2)
    assert expected[1] == 30.0
    params = model.get_parameters()
    assert set(params["reward_scaler"]) == {"statistics"}
    # the reward scaler's state as files of earlier versions hold it
    params["reward_scaler"] = {"_extra_state": dict(zip(("trace", "count", "mean", "m2"), expected))}
    other = make_model(StreamAC, pendulum())
    other.set_parameters(params, exact_match=True)
    restored = other.reward_scaler
    assert (restored.trace, restored.count, restored.mean, restored.m2) == expected


def test_policy_save_load_and_predict(algo: type[BaseAlgorithm], tmp_path: Path) -> None:
    model = make_model(algo, pendulum())
    model.learn(30)
    obs = np.array([[0.2, 0.4, 0.1], [-1.0, 0.0, 3.0]], np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2, 1) and np.all(np.abs(action) <= 2.0)
    model.policy.save(tmp_path / "policy.pkl")
    policy = type(model.policy).load(tmp_path / "policy.pkl", device="cpu")
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], action)
    actor = getattr(model, "actor", None)
    if actor is not None:  # IRRL, SAC1, TD3_1: the actor is a policy of its own, as in SB3's SAC and TD3
        assert getattr(model.policy, "actor_average", None) is None  # (deterministic actions are the actor's)
        np.testing.assert_allclose(actor.predict(obs, deterministic=True)[0], action, rtol=0, atol=1e-6)


def test_irrl_actor_predicts_like_sb3_actors() -> None:
    model = make_model(IRRL, pendulum())
    model.learn(30)
    obs = np.array([[0.2, 0.4, 0.1], [-1.0, 0.0, 3.0]], np.float32)
    actor_action, state = model.actor.predict(obs, deterministic=True)
    assert state is None and actor_action.shape == (2, 1)
    with th.no_grad():
        expected = th.tanh(model.actor.dist_params(th.as_tensor(obs))[0]).numpy() * 2.0  # Pendulum: [-2, 2]
    np.testing.assert_allclose(actor_action, expected, rtol=0, atol=1e-6)
    assert np.abs(actor_action).max() > 0  # learned away from its zero start


def test_determinism_under_a_seed(algo: type[BaseAlgorithm]) -> None:
    runs = []
    for seed in (3, 3, 4):
        model = make_model(algo, pendulum(), seed=seed)
        model.learn(40)
        obs = np.array([0.5, 0.5, 0.0], np.float32)
        runs.append((learner_state(model), model.predict(obs, deterministic=True)[0]))
    assert_same_state(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][1], runs[2][1])


# ------------------------------------------------------------------------------------------------ callbacks
def test_callbacks(algo: type[BaseAlgorithm], tmp_path: Path) -> None:
    model = make_model(algo, pendulum())
    evaluation = EvalCallback(Monitor(pendulum()), n_eval_episodes=2, eval_freq=20, log_path=str(tmp_path / "eval"), verbose=0)
    checkpoint = CheckpointCallback(save_freq=25, save_path=str(tmp_path / "ckpt"), name_prefix="m")
    model.learn(60, callback=[evaluation, checkpoint])
    assert model.num_timesteps == 60
    results = np.load(tmp_path / "eval" / "evaluations.npz")
    np.testing.assert_array_equal(results["timesteps"], [20, 40, 60])
    assert results["results"].shape == (3, 2) and np.all(results["results"] < 0)  # Pendulum's rewards are <= 0
    saved = sorted(path.name for path in (tmp_path / "ckpt").iterdir())
    assert saved == ["m_25_steps.zip", "m_50_steps.zip"]
    assert isinstance(algo.load(tmp_path / "ckpt" / "m_50_steps.zip", device="cpu"), algo)

    # a threshold below any Pendulum return stops learning at the first evaluation
    model = make_model(algo, pendulum())
    stop = StopTrainingOnRewardThreshold(reward_threshold=-1e9, verbose=0)
    model.learn(100, callback=EvalCallback(Monitor(pendulum()), callback_on_new_best=stop, n_eval_episodes=1, eval_freq=15))
    assert model.num_timesteps == 15


# ------------------------------------------------------------------------------------------------ spaces
@pytest.mark.parametrize("kind", ["discrete", "dict", "multi"])
def test_dict_and_discrete_observation_spaces(algo: type[BaseAlgorithm], kind: str) -> None:
    policy = "MlpPolicy" if kind == "discrete" else "MultiInputPolicy"
    model = make_model(algo, ObservationKindsEnv(kind), policy=policy)
    before = learner_state(model)
    model.learn(35)
    after = learner_state(model)
    assert all_finite(after)
    assert any(not th.equal(value, before["params.policy"][key]) for key, value in after["params.policy"].items())
    env = ObservationKindsEnv(kind)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1,) and np.isfinite(action).all()


@pytest.mark.parametrize("kind", ["box", "dict"])
def test_vec_normalize(algo: type[BaseAlgorithm], kind: str, tmp_path: Path) -> None:
    keys = None if kind == "box" else ["position"]  # VecNormalize normalises Box keys only
    venv = VecNormalize(DummyVecEnv([lambda: ObservationKindsEnv(kind)]), norm_obs_keys=keys, gamma=0.9)
    model = make_model(algo, venv, policy="MlpPolicy" if kind == "box" else "MultiInputPolicy")
    model.learn(35)
    assert all_finite(learner_state(model))
    assert venv.obs_rms is not None
    model.save(tmp_path / "model.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    loaded_env = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), DummyVecEnv([lambda: ObservationKindsEnv(kind)]))
    loaded = algo.load(tmp_path / "model.zip", env=loaded_env, device="cpu")
    loaded.learn(10, reset_num_timesteps=False)
    assert loaded.num_timesteps == 45


def test_discrete_actions_are_refused_with_a_value_error(algo: type[BaseAlgorithm]) -> None:
    with pytest.raises(ValueError, match=r"Discrete|not supported|Box"):
        algo("MlpPolicy", "CartPole-v1", device="cpu")


# ------------------------------------------------------------------------------------------------ logging
EXPECTED_TB_KEYS = {
    "IRRL": {"train/actor_loss", "train/critic_loss", "train/ent_coef", "train/td_scale", "rollout/ep_rew_mean"},
    "SAC1": {"train/actor_loss", "train/critic_loss", "train/ent_coef", "train/ent_coef_loss", "rollout/ep_rew_mean"},
    "TD3_1": {"train/actor_loss", "train/critic_loss", "rollout/ep_rew_mean"},
    "StreamAC": {"train/actor_loss", "train/critic_loss", "train/td_error", "train/entropy", "rollout/ep_rew_mean"},
}


def test_tensorboard_keys(algo: type[BaseAlgorithm], tmp_path: Path) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = make_model(algo, pendulum(10), tensorboard_log=str(tmp_path))
    model.learn(40, log_interval=1, tb_log_name="run")
    runs = list(tmp_path.iterdir())
    assert [run.name for run in runs] == ["run_1"]
    events = EventAccumulator(str(runs[0]))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert EXPECTED_TB_KEYS[algo.__name__] | {"time/fps"} <= tags
    steps = [event.step for event in events.Scalars("rollout/ep_rew_mean")]
    assert steps == [10, 20, 30, 40]  # one dump per 10-step episode
    assert all(-10 * 16.3 <= event.value <= 0 for event in events.Scalars("rollout/ep_rew_mean"))


# ------------------------------------------------------------------------------------------------ learn()
def _autograd_tensors(model: BaseAlgorithm) -> list[str]:
    """The attributes of ``model`` that hold a tensor with an autograd graph (directly or in a tuple/list)."""
    found = []
    for name, value in vars(model).items():
        values = value if isinstance(value, (tuple, list)) else (value,)
        if any(isinstance(item, th.Tensor) and item.grad_fn is not None for item in values):
            found.append(name)
    return found


def test_no_live_autograd_graph_after_learn(algo: type[BaseAlgorithm]) -> None:
    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 7

    model = make_model(algo, pendulum())
    model.learn(12)
    assert _autograd_tensors(model) == []
    model.learn(12, callback=StopAt())  # stopped between acting and updating
    assert model.num_timesteps == 7
    assert _autograd_tensors(model) == []


def test_irrl_progress_bar_without_a_budget_is_a_running_count(monkeypatch: pytest.MonkeyPatch) -> None:
    import sb3_irrl.common.progress as progress

    bars: list[progress.RunningCountProgressBar] = []

    class RecordedBar(progress.RunningCountProgressBar):
        def __init__(self) -> None:
            super().__init__()
            bars.append(self)

    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 33

    monkeypatch.setattr(progress, "RunningCountProgressBar", RecordedBar)
    model = make_model(IRRL, pendulum())
    model.learn(None, callback=StopAt(), progress_bar=True)
    assert len(bars) == 1 and bars[0].pbar.total is None and bars[0].pbar.n == 33
    model.learn(None, callback=[StopAt()], progress_bar=True)  # a list of callbacks too
    assert len(bars) == 2 and bars[1].pbar.n == 33


# ------------------------------------------------------------------------------------------------ GNN policy
def _crowd() -> Any:
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.wrappers import ResidualActionWrapper

    return ResidualActionWrapper(CrowdNavEnv(human_policy="sfm", n_humans=2), SocialForcePolicy())


GNN_ALGORITHMS = [*ALGORITHMS, ZooSAC, ZooTD3, ZooPPO]


@pytest.mark.parametrize("gnn_algo", GNN_ALGORITHMS, ids=lambda algo: algo.__name__)
def test_gnn_policy_save_load_and_predict(gnn_algo: type[BaseAlgorithm], tmp_path: Path) -> None:
    kwargs: dict[str, Any] = {"n_steps": 16, "batch_size": 16, "n_epochs": 1} if gnn_algo is ZooPPO else {}
    if gnn_algo in (ZooSAC, ZooTD3):
        kwargs = {"learning_starts": 8, "batch_size": 8, "buffer_size": 100}
    policy_kwargs = {"net_arch": [16, 16], "features_extractor_kwargs": {"hidden_dim": 8}}
    model = gnn_algo("GNNPolicy", _crowd(), seed=0, policy_kwargs=policy_kwargs, device="cpu", **kwargs)
    env: Any = model.env
    obs = env.reset()
    if gnn_algo is not ZooPPO:
        np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], np.zeros((1, 2)))  # the base's action
    model.learn(32)
    action = model.predict(obs, deterministic=True)[0]
    assert action.shape == (1, 2) and np.isfinite(action).all()
    model.save(tmp_path / "model.zip")
    loaded = gnn_algo.load(tmp_path / "model.zip", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], action)
    model.policy.save(tmp_path / "policy.pkl")
    policy = type(model.policy).load(tmp_path / "policy.pkl", device="cpu")
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], action)
