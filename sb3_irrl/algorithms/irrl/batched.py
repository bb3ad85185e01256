"""Many independent IRRL learners in one process: ``K`` learners whose tensors carry a leading seed axis.

At a batch of one, an IRRL step costs the number of framework ops, not the arithmetic, so ``K`` learners whose
networks run as one call over stacked parameters (:func:`torch.func.vmap`, :class:`StackedModule`) cost far less
than ``K`` learners stepped in turn. :class:`BatchedIRRL` holds ``K`` ordinary :class:`~sb3_irrl.IRRL` models, each
with its own environment, seed, TD statistics, input statistics, exploration noise stream and episode
bookkeeping (their own SB3 loggers, callbacks and Monitor files), steps them in lockstep (episodes end
independently) and runs their update through the same function as :meth:`IRRL.train` does
(:func:`~sb3_irrl.algorithms.irrl.functional.irrl_update`). Each learner is an ordinary IRRL model again after
:meth:`BatchedIRRL.sync`: it saves to a standard ``.zip`` that :meth:`IRRL.load` reads and continues from.

Built from the same seeds, ``BatchedIRRL.from_seeds(make_model, seeds)`` reproduces ``make_model(seed).learn(n)``
for every seed (up to the rounding of batched matrix products; to 1e-9 in float64, pinned by a test).

Every learner stops on its own, as its separate run would: when it reaches its step budget, or at the step its
callback returns False (that step is not learned from, as in SB3). The others go on; the batch is restacked over
the learners still learning. Learners may be at different step and update counts (e.g. restored from checkpoints
written at different times) and follow their own learning-rate schedules: Adam steps every learner's slices with
its own learning rate and bias corrections (:class:`~sb3_irrl.algorithms.irrl.fast_adam.FastAdamStep`).
"""

from collections.abc import Callable, Sequence
from typing import Any, TypeVar, cast

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import MaybeCallback, PyTorchObs

from sb3_irrl.algorithms.irrl.batched_state import StackedLearnersMixin, _select, _stack_obs, _update_statistics
from sb3_irrl.algorithms.irrl.functional import Acted, ScoreInputs, UpdateLosses, ar1_noise, irrl_update
from sb3_irrl.algorithms.irrl.irrl import CONTINUAL_TIMESTEPS, IRRL
from sb3_irrl.common.interrupt import defer_sigint

__all__ = ["BatchedIRRL"]

SelfBatchedIRRL = TypeVar("SelfBatchedIRRL", bound="BatchedIRRL")

#: the options that the lockstep update shares between the learners (they must be equal)
_SHARED_OPTIONS = (
    "critic_burn_in",
    "residual_penalty",
    "residual_penalty_mean_rate",
    "actor_averaging",
    "target_entropy",
    "noise_correlation",
    "log_std_max_final",
    "likelihood_ratio_coef",
    "likelihood_ratio_lambda",
    "action_gradient_coef",
    "advantage_centering",
    "speed_excess_penalty",
)
#: the actor's attributes that may change during learning (schedules): the forward passes read the first learner's
_SCHEDULED_ACTOR_ATTRIBUTES = ("log_std_min", "log_std_max")


