"""The one-environment check of the algorithms that learn from a single stream of experience."""

from stable_baselines3.common.vec_env import VecEnv

__all__ = ["check_single_env"]


def check_single_env(env: VecEnv | None, algorithm: str, reason: str) -> None:
    """
    Refuse a vectorised environment of more than one environment.

    :param env: the algorithm's environment (``None``: nothing to check yet)
    :param algorithm: the algorithm's name, for the message
    :param reason: why it needs one environment, for the message (e.g. "learns from one stream of experience")
    :raises ValueError: if ``env`` holds several environments
    """
    if env is not None and env.num_envs != 1:
        raise ValueError(
            f"{algorithm} {reason}: it needs exactly one environment, got a VecEnv with {env.num_envs} "
            "environments (use n_envs=1)"
        )
