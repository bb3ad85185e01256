"""rl-zoo3 hyperparameter files, installed as the package data ``sb3_irrl.zoo_configs`` (see sb3_irrl.zoo)."""