class BatchedIRRL(StackedLearnersMixin):
    """
    ``K`` independent :class:`~sb3_irrl.IRRL` learners stepped in lockstep in one process, their networks, Adam
    steps, weight averaging and temperature steps run once over parameters stacked on a leading seed axis.

    Every learner keeps its own weights, Adam moments, temperature, TD statistics, input statistics, averaged
    actor, exploration noise stream (:attr:`IRRL.noise_generator`), environment, logger and callbacks. Between
    :meth:`sync` calls the stacked tensors are the learners' true parameters; :meth:`learn` syncs when it ends, and
    :meth:`to_irrl` / :meth:`save` sync before handing a learner out. A callback that reads a learner's networks
    during :meth:`learn` (e.g. an evaluation) must call :meth:`sync` first.

    The learners must share the architecture and the options in ``_SHARED_OPTIONS``; their discount factors,
    seeds, learning rates, step counts and progress may differ (the actor's scheduled standard-deviation bounds
    are read from the first learner still learning). CPU only.

    :param learners: the learners (each with its own environment)
    :param generators: one noise generator per learner (None: each keeps its :attr:`IRRL.noise_generator`, or
        torch's global one)
    """

    def __init__(self, learners: Sequence[IRRL], generators: Sequence[th.Generator] | None = None) -> None:
        if len(learners) == 0:
            raise ValueError("BatchedIRRL needs at least one learner")
        self.learners = list(learners)
        first = self.learners[0]
        for learner in self.learners:
            if learner.device.type != "cpu":
                raise ValueError(f"BatchedIRRL runs on the CPU, got a learner on {learner.device}")
            if type(learner.policy) is not type(first.policy):
                raise ValueError("BatchedIRRL needs learners with the same policy class")
            for option in _SHARED_OPTIONS:
                if getattr(learner, option, None) != getattr(first, option, None):
                    raise ValueError(f"BatchedIRRL needs learners with the same {option}")
            if (learner.log_ent_coef is None) != (first.log_ent_coef is None):
                raise ValueError("BatchedIRRL needs learners that all learn, or all fix, the temperature")
        if generators is not None:
            if len(generators) != len(self.learners):
                raise ValueError(f"{len(generators)} generators for {len(self.learners)} learners")
            for learner, generator in zip(self.learners, generators, strict=True):
                learner.noise_generator = generator
        #: the learners stacked now (indices into :attr:`learners`): those still learning
        self._members = list(range(len(self.learners)))
        self._interrupted = False
        self._build()

    @classmethod
    def from_seeds(cls, make_model: Callable[[int], IRRL], seeds: Sequence[int]) -> "BatchedIRRL":
        """
        Build one learner per seed with ``make_model(seed)`` (which must pass ``seed`` to :class:`IRRL`), each
        with a noise generator that continues torch's global generator from where the learner's construction
        left it: the learners draw the noise that ``make_model(seed).learn(...)`` would draw.

        :param make_model: builds an IRRL model (and its environment) for a seed
        :param seeds: the seeds
        :return: the batched learners
        """
        learners, generators = [], []
        for seed in seeds:
            learners.append(make_model(int(seed)))
            generator = th.Generator()
            generator.set_state(th.random.get_rng_state())
            generators.append(generator)
        return cls(learners, generators)

    @property
    def n_learners(self) -> int:
        """``K``, the number of learners."""
        return len(self.learners)

    # ------------------------------------------------------------------------------------------------ the step
    def _refresh_template(self) -> None:
        """The actor attributes that schedules change (the learners share the progress, so the first one's)."""
        template, actor = self._actor.template, self._stacked[0].actor
        for name in _SCHEDULED_ACTOR_ATTRIBUTES:
            setattr(template, name, getattr(actor, name))

    def _act_inputs(self) -> tuple[PyTorchObs, th.Tensor]:
        """
        Every learner's :meth:`IRRL._act_inputs` (checked observation, then input statistics, then exploration
        noise), stacked; the input statistics of all learners are updated by one set of array operations.
        """
        learners = self._stacked
        normalizers = [learner.policy.obs_normalizer for learner in learners]
        if normalizers[0] is None or not self._normalizer_keys:
            inputs = [learner._act_inputs() for learner in learners]
            self._refresh_normalizers()
            return _stack_obs([obs for obs, _ in inputs]), th.stack([noise for _, noise in inputs])
        observations, noises = [], []
        for learner in learners:
            assert learner._last_obs is not None, "self._last_obs was not set"
            learner._refuse_non_finite(learner._last_obs, "observation")
            observations.append(learner._obs_to_tensor(learner._last_obs))  # type: ignore[arg-type]
        obs = _stack_obs(observations)
        _update_statistics(normalizers, obs, self._affine_buffers)  # type: ignore[arg-type]
        for learner in learners:  # the noise after the statistics, as IRRL draws it
            noise = learner._draw_noise()
            if learner.noise_correlation > 0.0:
                noise = ar1_noise(learner.exploration_noise, noise, learner.noise_correlation)
                learner.exploration_noise = noise
            noises.append(noise)
        return obs, th.stack(noises)

    def _act(self) -> tuple[list[np.ndarray], np.ndarray]:
        """Every learner's action (IRRL's ``_sample_action``, the actor's forward pass batched)."""
        self._refresh_template()
        obs, noise = self._act_inputs()
        template = self._actor.template
        with th.enable_grad():
            if self._stacked[0].likelihood_ratio_coef > 0.0:
                parts = cast(tuple[th.Tensor, ...], self._actor.call(template.sample_with_score, obs, noise))  # type: ignore[arg-type]
                actions, log_prob = parts[0], parts[1]
                self._pending = Acted(obs, actions, log_prob, (parts[2], parts[3]))
            else:
                sampled = self._actor.call(template.sample, obs, noise)  # type: ignore[arg-type]
                actions, log_prob = cast(tuple[th.Tensor, th.Tensor], sampled)
                self._pending = Acted(obs, actions, log_prob)
        buffer_actions = actions.detach().cpu().numpy()
        env_actions = [learner._executed_action(buffer_actions[k]) for k, learner in enumerate(self._stacked)]
        return env_actions, buffer_actions

    def _ent_coef(self) -> th.Tensor:
        if self._log_ent_coef is not None:
            return self._log_ent_coef.detach().exp().view(-1).to(th.float64)
        return self._fixed_ent_coef

    def _train(self, learning: Sequence[bool]) -> None:
        """
        One IRRL update of every stacked learner (IRRL's ``train``, the networks batched).

        :param learning: per stack position, whether that learner learns from this step; one that does not (it
            stopped on this step) has no side effect here and its slices of the update are discarded when it leaves
        """
        assert self._pending is not None
        (obs, actions, log_prob, score), self._pending = self._pending, None
        self._refresh_template()  # the bootstrap sample reads the bounds after this step's schedules
        learners = self._stacked
        burn_in = {learner._n_updates < learner.critic_burn_in for learner, on in zip(learners, learning, strict=True) if on}
        if len(burn_in) > 1:
            raise ValueError(
                "BatchedIRRL: some learners are in their critic burn-in and others not (different update counts); "
                "learn them separately until every one has passed critic_burn_in"
            )
        inputs = [learner._update_inputs() if on else None for learner, on in zip(learners, learning, strict=True)]
        if all(learning):
            next_obs = _stack_obs([item[1] for item in inputs])  # type: ignore[index]
            next_noise = th.stack([learner._draw_noise() for learner in learners])
            values = [item[2:] for item in inputs]  # type: ignore[index]
        else:  # a stopped learner's slot gets its own observation and no reward: its update is not kept
            next_obs = _stack_obs([item[1] if item is not None else _select(obs, k) for k, item in enumerate(inputs)])
            noises = [learner._draw_noise() if on else None for learner, on in zip(learners, learning, strict=True)]
            like = next(noise for noise in noises if noise is not None)
            next_noise = th.stack([th.zeros_like(like) if noise is None else noise for noise in noises])
            values = [item[2:] if item is not None else (0.0, 0.0, 1.0, 0.0) for item in inputs]
        reward, discount, sigma, trace_decay = (th.tensor([value[i] for value in values], dtype=th.float64) for i in range(4))
        rates = [learner._learning_rates() for learner in learners]
        learning_rates = tuple(th.tensor([rate[i] for rate in rates], dtype=th.float64) for i in range(3))
        actor, critic = self._actor, self._critic
        actor_template, critic_template, cat_obs = actor.template, critic.template, IRRL._cat_obs

        def sample(obs: PyTorchObs, noise: th.Tensor | None) -> tuple[th.Tensor, th.Tensor]:
            return actor.call(actor_template.sample, obs, noise)  # type: ignore[return-value, arg-type]

        def q_one(*rows: Any) -> th.Tensor:  # one learner's (obs, actions) pairs, one critic forward pass
            return critic_template(cat_obs(*rows[0::2]), th.cat(rows[1::2])).view(-1)

        def q_rows(*rows: Any) -> th.Tensor:
            return critic.call(q_one, *rows)  # type: ignore[return-value]

        def sample_with_score(obs: PyTorchObs, noise: th.Tensor) -> tuple[th.Tensor, ...]:
            return actor.call(actor_template.sample_with_score, obs, noise)  # type: ignore[return-value, arg-type]

        first = learners[0]
        ent_coef = self._ent_coef()
        score_inputs = None
        if score is not None:
            score_inputs = ScoreInputs(*score, first.likelihood_ratio_coef, trace_decay, sample_with_score)
        losses = irrl_update(
            self._state,
            sample,
            q_rows,
            obs,
            actions,
            log_prob,
            next_obs,
            next_noise,
            reward,
            discount,
            sigma,
            ent_coef,
            learning_rates,  # type: ignore[arg-type]
            first.target_entropy,  # type: ignore[arg-type]
            first.residual_penalty,
            first.actor_averaging,
            burn_in.pop() if burn_in else True,
            first.residual_penalty_mean_rate,
            score_inputs,
            first.action_gradient_coef,
            first.advantage_centering,
            first.critic.speed_excess(obs, actions) if first.speed_excess_penalty > 0.0 else None,  # no parameters in it
            first.speed_excess_penalty,
        )
        columns = [value.tolist() for value in losses]  # type: ignore[union-attr]
        ent_coefs, sigmas = ent_coef.tolist(), sigma.tolist()
        for k, learner in enumerate(learners):
            if learning[k]:
                learner._record_update(UpdateLosses(columns[0][k], columns[1][k], columns[2][k]), ent_coefs[k], sigmas[k])

    def _step(self, callbacks: Sequence[BaseCallback], log_interval: int | None) -> list[int]:
        """
        One lockstep step of the stacked learners: act, step every environment, record (SB3's ``collect_rollouts``
        for one step), update.

        :param callbacks: the stacked learners' callbacks (stack order)
        :return: the stack positions of the learners whose callback stopped learning on this step: SB3 ends their
            step there (no bookkeeping, no update); they are synchronised before the update
        """
        env_actions, buffer_actions = self._act()
        stopped = []
        for k, (learner, callback) in enumerate(zip(self._stacked, callbacks, strict=True)):
            callback.on_rollout_start()
            assert learner.env is not None and learner.replay_buffer is not None
            new_obs, rewards, dones, infos = learner.env.step(env_actions[k])
            learner.num_timesteps += 1
            step_locals = {"actions": env_actions[k], "new_obs": new_obs, "rewards": rewards, "dones": dones, "infos": infos}
            callback.update_locals(step_locals)
            if not callback.on_step():
                stopped.append(k)
                continue
            learner._update_info_buffer(infos, dones)
            learner._store_transition(learner.replay_buffer, buffer_actions[k], new_obs, rewards, dones, infos)  # type: ignore[arg-type]
            learner._update_current_progress_remaining(learner.num_timesteps, learner._total_timesteps)
            learner._on_step()
            for done in dones:
                if done:
                    learner._episode_num += 1
                    if log_interval is not None and learner._episode_num % log_interval == 0:
                        learner.dump_logs()
            callback.on_rollout_end()
        if len(stopped) == len(callbacks):
            self._pending = None
            return stopped
        if stopped:
            self.sync(stopped)  # their state before this step's update, which they do not learn from
        self._train([k not in stopped for k in range(len(callbacks))])
        return stopped

    def _leave(self, positions: Sequence[int], synced: bool) -> None:
        """
        Take the learners at stack ``positions`` out of the batch and restack the others.

        :param synced: whether the leaving learners are synchronised already (their slices are then stale)
        """
        keep = [k for k in range(len(self._members)) if k not in positions]
        self.sync(keep if synced else None)
        self._members = [self._members[k] for k in keep]
        self._pending = None
        if self._members:
            self._build()

    def _request_interrupt(self) -> None:
        self._interrupted = True

    @property
    def interrupted(self) -> bool:
        """Whether the last :meth:`learn` ended on a (deferred) Ctrl-C."""
        return self._interrupted

    def learn(
        self: SelfBatchedIRRL,
        total_timesteps: int | None = None,
        callbacks: Sequence[MaybeCallback] | None = None,
        log_interval: int = 4,
        tb_log_name: str = "IRRL",
        reset_num_timesteps: bool | Sequence[bool] = True,
    ) -> SelfBatchedIRRL:
        """
        Learn, one update per environment step for every learner, in lockstep, until every learner has stopped:
        at its budget or when its callback returns False (the others go on). A Ctrl-C is deferred to the end of
        the lockstep step; ``learn`` then returns normally with :attr:`interrupted` set.

        :param total_timesteps: environment steps per learner; None learns until the callbacks return False
        :param callbacks: one callback (or list, or None) per learner
        :param log_interval: log every ``log_interval`` episodes (per learner)
        :param tb_log_name: name of the TensorBoard run
        :param reset_num_timesteps: whether to reset the step counters (and the environments), or one flag per
            learner
        :return: self
        """
        budget = CONTINUAL_TIMESTEPS if total_timesteps is None else int(total_timesteps)
        n_learners = self.n_learners
        if callbacks is not None and len(callbacks) != n_learners:
            raise ValueError(f"{len(callbacks)} callbacks for {n_learners} learners")
        resets = [reset_num_timesteps] * n_learners if isinstance(reset_num_timesteps, bool) else list(reset_num_timesteps)
        if len(resets) != n_learners:
            raise ValueError(f"{len(resets)} reset_num_timesteps flags for {n_learners} learners")
        if any(learner.flush_denormal for learner in self.learners):
            th.set_flush_denormal(True)
        prepared: list[BaseCallback] = []
        totals: list[int] = []
        for k, learner in enumerate(self.learners):
            total, callback = learner._setup_learn(
                budget, None if callbacks is None else callbacks[k], resets[k], tb_log_name, False
            )
            callback.on_training_start(locals(), globals())
            learner.policy.set_training_mode(False)
            prepared.append(callback)
            totals.append(total)
        if self._members != list(range(n_learners)):  # every learner learns again
            self._members = list(range(n_learners))
            self._build()
        self._pending = None
        self._interrupted = False
        try:
            with defer_sigint(self._request_interrupt):
                while self._members and not self._interrupted:
                    done = [k for k, i in enumerate(self._members) if self.learners[i].num_timesteps >= totals[i]]
                    if done:
                        self._leave(done, synced=False)
                        continue
                    stopped = self._step([prepared[i] for i in self._members], log_interval)
                    if stopped:
                        self._leave(stopped, synced=True)
        finally:
            self.sync()
            self._pending = None
        for callback in prepared:
            callback.on_training_end()
        return self
