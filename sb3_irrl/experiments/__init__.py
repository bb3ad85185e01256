"""Experiments of the paper: ``sb3-irrl train / evaluate / benchmark / plot`` (Table I and its figures) and
``sb3-irrl online`` (Table II, learning on the robot).

* :mod:`~sb3_irrl.experiments.hyperparams`: the packaged zoo files read without rl-zoo3 (:func:`load_hyperparams`)
* :mod:`~sb3_irrl.experiments.methods`: method name -> model and environments (hyperparameters from the zoo files)
* :mod:`~sb3_irrl.experiments.spec`: what one run is (:class:`~sb3_irrl.experiments.spec.RunSpec`)
* :mod:`~sb3_irrl.experiments.runner`: one run (:func:`run_experiment`): its record, final evaluation and files;
  :mod:`~sb3_irrl.experiments.trainer`: its training (curves, checkpoints and resume);
  :mod:`~sb3_irrl.experiments.run_files`: the files' formats
* :mod:`~sb3_irrl.experiments.grid`: the grid in parallel (worker processes or Ray), skip and resume
* :mod:`~sb3_irrl.experiments.report`: tables (Markdown, CSV, JSON) in the paper's format
* :mod:`~sb3_irrl.experiments.plots`: figures
* :mod:`~sb3_irrl.experiments.online`: evaluate, learn with IRRL, evaluate again on the robot
  (:mod:`~sb3_irrl.experiments.online_log`: its files and Table II)
* :mod:`~sb3_irrl.experiments.commands`: the command-line sub-commands (:mod:`~sb3_irrl.experiments.options`: the
  options they share and the checks of path arguments)

Nothing heavy is imported here (the command line must start fast); import the submodules. See docs/experiments.md.
"""
