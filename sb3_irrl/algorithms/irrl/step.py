"""One step of a single IRRL learner: the action executed, the latest transition read and checked, the update."""

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.type_aliases import PyTorchObs

from sb3_irrl.algorithms.irrl.actor_critic import score_parts, squashed_gaussian_log_prob
from sb3_irrl.algorithms.irrl.fast_adam import FastAdamStep
from sb3_irrl.algorithms.irrl.functional import (
    Acted,
    ScoreInputs,
    UpdateLosses,
    UpdateState,
    ar1_noise,
    irrl_update,
    td_scale_step,
)
from sb3_irrl.algorithms.irrl.learner_state import IRRLStateMixin
from sb3_irrl.common.finite import check_finite
from sb3_irrl.common.observations import cat_obs

__all__ = ["IRRLStepMixin"]


class IRRLStepMixin(IRRLStateMixin):
    """
    The step of one IRRL learner (base of :class:`~sb3_irrl.algorithms.irrl.IRRL`;
    :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL` calls the same methods for each of its learners):
    :meth:`_sample_action` acts and keeps the actor's graph, :meth:`train` reads the latest transition and runs
    :func:`~sb3_irrl.algorithms.irrl.functional.irrl_update`, and :meth:`_record_update` adds the update's
    statistics to the logs that :meth:`dump_logs` writes.

    Each observation and reward is checked for NaN/inf once, before any learner state changes: the update checks
    the reward and the next observation, which is the observation the next step acts on unless the episode ended;
    acting checks only an observation no update has checked (the first of a ``learn()``, a reset observation).
    """

    # ------------------------------------------------------------------------------------------------ acting
    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Sample the action to execute with gradient tracking and keep the graph for this step's actor update.

        :return: the action in environment units and the ``[-1, 1]`` action stored in the buffer
        """
        obs, noise = self._act_inputs()
        with th.enable_grad():
            if self.likelihood_ratio_coef > 0.0:
                actions, log_prob, score, mean_actions = self.actor.sample_with_score(obs, noise)
                self._pending = Acted(obs, actions, log_prob, (score, mean_actions))
            else:
                actions, log_prob = self.actor.sample(obs, noise)
                self._pending = Acted(obs, actions, log_prob)
        buffer_action = actions.detach().cpu().numpy()
        return self._executed_action(buffer_action), buffer_action

    def _act_inputs(self) -> tuple[PyTorchObs, th.Tensor]:
        """
        The inputs of the action to execute: the observation (a checked tensor copy, added first to the input
        statistics) and the exploration noise (the AR(1) process of ``noise_correlation``, else fresh noise).
        """
        assert self._last_obs is not None, "self._last_obs was not set"
        if self._last_obs is not self._checked_obs:  # else the last update checked it (:meth:`_latest_transition`)
            self._refuse_non_finite(self._last_obs, "observation")
        obs = self._obs_to_tensor(self._last_obs)  # type: ignore[arg-type]
        normalizer = self.policy.obs_normalizer
        if normalizer is not None:  # the statistics include the observation acted on (streaming-drl's order)
            normalizer.update(obs)
        noise = self._draw_noise()
        if self.noise_correlation > 0.0:
            noise = ar1_noise(self.exploration_noise, noise, self.noise_correlation)
            self.exploration_noise = noise
        return obs, noise

    def _draw_noise(self) -> th.Tensor:
        """A standard normal ``(1, action_dim)`` sample in the parameters' dtype from :attr:`noise_generator`."""
        shape = (1, self.action_space.shape[0])  # type: ignore[index]
        return th.randn(shape, dtype=self._actor_params[0].dtype, device=self.device, generator=self.noise_generator)

    def _executed_action(self, buffer_action: np.ndarray) -> np.ndarray:
        """:return: the ``[-1, 1]`` sample in environment units (and logged)."""
        action = self.policy.unscale_action(buffer_action)
        self._log_abs_residual += float(np.abs(action).mean())  # the residual in environment units
        return action

    # ------------------------------------------------------------------------------------------------ the update
    def train(self, gradient_steps: int, batch_size: int) -> None:
        """
        One IRRL update (actor, critic, temperature) on the latest transition.

        :param gradient_steps: ignored (always 1)
        :param batch_size: ignored (always 1)
        """
        pending, self._pending = self._pending, None
        obs_np, next_obs, reward, discount, sigma, trace_decay = self._update_inputs()
        if pending is None:
            pending = self._executed_sample(self._obs_to_tensor(obs_np), self.replay_buffer.actions[0])  # type: ignore[union-attr]
        obs, actions, log_prob, score = pending
        actor_step, critic_step, alpha_step = self._optimizer_steppers()
        params = (self._actor_params, self._critic_params, self._average_params)
        score_inputs = None
        if score is not None:
            score_inputs = ScoreInputs(*score, self.likelihood_ratio_coef, trace_decay, self.actor.sample_with_score)
        state = UpdateState(
            *params,
            actor_step,
            critic_step,
            alpha_step,
            self.log_ent_coef,
            self._residual_mean(actions),
            self._actor_trace() if score is not None else None,
            self._advantage_mean() if score is not None else None,
        )
        critic, cat_obs = self.critic, self._cat_obs

        def q_rows(*rows: Any) -> th.Tensor:  # (obs, actions) pairs, one critic forward pass
            return critic(cat_obs(*rows[0::2]), th.cat(rows[1::2])).view(1, -1)

        ent_coef = self._ent_coef_value()
        losses = irrl_update(
            state,
            self.actor.sample,
            q_rows,
            obs,
            actions,
            log_prob,
            next_obs,
            self._draw_noise(),
            reward,
            discount,
            sigma,
            ent_coef,
            self._learning_rates(),
            self.target_entropy,  # type: ignore[arg-type]
            self.residual_penalty,
            self.actor_averaging,
            self._n_updates < self.critic_burn_in,
            self.residual_penalty_mean_rate,
            score_inputs,
            self.action_gradient_coef,
            self.advantage_centering,
            self.critic.speed_excess(obs, actions) if self.speed_excess_penalty > 0.0 else None,
            self.speed_excess_penalty,
        )
        self._record_update(losses, ent_coef, sigma)

    def _update_inputs(self) -> tuple[Any, PyTorchObs, float, float, float, float]:
        """
        Read the latest transition and feed the TD-error scale (paper, Algorithm 2: G is the undiscounted return
        since the episode started); at an episode end the return, the exploration noise and the actor's score
        trace restart.

        :return: the observation (numpy), the next observation (tensor), reward, discount, ``sigma_delta`` and
            the decay ``gamma lambda`` of the actor's score trace (0 at an episode's first update)
        """
        obs_np, next_np, reward, terminated, done = self._latest_transition()
        trace_decay = 0.0 if self.trace_restart else self.gamma * self.likelihood_ratio_lambda
        self.trace_restart = False
        sigma, self.episode_return = td_scale_step(self.td_scaler, reward, self.gamma, terminated, self.episode_return)
        if done:
            self._start_episode()
        return obs_np, self._obs_to_tensor(next_np), reward, 0.0 if terminated else self.gamma, sigma, trace_decay

    def _latest_transition(self) -> tuple[Any, Any, float, bool, bool]:
        """
        Read the latest transition from the buffer of one. With ``buffer_size=1`` every ``add`` writes index 0,
        so index 0 is exactly the transition just stored (SB3 puts the terminal observation of a finished
        episode in ``next_observations`` and the time-limit flag in ``timeouts``).

        :return: observation and next observation (numpy, batch of one), reward, terminated, episode ended
        """
        buffer = self.replay_buffer
        assert buffer is not None and buffer.buffer_size == 1
        # the buffer stores a Discrete observation as (1, 1), the VecEnv (and the policy) use (1,)
        discrete = self._discrete_obs_keys
        if isinstance(buffer, DictReplayBuffer):
            obs_np: Any = {key: value[0] for key, value in buffer.observations.items()}
            next_np: Any = {key: value[0] for key, value in buffer.next_observations.items()}
            for key in discrete:
                obs_np[key], next_np[key] = obs_np[key].reshape(1), next_np[key].reshape(1)
        else:
            assert isinstance(buffer, ReplayBuffer)
            obs_np, next_np = buffer.observations[0], buffer.next_observations[0]
            if discrete:
                obs_np, next_np = obs_np.reshape(1), next_np.reshape(1)
        reward = buffer.rewards[0]
        done = bool(buffer.dones[0, 0])
        # a time-limit truncation is not a termination: the update bootstraps
        terminated = done and not (buffer.handle_timeout_termination and bool(buffer.timeouts[0, 0]))
        env = self._vec_normalize_env
        if env is not None:
            obs_np = buffer._normalize_obs(obs_np, env)
            next_np = buffer._normalize_obs(next_np, env)
            reward = buffer._normalize_reward(reward, env)
        self._refuse_non_finite(reward, "reward")
        self._refuse_non_finite(next_np, "next observation")
        # Within learn() this transition was stored by the step just taken, so its next observation is the one the
        # next step acts on (normalised alike), unless the episode ended (then that is the reset observation):
        # checked once, here. _setup_learn() clears the mark, so a learn() checks its first observation.
        self._checked_obs = None if done else self._last_obs
        return obs_np, next_np, float(reward[0]), terminated, done

    def _executed_sample(self, obs: PyTorchObs, buffer_action: np.ndarray) -> Acted:
        """
        Rebuild, with gradient, the reparameterised sample that produced ``buffer_action`` (used only when the
        step's action was not sampled by :meth:`_sample_action`, e.g. a transition written to the buffer by
        hand): the noise is recovered from ``atanh(action)``, so the sample equals the executed action up to
        rounding.
        """
        mean, log_std = self.actor.dist_params(obs)
        action = th.as_tensor(buffer_action, device=self.device).clamp(-1.0 + 1e-6, 1.0 - 1e-6)
        noise = ((th.atanh(action) - mean) * th.exp(-log_std)).detach()
        pre_tanh = mean + log_std.exp() * noise
        actions, log_prob = th.tanh(pre_tanh), squashed_gaussian_log_prob(pre_tanh, noise, log_std)
        if self.likelihood_ratio_coef == 0.0:
            return Acted(obs, actions, log_prob)
        return Acted(obs, actions, log_prob, score_parts(mean, log_std, noise))

    def _optimizer_steppers(self) -> tuple[FastAdamStep, FastAdamStep, FastAdamStep | None]:
        steppers = self._steppers
        if (
            steppers is None
            or steppers[0].optimizer is not self.actor.optimizer
            or steppers[1].optimizer is not self.critic.optimizer
        ):
            alpha = None if self.ent_coef_optimizer is None else FastAdamStep(self.ent_coef_optimizer)
            steppers = (FastAdamStep(self.actor.optimizer), FastAdamStep(self.critic.optimizer), alpha)
            self._steppers = steppers
        return steppers

    def _residual_mean(self, actions: th.Tensor) -> th.Tensor | None:
        """The running mean of the executed sample the penalty pulls toward (zeros at the start), or None."""
        if self.residual_penalty_mean_rate == 0.0:
            return None
        mean = self.residual_mean
        if mean is None or mean.dtype != actions.dtype or mean.shape != actions.shape:
            mean = th.zeros_like(actions.detach()) if mean is None else mean.to(actions.dtype).reshape(actions.shape)
            self.residual_mean = mean
        return mean

    def _actor_trace(self) -> list[th.Tensor]:
        """The trace of the actor's scores (zeros at the start), in the actor parameters' order."""
        trace = self.actor_trace
        params = self._actor_params
        if trace is None or len(trace) != len(params) or trace[0].dtype != params[0].dtype:
            trace = [th.zeros_like(p.detach()) for p in params]
            self.actor_trace = trace
        return trace

    def _advantage_mean(self) -> th.Tensor | None:
        """The running mean of the likelihood-ratio term's advantages (0 at the start), or None when not centered."""
        if self.advantage_centering == 0.0:
            return None
        if self.advantage_mean is None:
            self.advantage_mean = th.zeros(1, dtype=th.float64)
        return self.advantage_mean

    def _learning_rates(self) -> tuple[float, float, float]:
        """The actor, critic and temperature learning rates at the current progress."""
        progress = self._current_progress_remaining
        return self.actor_lr_schedule(progress), self.lr_schedule(progress), self.ent_coef_lr_schedule(progress)

    # ------------------------------------------------------------------------------------ conversions, checks
    def _ent_coef_value(self) -> float:
        if self.log_ent_coef is not None:
            return float(th.exp(self.log_ent_coef.detach()).item())
        return float(self.ent_coef_tensor.item())

    _cat_obs = staticmethod(cat_obs)  # s and s' in one critic forward pass (also BatchedIRRL's)

    def _obs_to_tensor(self, obs: np.ndarray | dict[str, np.ndarray]) -> PyTorchObs:
        # A copy: the tensor is saved in the autograd graph until the update, and the array may be reused.
        dtype = self._obs_float_dtype

        def copy(value: np.ndarray) -> np.ndarray:
            return np.array(value, dtype=dtype if value.dtype.kind == "f" else None)

        if self.device.type == "cpu":
            if isinstance(obs, dict):
                return {key: th.from_numpy(copy(value)) for key, value in obs.items()}
            return th.from_numpy(copy(obs))
        if isinstance(obs, dict):
            return {key: th.from_numpy(copy(value)).to(self.device) for key, value in obs.items()}
        return th.from_numpy(copy(obs)).to(self.device)

    def _refuse_non_finite(self, value: Any, what: str) -> None:
        """Raise on NaN/inf in ``value``; the environment then starts afresh at the next ``learn()``."""
        try:
            check_finite(value, what, "IRRL", self.num_timesteps)
        except ValueError:
            self._last_obs = None  # type: ignore[assignment]
            self._pending = None
            raise

    # ------------------------------------------------------------------------------------------------ logging
    def _record_update(self, losses: UpdateLosses, ent_coef: float, sigma: float) -> None:
        """Count the update and add its statistics to the logs (raise a deferred Ctrl-C)."""
        self._n_updates += 1
        self._log_count += 1
        self._log_actor_loss += losses.actor_loss  # type: ignore[assignment]
        self._log_critic_loss += losses.critic_loss  # type: ignore[assignment]
        self._log_ent_coef += ent_coef
        self._log_ent_coef_loss += losses.ent_coef_loss  # type: ignore[assignment]
        self._log_td_scale += sigma
        if self._interrupt_requested:
            raise KeyboardInterrupt

    def _reset_log_stats(self) -> None:
        self._log_count = 0
        self._log_actor_loss = 0.0
        self._log_critic_loss = 0.0
        self._log_ent_coef = 0.0
        self._log_ent_coef_loss = 0.0
        self._log_td_scale = 0.0
        self._log_abs_residual = 0.0

    def dump_logs(self) -> None:
        """Record the means of the per-step training statistics since the last dump, then write the logs."""
        count = self._log_count
        if count > 0:
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            self.logger.record("train/actor_loss", self._log_actor_loss / count)
            self.logger.record("train/critic_loss", self._log_critic_loss / count)
            self.logger.record("train/ent_coef", self._log_ent_coef / count)
            if self.ent_coef_optimizer is not None:
                self.logger.record("train/ent_coef_loss", self._log_ent_coef_loss / count)
            self.logger.record("train/td_scale", self._log_td_scale / count)
            self.logger.record("train/mean_abs_residual", self._log_abs_residual / count)
            self.logger.record("train/learning_rate", self.lr_schedule(self._current_progress_remaining))
            self._reset_log_stats()
        super().dump_logs()
