# Pre-training for the robot adaptation experiment (docs/robot.md): IRRL on the circle crossing with 2 cooperative
# SFM pedestrians, residual 0.3 m/s on the SFM base. A zoo config file, read with
#   sb3-irrl train --method irrl --human-policy sfm --config experiments/robot_pretrain.yml ...
sb3_irrl/CircleCrossingSFM-v0:
  n_timesteps: !!float 6e4
  policy: 'GNNPolicy'
  env_kwargs:
    n_humans: 2
  env_wrapper:
    - sb3_irrl.wrappers.ResidualActionWrapper:
        base_policy: sfm
        residual_scale: 0.3
  learning_rate: !!float 1e-3
  actor_learning_rate: !!float 3e-4
  ent_coef: 'auto_0.01'
  policy_kwargs: "dict(log_std_init=-1.5, log_std_max=-1.0, optimizer_kwargs=dict(betas=(0.9, 0.999)))"
