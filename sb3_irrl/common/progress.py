"""A progress bar for a ``learn()`` without a step budget: a running count of the steps, no total."""

from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback, ProgressBarCallback
from stable_baselines3.common.type_aliases import MaybeCallback

__all__ = ["RunningCountProgressBar", "add_progress_bar"]


class RunningCountProgressBar(ProgressBarCallback):
    """SB3's progress bar (tqdm and rich) counting the environment steps of this ``learn()``, with no total."""

    def _on_training_start(self) -> None:
        from tqdm.rich import tqdm  # imported by SB3's ProgressBarCallback when tqdm and rich are installed

        self.pbar = tqdm(total=None, unit="steps")


def add_progress_bar(callback: MaybeCallback) -> BaseCallback:
    """
    :param callback: the callback(s) given to ``learn()``
    :return: the same callback(s) followed by a :class:`RunningCountProgressBar`
    """
    progress = RunningCountProgressBar()
    if callback is None:
        return progress
    if isinstance(callback, list):
        return CallbackList([*callback, progress])
    if not isinstance(callback, BaseCallback):
        callback = ConvertCallback(callback)
    return CallbackList([callback, progress])
