"""Screen IRRL settings on the residual circle crossing: one run, evaluated as the online actor and as several
moving averages of its weights (the average does not change learning, so one run measures every rate).

Every ``--eval-every`` training episodes the deterministic policy of the online actor and of each average
(``--taus``) is evaluated on the first 100 CrowdNav test cases; at the end on ``--final-cases``. ``--actor-decay f``
decays the actor's rate linearly to ``f`` times its initial value over the episode budget. Writes ``--out`` (JSON)
and the model beside it.

    python experiments/stabiliser_screen.py --human-policy orca --seed 0 --episodes 1000 --actor-decay 0 \\
        --hyperparams "$(cat experiments/results/irrl_stabilisers/setting_K.json)" --out results/screen/K_orca_0.json
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time
from collections.abc import Callable
from typing import Any


def main() -> None:
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_irrl import IRRL
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.evaluation import evaluate_navigation
    from sb3_irrl.wrappers import ResidualActionWrapper

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--human-policy", choices=["sfm", "orca"], required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--hyperparams", default="{}", help="JSON IRRL constructor arguments")
    parser.add_argument("--taus", default="0.001,0.0001", help="averaging rates evaluated beside the online actor")
    parser.add_argument("--eval-every", type=int, default=100)
    parser.add_argument("--final-cases", type=int, default=500)
    parser.add_argument("--actor-decay", type=float, default=None, help="final fraction of the actor's rate")
    parser.add_argument("--residual-scale", type=float, default=0.3)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    th.set_num_threads(1)
    kwargs: dict[str, Any] = json.loads(args.hyperparams)
    taus = [float(t) for t in args.taus.split(",") if t]

    def linear(initial: float, final_fraction: float) -> Callable[[float], float]:
        return lambda progress: initial * (final_fraction + (1.0 - final_fraction) * progress)

    if args.actor_decay is not None:
        kwargs["actor_learning_rate"] = linear(kwargs.get("actor_learning_rate", 3e-4), args.actor_decay)

    def make_env() -> Any:
        return ResidualActionWrapper(
            CrowdNavEnv(human_policy=args.human_policy), SocialForcePolicy(), residual_scale=args.residual_scale
        )

    model = IRRL("GNNPolicy", make_env(), seed=args.seed, **kwargs)
    averages = []
    for _ in taus:
        average = copy.deepcopy(model.actor)
        average.requires_grad_(False)
        average.obs_normalizer = model.policy.obs_normalizer
        averages.append(average)
    eval_env = make_env()
    curve: list[dict[str, Any]] = []

    def evaluate(cases: int) -> dict[str, Any]:
        row: dict[str, Any] = {}
        deployed = model.policy.actor_average
        for name, actor in [("online", None), *((f"ema{t:g}", a) for t, a in zip(taus, averages, strict=True))]:
            model.policy.actor_average = actor
            m = evaluate_navigation(model, eval_env, cases)
            row[name] = [round(m.success_rate, 3), round(m.collision_rate, 3), round(m.nav_time, 2), round(m.return_, 3)]
        model.policy.actor_average = deployed
        model.policy.set_training_mode(True)
        return row

    class Screen(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.episodes = 0
            self.started = time.time()

        def _on_step(self) -> bool:
            online = list(model.actor.parameters())
            for tau, average in zip(taus, averages, strict=True):
                th._foreach_lerp_(list(average.parameters()), online, tau)  # type: ignore[arg-type]
            if self.locals["dones"][0]:
                self.episodes += 1
                model._current_progress_remaining = max(0.0, 1.0 - self.episodes / args.episodes)
                if self.episodes % args.eval_every == 0:
                    row = evaluate(100)
                    row.update(episode=self.episodes, alpha=model._ent_coef_value())
                    row["minutes"] = round((time.time() - self.started) / 60, 1)
                    curve.append(row)
                    print(json.dumps(row), flush=True)
            return self.episodes < args.episodes

    row = evaluate(100)
    row["episode"] = 0
    curve.append(row)
    print(json.dumps(row), flush=True)
    model._update_current_progress_remaining = lambda *_: None  # type: ignore[method-assign]  # by episodes
    model.learn(10**8, callback=Screen())
    final = evaluate(args.final_cases)
    print("FINAL", json.dumps(final), flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as handle:
        json.dump({"args": vars(args), "curve": curve, "final": final}, handle)
    model.save(os.path.splitext(args.out)[0] + ".zip")


if __name__ == "__main__":
    main()
