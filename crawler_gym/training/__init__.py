"""Training of crawler_gym policies (Stable-Baselines3): configs, the experiment, its run folder and callbacks,
sweeps, and the recipes (budgeted and warm-started stages, checkpoint selection, reports).

- ``config``: configs and their validation; ``train``: the experiment (``train()``); ``run_folder``: a run's files;
  ``callbacks``: the SB3 callbacks; ``cli``: ``crawler-gym train`` / ``python -m crawler_gym.training.cli``.
- ``sweep``: seeds x algorithms x configs on Ray Tune (``python -m crawler_gym.training.sweep``).
- ``recipes`` (stages, chain totals), ``weights`` (warm starts), ``selection`` (gap grid, checkpoint selection),
  ``reports`` (aggregates, curves, robustness, attribution); ``recipes_cli``: ``python -m
  crawler_gym.training.recipes_cli``.

In a clone of the repository ``python -m training.train``, ``python -m training.sweep`` and ``python -m
training.recipes`` are the same commands.
"""
