"""Incremental Residual Reinforcement Learning (IRRL) as a Stable-Baselines3 algorithm."""

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule

from sb3_irrl.algorithms.irrl.arguments import check_learner_arguments, parse_ent_coef
from sb3_irrl.algorithms.irrl.defaults import defaults_for, merge_policy_kwargs
from sb3_irrl.algorithms.irrl.learner_state import older_file_defaults
from sb3_irrl.algorithms.irrl.policies import GNNPolicy, IRRLPolicy, MlpPolicy, MultiInputPolicy
from sb3_irrl.algorithms.irrl.step import IRRLStepMixin
from sb3_irrl.common.finite import require_env
from sb3_irrl.common.interrupt import defer_sigint
from sb3_irrl.common.progress import add_progress_bar
from sb3_irrl.common.saved_model import RefuseOtherAlgorithmsMixin

SelfIRRL = TypeVar("SelfIRRL", bound="IRRL")

#: ``learn(total_timesteps=None)``: a step budget no run reaches (continual learning until stopped).
CONTINUAL_TIMESTEPS = 2**62


class IRRL(RefuseOtherAlgorithmsMixin, IRRLStepMixin):
    """
    Incremental Residual Reinforcement Learning (IRRL): an incremental, replay-free soft actor-critic that
    learns a residual on top of a frozen base controller (paper: "Incremental Residual Reinforcement Learning
    Toward Real-World Learning for Social Navigation", Algorithms 1-3; its learner is Action Value Gradient,
    AVG, Vasan et al. 2024, https://arxiv.org/abs/2411.15370, reference code https://github.com/gauthamvasan/avg).

    Every environment step does exactly one update of the actor, the critic and the temperature on the latest
    transition only: SB3's off-policy loop with a buffer of one (``buffer_size = batch_size = train_freq =
    gradient_steps = 1``, ``learning_starts = 0``, all fixed), one critic, no target networks, no twin critics.

    With ``a ~ pi(.|s)`` the executed reparameterised sample, ``a' ~ pi(.|s')`` a fresh sample drawn without
    gradient and ``Q`` read with the executed action (``u = clip_norm(base + residual, v_pref)`` for the
    ``GNNPolicy``):

    * ``delta = r + gamma * (1 - terminated) * (Q(s', a') - alpha * log pi(a'|s')) - Q(s, a)``; the target is
      computed without gradient. Only a true termination masks the bootstrap: a time-limit truncation
      bootstraps (SB3's buffer marks it with ``handle_timeout_termination``).
    * critic loss ``(delta / sigma_delta)^2``, ``sigma_delta`` from :class:`~sb3_irrl.common.td_scaling.ScaleTDError`
      (the paper's "delta / sigma" squared, as AVG);
    * actor loss ``alpha * log pi(a|s) - Q(s, a)`` on the **same sample that was executed**, as AVG: the actor's
      forward pass that chose the action (run with gradient tracking) is kept and reused, so the loss is exactly
      on the executed action and the step costs one actor forward less than resampling;
    * temperature loss ``alpha * (-log pi(a|s) - H_target)`` with the bracket detached, ``H_target = -dim(A)``
      (SAC, Haarnoja et al. 2018b); ``alpha = exp(log_alpha)`` is optimised in log space.

    All three losses are built from the pre-update parameters, then the actor, the critic and the temperature
    are stepped (AVG's order). The paper writes "n log pi" in the TD error: a typo for ``alpha log pi``.

    TD-error scaling (paper, Algorithms 2-3) is fed with the reward ``r_t`` and ``G``, the undiscounted sum of
    the rewards since the episode started: ``ScaleTDError(r, 0, G)`` when the episode terminates (then
    ``G = 0``), ``ScaleTDError(r, gamma, None)`` otherwise. A time-limit truncation is not a termination: the
    discount fed is ``gamma`` (the update bootstraps) and the truncated return is not fed to the ``G^2`` stream
    (it is not the return of a finished episode), but ``G`` is reset to 0 since the next episode starts afresh
    (the paper's Algorithm 1 sets ``G = 0`` at every episode start). AVG's reference code differs: it feeds
    ``r - alpha * log pi`` and clamps ``sigma^2 >= 1e-4``. With VecNormalize the normalised reward is used.
    Adam is invariant to a constant loss scale, so ``sigma`` acts through its changes over time; the targets
    keep the reward's scale, which the penultimate-normalised critic must reach (``|Q| <= ||w_q|| + |b_q|``):
    normalise large rewards (e.g. ``VecNormalize(norm_reward=True)`` on Pendulum).

    ``learn(total_timesteps=None)`` learns until a callback returns False or the user interrupts (Ctrl-C):
    the interrupt is deferred to the end of the current step, so the model is left consistent and can be saved
    (continual learning on a robot; the deferral needs the main thread and Python's default SIGINT handler,
    otherwise a KeyboardInterrupt is still caught but may land between the actor and the critic steps). With an
    int it behaves as any SB3 algorithm. Learning-rate schedules see a progress of about 1 in the continual mode.

    Speed (one update per step on an edge CPU, where the cost is set by the number of framework ops): the acting
    forward pass is reused by the actor update; one stacked critic forward on ``[s; s']``; one backward pass
    through the critic gives both ``dQ/dphi`` (scaled into the critic gradient) and ``dQ/da`` (fed to one
    backward pass through the actor); hand-written tanh-Gaussian log-probability; ``inference_mode`` for the
    bootstrap sample; the fused Adam kernel called on cached state lists (:class:`FastAdamStep`); losses logged
    as Python floats; and ``torch.set_flush_denormal(True)`` during ``learn()`` (see ``flush_denormal``).

    :param policy: the policy model to use (``MlpPolicy``, ``MultiInputPolicy``, ``GNNPolicy``)
    :param env: the environment to learn from (a single environment; if registered in Gym, can be str)
    Every argument documented "default: the policy's" takes, when left at ``None``, the value of
    :mod:`sb3_irrl.algorithms.irrl.defaults`: with ``GNNPolicy`` the residual crowd task's settings
    (``CROWD_DEFAULTS``, which also fill ``policy_kwargs`` under the user's entries), with the other policies AVG's
    published ones (``AVG_DEFAULTS``).

    :param learning_rate: critic learning rate, a float or a schedule of the progress remaining (from 1 to 0);
        default: the policy's (AVG 0.0087, crowd 1e-3)
    :param actor_learning_rate: actor learning rate; default: the policy's (AVG 0.0063, crowd 2e-4
        decaying linearly to 0 over the ``learn()`` budget)
    :param ent_coef_learning_rate: temperature learning rate; ``None`` uses ``actor_learning_rate``
    :param gamma: discount factor; default: the policy's (AVG 0.99, crowd 0.995: about 200 steps, longer than an
        episode, so a slow-down that avoids a collision seconds later is worth its cost)
    :param ent_coef: entropy temperature ``alpha``: ``"auto"`` (learned, initial value 1), ``"auto_<x>"``
        (learned, initial value ``x``) or a float (fixed); default: the policy's (AVG ``"auto_0.1"``, crowd
        ``"auto_0.03"``)
    :param target_entropy: target entropy when learning ``alpha``; ``"auto"`` is ``-dim(A)``
    :param critic_burn_in: number of first updates that train only the critic (actor and temperature frozen,
        so the residual stays at its zero start while ``Q`` learns the base's values): the burn-in of residual
        policy learning (Silver et al. 2018), not in the IRRL paper; 0 disables it
    :param residual_penalty: ``lambda`` of an L2 penalty ``lambda * ||a||^2`` on the executed ``[-1, 1]`` action
        added to the actor loss (the residual with ``GNNPolicy``, the whole action otherwise): a pull toward the
        base controller that outweighs a critic's action gradient where it is only noise, so the residual does
        not random-walk; not in the IRRL paper; 0 disables it; default: the policy's (AVG 0, crowd 0.01)
    :param residual_penalty_mean_rate: rate ``beta`` of a running mean ``m`` of the executed ``[-1, 1]`` sample
        (``m <- m + beta (a - m)`` after every update, ``m = 0`` at the start) that the penalty pulls toward:
        ``lambda * ||a - m||^2``. The penalty then damps only how the residual varies from state to state (where
        the critic's action gradient is mostly noise), not a change that every state shares, such as a slower
        trip; not in the IRRL paper; 0 pulls toward 0 (the base controller); default: the policy's (AVG 0, crowd 0)
    :param noise_correlation: ``rho`` of temporally correlated exploration: the standard normal noise of the
        reparameterised sample follows ``eps_t = rho * eps_{t-1} + sqrt(1 - rho^2) * xi_t`` within an episode
        (``eps_0 = xi_0``), so each step's action still has the policy's distribution and log-probability, but
        deviations last about ``1 / (1 - rho)`` steps (colored-noise exploration, Eberhard et al. 2023; the
        Ornstein-Uhlenbeck noise of DDPG, Lillicrap et al. 2016); not in the IRRL paper; 0 is the paper's independent noise;
        default: the policy's (AVG 0, crowd 0.995: a deviation lasts about an episode)
    :param actor_averaging: rate ``tau`` of an exponential moving average of the actor's weights, updated after
        every actor step (``theta_avg <- theta_avg + tau (theta - theta_avg)``): the averaged actor is what
        deterministic predictions (deployment, evaluation) use, while exploration and learning use the online
        actor (weight averaging for stability, Polyak and Juditsky 1992; Nikishin et al. 2018); not in the IRRL
        paper; 0 keeps no average; default: the policy's (AVG 0, crowd 1e-4)
    :param log_std_max_final: anneal exploration: the actor's upper log-std bound moves linearly from the
        policy's ``log_std_max`` (start of the ``learn()`` budget) to this value (its end), following the progress
        that drives the learning-rate schedules. With the temperature near 0 the critic's action gradient holds
        the standard deviation at the bound (docs/results.md), so the bound is what sets the exploration level;
        lowering it lets the critic evaluate a policy ever closer to the deterministic one that is deployed
        (decaying exploration, as the decaying epsilon of DQN, Mnih et al. 2015); not in the IRRL paper; ``None``
        keeps the bound fixed
    :param likelihood_ratio_coef: ``c`` of a likelihood-ratio (score-function) term added to the actor's
        gradient, ``-c A_t z_t``: ``A_t = r + gamma Q(s', tanh mu(s')) - Q(s, tanh mu(s))`` is the one-step
        advantage of the executed action, the TD error of the critic's values at the deterministic actions (one
        critic forward pass with the update's own), and ``z_t = gamma lambda z_{t-1} + d log pi(a_t|s_t) / d theta``
        the eligibility trace of the executed actions' scores through the mean, restarted at every episode. The
        reparameterised gradient ``dQ/da`` follows the critic's action slope, which is flat where the true return
        jumps (a collision avoided or not by a few cm/s); this term follows the outcomes themselves, as the actor of a TD
        actor-critic does (Sutton and Barto 2018, section 13.5; Stream AC(lambda), Elsayed et al. 2024). Still one
        transition per update and no buffer (one parameter-sized trace per actor weight, saved with the model);
        not in the IRRL paper; 0 disables it; default: the policy's (AVG 0, crowd 5)
    :param likelihood_ratio_lambda: ``lambda`` of that trace, in ``[0, 1)``; default: the policy's (AVG 0,
        crowd 0.99: the trace lasts about an episode)
    :param action_gradient_coef: the weight ``k`` of the critic's reparameterised action gradient in the actor's
        loss, ``alpha log pi(a|s) - k Q(s, a)``: 1 is the paper's (and AVG's) actor; below 1 the actor leans on
        the likelihood-ratio term, which follows the explored actions' outcomes rather than the critic's action
        slope. That slope, learned from one transition at a time, mostly says that moving on toward the goal pays
        (the reward's discount) and little about the collisions it risks, so it can pull a residual toward
        overriding the base controller's caution (docs/results.md); 0 leaves the actor to the likelihood-ratio
        term (a TD(lambda) actor-critic's actor, Sutton and Barto 2018, section 13.5), and needs
        ``likelihood_ratio_coef > 0``; not in the IRRL paper; default: 1 with every policy (docs/results.md: 0 did
        no better on the crowd task)
    :param advantage_centering: rate ``beta`` of a running mean ``m`` of the likelihood-ratio term's advantages
        (``m <- m + beta (A_t - m)`` after each use, ``m = 0`` at the start), which the term then uses centered,
        ``A_t - m``. The trace sums the advantages over an episode, so a critic whose TD errors have a nonzero
        mean (one learned from one transition at a time lags behind the policy, and with exploration as long as
        an episode it bootstraps on fresh noise the behaviour does not use) pushes the actor toward shorter
        episodes when it overestimates, longer ones when it underestimates, whatever the outcomes; the centered
        term follows the outcomes only (the average-reward baseline of actor-critic methods, Sutton and Barto
        2018, section 13.6). Needs ``likelihood_ratio_coef > 0``; not in the IRRL paper; 0 disables it; default:
        the policy's (AVG 0, crowd 1e-3), and 0 whenever ``likelihood_ratio_coef`` is 0
    :param speed_excess_penalty: ``kappa`` of a penalty ``kappa ||e||^2`` added to the actor's loss, ``e`` the part
        of ``base + residual`` beyond the speed limit that the executed action drops (``QCritic.speed_excess``,
        in m/s). There the executed action no longer depends on the residual along the speed direction, so the
        critic's action gradient is zero along it and an exploratory offset changes nothing, and a residual that
        drifts there stays (the dead zone at the speed limit; the paper's critic reads the executed action). The
        penalty pulls it back to the limit, where the residual again changes what the robot does. Residual
        framework only; not in the IRRL paper; 0 disables it; default: the policy's (AVG 0, crowd 0)
    :param td_min_variance: lower bound of ``sigma_delta^2`` (numerical guard of
        :class:`~sb3_irrl.common.td_scaling.ScaleTDError`)
    :param flush_denormal: call ``torch.set_flush_denormal(True)`` when ``learn()`` starts (process-wide; avoids
        a large Adam slowdown on CPU once some gradients are denormal, e.g. with always-padded inputs)
    :param stats_window_size: window size for the rollout logging (episodes)
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation
    :param verbose: verbosity level: 0 no output, 1 info, 2 debug
    :param seed: seed for the pseudo random generators
    :param device: device on which to run (default CPU: batch-of-one updates are latency-bound)
    :param _init_setup_model: whether or not to build the network at the creation of the instance
    """

    saved_policy_base = IRRLPolicy
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "MultiInputPolicy": MultiInputPolicy,
        "GNNPolicy": GNNPolicy,
    }

    def __init__(
        self,
        policy: str | type[IRRLPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule | None = None,
        actor_learning_rate: float | Schedule | None = None,
        ent_coef_learning_rate: float | Schedule | None = None,
        gamma: float | None = None,
        ent_coef: str | float | None = None,
        target_entropy: str | float = "auto",
        critic_burn_in: int = 0,
        residual_penalty: float | None = None,
        residual_penalty_mean_rate: float | None = None,
        noise_correlation: float | None = None,
        actor_averaging: float | None = None,
        log_std_max_final: float | None = None,
        likelihood_ratio_coef: float | None = None,
        likelihood_ratio_lambda: float | None = None,
        action_gradient_coef: float | None = None,
        advantage_centering: float | None = None,
        speed_excess_penalty: float | None = None,
        td_min_variance: float = 1e-8,
        flush_denormal: bool = True,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "cpu",
        _init_setup_model: bool = True,
    ):
        # arguments left at None take the defaults of the policy (the crowd task's with GNNPolicy, AVG's otherwise)
        policy_class = self.policy_aliases.get(policy, policy) if isinstance(policy, str) else policy
        defaults = defaults_for(policy_class) if isinstance(policy_class, type) else defaults_for(IRRLPolicy)
        if not _init_setup_model:  # load(): the options a file saved before they existed lacks were off
            defaults.update(older_file_defaults())
        learning_rate = defaults["learning_rate"] if learning_rate is None else learning_rate
        gamma = defaults["gamma"] if gamma is None else gamma
        actor_learning_rate = defaults["actor_learning_rate"] if actor_learning_rate is None else actor_learning_rate
        ent_coef = defaults["ent_coef"] if ent_coef is None else ent_coef
        noise_correlation = defaults["noise_correlation"] if noise_correlation is None else noise_correlation
        actor_averaging = defaults["actor_averaging"] if actor_averaging is None else actor_averaging
        residual_penalty = defaults["residual_penalty"] if residual_penalty is None else residual_penalty
        if residual_penalty_mean_rate is None:
            residual_penalty_mean_rate = defaults["residual_penalty_mean_rate"]
        if likelihood_ratio_coef is None:
            likelihood_ratio_coef = defaults["likelihood_ratio_coef"]
        if likelihood_ratio_lambda is None:
            likelihood_ratio_lambda = defaults["likelihood_ratio_lambda"]
        if action_gradient_coef is None:
            action_gradient_coef = defaults["action_gradient_coef"]
        if advantage_centering is None:  # it centers the term's advantages: nothing to center without the term
            advantage_centering = 0.0 if likelihood_ratio_coef == 0.0 else defaults["advantage_centering"]
        if speed_excess_penalty is None:
            speed_excess_penalty = defaults["speed_excess_penalty"]
        policy_kwargs = merge_policy_kwargs(defaults["policy_kwargs"], policy_kwargs)
        try:
            super().__init__(
                policy,
                env,
                learning_rate,
                buffer_size=1,
                learning_starts=0,
                batch_size=1,
                tau=1.0,
                gamma=gamma,
                train_freq=(1, "step"),
                gradient_steps=1,
                action_noise=None,
                replay_buffer_class=None,
                replay_buffer_kwargs=None,
                optimize_memory_usage=False,
                n_steps=1,
                policy_kwargs=policy_kwargs,
                stats_window_size=stats_window_size,
                tensorboard_log=tensorboard_log,
                verbose=verbose,
                device=device,
                seed=seed,
                use_sde=False,
                sde_support=False,
                supported_action_spaces=(spaces.Box,),
                support_multi_env=False,
            )
        except AssertionError as error:  # SB3 checks the action space with assert
            raise ValueError(f"IRRL: {error}") from error
        checked = check_learner_arguments(
            gamma,
            critic_burn_in,
            residual_penalty,
            residual_penalty_mean_rate,
            noise_correlation,
            actor_averaging,
            log_std_max_final,
            likelihood_ratio_coef,
            likelihood_ratio_lambda,
            action_gradient_coef,
            advantage_centering,
            speed_excess_penalty,
        )
        self.actor_learning_rate = actor_learning_rate
        self.ent_coef_learning_rate = ent_coef_learning_rate
        self.ent_coef = ent_coef
        self.target_entropy = target_entropy
        self.critic_burn_in = checked.critic_burn_in
        self.residual_penalty = checked.residual_penalty
        self.residual_penalty_mean_rate = checked.residual_penalty_mean_rate
        self.noise_correlation = checked.noise_correlation
        self.actor_averaging = checked.actor_averaging
        self.log_std_max_final = checked.log_std_max_final
        self.likelihood_ratio_coef = checked.likelihood_ratio_coef
        self.likelihood_ratio_lambda = checked.likelihood_ratio_lambda
        self.action_gradient_coef = checked.action_gradient_coef
        self.advantage_centering = checked.advantage_centering
        self.speed_excess_penalty = checked.speed_excess_penalty
        self.td_min_variance = td_min_variance
        self.flush_denormal = flush_denormal
        self._init_learner_state(td_min_variance)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        if self.n_envs != 1:
            raise ValueError(f"IRRL learns from a single environment (one transition per update), got {self.n_envs} envs")
        if self.actor_averaging > 0.0:
            self.policy_kwargs["averaged_actor"] = True
        self._take_residual_frame()
        super()._setup_model()
        assert isinstance(self.policy, IRRLPolicy), f"IRRL needs an IRRLPolicy, got {type(self.policy)}"
        if self.actor_averaging > 0.0 and self.policy.actor_average is None:
            raise ValueError("actor_averaging > 0 needs a policy built with averaged_actor=True")
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        if self.speed_excess_penalty > 0.0 and self.critic.base_action_key is None:
            raise ValueError(
                "speed_excess_penalty penalizes the part of base + residual beyond the speed limit: it needs the "
                "residual framework (an observation with the base action, e.g. ResidualActionWrapper and GNNPolicy)"
            )
        self._log_std_max_start = self.actor.log_std_max
        final = self.log_std_max_final
        if final is not None and not self.actor.log_std_min < final <= self._log_std_max_start:
            raise ValueError(
                f"log_std_max_final ({final}) must lie in (log_std_min, log_std_max] = "
                f"({self.actor.log_std_min}, {self._log_std_max_start}]"
            )
        self._apply_exploration_schedule()
        actor_lr = self.learning_rate if self.actor_learning_rate is None else self.actor_learning_rate
        self.actor_lr_schedule = FloatSchedule(actor_lr)
        ent_lr = actor_lr if self.ent_coef_learning_rate is None else self.ent_coef_learning_rate
        self.ent_coef_lr_schedule = FloatSchedule(ent_lr)

        if self.target_entropy == "auto":
            self.target_entropy = -float(np.prod(self.action_space.shape))  # type: ignore[arg-type]
        else:
            self.target_entropy = float(self.target_entropy)

        learned, init_value = parse_ent_coef(self.ent_coef)  # type: ignore[arg-type]
        if learned:
            self.log_ent_coef = th.log(th.full((1,), init_value, device=self.device)).requires_grad_(True)
            self.ent_coef_optimizer = self.policy._make_optimizer([self.log_ent_coef], self.ent_coef_lr_schedule(1))  # type: ignore[list-item]
        else:
            self.ent_coef_tensor = th.tensor(init_value, device=self.device)
        self._build_step_caches()
        self._reset_log_stats()

    def _take_residual_frame(self) -> None:
        """
        The residual policy's critic adds the residual to the base action in the frame the environment's
        :class:`~sb3_irrl.wrappers.ResidualActionWrapper` executes it in: taken from the wrapper, and a
        ``policy_kwargs["residual_frame"]`` (given, or saved with a loaded model) that differs is refused.
        """
        residual_policy = issubclass(self.policy_class, GNNPolicy) or self.policy_kwargs.get("base_action_key")
        if not residual_policy or self.env is None:
            return
        try:
            env_frame = self.env.get_attr("residual_frame")[0]
        except AttributeError:  # not a ResidualActionWrapper: the policy's frame stands
            return
        given = self.policy_kwargs.get("residual_frame")
        if given is not None and given != env_frame:
            raise ValueError(
                f"The environment's ResidualActionWrapper executes the residual in the {env_frame!r} frame, but the "
                f"policy's critic reads it in the {given!r} frame (policy_kwargs['residual_frame'], or the saved model's)"
            )
        self.policy_kwargs["residual_frame"] = env_frame

    def _apply_exploration_schedule(self) -> None:
        """Set the actor's upper log-std bound from the progress remaining (``log_std_max_final``)."""
        final = self.log_std_max_final
        if final is not None:
            start = self._log_std_max_start
            self.actor.log_std_max = final + (start - final) * float(self._current_progress_remaining)

    def _on_step(self) -> None:
        # SB3 calls this after every environment step, once the progress remaining is updated
        super()._on_step()
        self._apply_exploration_schedule()

    # ------------------------------------------------------------------------------------------------ learning
    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        if reset_num_timesteps or self._last_obs is None:  # the environment is reset
            self._start_episode()
        require_env(self)
        self._pending = None
        self._checked_obs = None  # the observation acted on first is checked (it may come from a reset or a load)
        if progress_bar and total_timesteps >= CONTINUAL_TIMESTEPS:  # no budget: a running count, no total
            callback, progress_bar = add_progress_bar(callback), False
        total_timesteps, callback = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        self._learn_callback = callback
        self._apply_exploration_schedule()
        return total_timesteps, callback

    def _request_interrupt(self) -> None:
        self._interrupt_requested = True

    def learn(
        self: SelfIRRL,
        total_timesteps: int | None = None,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "IRRL",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfIRRL:
        """
        Learn, one update per environment step.

        :param total_timesteps: number of environment steps; ``None`` learns until a callback returns False or
            the user interrupts (KeyboardInterrupt, deferred to the end of the current step; the model stays
            consistent and saveable and ``learn`` returns normally)
        :param callback: callback(s) called at every step
        :param log_interval: log every ``log_interval`` episodes
        :param tb_log_name: name of the TensorBoard run
        :param reset_num_timesteps: whether to reset the step counter (and the environment)
        :param progress_bar: display a progress bar (tqdm and rich)
        :return: the trained model
        """
        if total_timesteps is None:
            total_timesteps = CONTINUAL_TIMESTEPS
        elif not isinstance(total_timesteps, (int, np.integer)) or total_timesteps < 0:
            raise ValueError(f"total_timesteps must be a non-negative int or None, got {total_timesteps!r}")
        if self.flush_denormal:
            th.set_flush_denormal(True)
        self._interrupt_requested = False
        try:
            with defer_sigint(self._request_interrupt):
                super().learn(
                    total_timesteps=int(total_timesteps),
                    callback=callback,
                    log_interval=log_interval,
                    tb_log_name=tb_log_name,
                    reset_num_timesteps=reset_num_timesteps,
                    progress_bar=progress_bar,
                )
        except KeyboardInterrupt:
            self._pending = None
            if self.verbose >= 1:
                print(f"IRRL: interrupted after {self.num_timesteps} steps; the model is consistent and can be saved.")
            callback_obj = getattr(self, "_learn_callback", None)
            if callback_obj is not None:
                callback_obj.on_training_end()
        finally:
            self._interrupt_requested = False
            self._learn_callback = None
            self._pending = None  # a step's actor graph, left when a callback stopped learning before its update
        return self
