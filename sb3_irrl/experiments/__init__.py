"""Experiments of the paper (Table I and its figures): ``sb3-irrl train / evaluate / benchmark / plot``.

* :mod:`~sb3_irrl.experiments.methods`: method name -> model and environments (hyperparameters from the zoo files)
* :mod:`~sb3_irrl.experiments.runner`: one run (:class:`RunSpec`, :func:`run_experiment`): curves, final evaluation,
  checkpoints and resume
* :mod:`~sb3_irrl.experiments.grid`: the grid in parallel (worker processes or Ray), skip and resume
* :mod:`~sb3_irrl.experiments.report`: tables (Markdown, CSV, JSON) in the paper's format
* :mod:`~sb3_irrl.experiments.plots`: figures
* :mod:`~sb3_irrl.experiments.commands`: the command-line sub-commands

Nothing heavy is imported here (the command line must start fast); import the submodules. See docs/experiments.md.
"""
