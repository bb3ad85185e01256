"""IRRL runs that differ only in their seed, trained as one :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`."""

from __future__ import annotations

import time
from collections.abc import Sequence

from sb3_irrl.experiments.spec import RunInterrupted
from sb3_irrl.experiments.trainer import Trainer

__all__ = ["train_batched"]


def train_batched(trainers: Sequence[Trainer]) -> None:
    """
    Train IRRL runs that differ only in their seed as one :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`, each to
    its episode budget, each with the files of its separate run.

    The rule: the learners step in lockstep (one environment step and one update each per batched step) and every
    run counts **its own** training episodes, which end independently. Its curve points, checkpoints, budget and
    learning-rate schedule (the fraction of its episode budget left) follow its own count, as in its separate run;
    a run that reaches its budget stops acting and learning at that step (which, as in a separate run, it does
    not learn from) and leaves the batch, the others go on. Every learner draws its exploration noise from its own
    generator, which continues torch's global one from where building (or restoring) the model left it: the
    noise its separate run would draw. A run resumes from its own latest checkpoint, as a separate run does; runs
    restored at different step counts learn in one batch all the same (each keeps its Adam step count). A Ctrl-C
    ends the lockstep step, every unfinished run checkpoints, and :class:`RunInterrupted` is raised. A run's
    ``train_s`` is the batch's training time while it was in the batch (without any run's evaluations and
    checkpoints): time its seeds shared.

    :param trainers: the runs' trainers, not built yet
    :raises RunInterrupted: Ctrl-C (every unfinished run has checkpointed)
    """
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_irrl.algorithms.irrl import BatchedIRRL
    from sb3_irrl.algorithms.irrl.irrl import IRRL

    for trainer in trainers:
        trainer.batch_size = len(trainers)
        trainer.build()
        if not isinstance(trainer.model, IRRL):
            raise ValueError(f"only IRRL runs can be batched over seeds, got {type(trainer.model).__name__}")
        trainer.model.noise_generator = th.Generator().set_state(th.random.get_rng_state())
        trainer.write_progress("training")
    active = [trainer for trainer in trainers if trainer._start_training()]
    if not active:
        return
    batched = BatchedIRRL([trainer.model for trainer in active])

    class BatchedEpisodeBudget(BaseCallback):
        """Run ``k``'s episode budget; its evaluations and checkpoints pause the other runs' training clocks."""

        def __init__(self, k: int) -> None:
            super().__init__()
            self.k = k

        def _on_step(self) -> bool:
            trainer = active[self.k]
            dones, infos = self.locals["dones"], self.locals["infos"]
            if not any(dones):
                return True
            if trainer.evaluation_due():
                batched.sync_learner(self.k)  # the curve point reads the learner's own networks
            began = time.perf_counter()
            for done, info in zip(dones, infos):
                if done:
                    trainer.on_episode_end(info)
            spent = time.perf_counter() - began
            for other in active:
                if other is not trainer and other._learn_started:
                    other._paused += spent
            if trainer.episodes < trainer.spec.episodes:
                return True
            trainer._bank_training_time()  # it leaves the batch: its clock stops
            trainer._learn_started = 0.0
            return False

        def _on_rollout_start(self) -> None:
            # a checkpoint due at the latest episode end is written now that the learner has learned from its last
            # step, as in a separate run; the learner's own networks and optimizers are read back from the stack
            trainer = active[self.k]
            if trainer._checkpoint_due:
                batched.sync_learner(self.k)
                trainer.on_rollout_start()

    started = time.perf_counter()
    for trainer in active:
        trainer._learn_started, trainer._paused = started, 0.0
    try:
        batched.learn(
            None,
            callbacks=[BatchedEpisodeBudget(k) for k in range(len(active))],
            tb_log_name=active[0].spec.method,
            reset_num_timesteps=[trainer.model.num_timesteps == 0 for trainer in active],
        )
    finally:
        for trainer in active:
            if trainer.bar is not None:
                trainer.bar.close()
                trainer.bar = None
    interrupted = []
    for trainer in active:
        try:
            trainer._stop_training()
        except RunInterrupted as error:
            interrupted.append(str(error))
    if interrupted:
        raise RunInterrupted("; ".join(interrupted))
