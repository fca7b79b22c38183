"""Evaluation of crawler_gym policies on any registered env id.

- ``runner``: policies (``baseline`` or an SB3 zip), scenarios, start gaps from the evaluated env's own config, and
  one batched episode runner over ``gym.make_vec(env_id, ...)``.
- ``statistics``: Wilson intervals, the logistic 50 %-success height with its interval, IQM with stratified
  bootstrap intervals (rliable's definitions).
- ``sweeps``: success vs step height and vs step friction, the speed-profile episodes, CSV files, tables.
- ``robustness``: success at chosen heights under each perturbation alone and all together, with each perturbed
  world's best constant speed as its reference.
- ``plots``: the figures of all of the above (beside ``crawler_gym.plotting``, the reproduction's figures).

The command line is ``crawler-gym evaluate`` (``crawler_gym.training.evaluate``).
"""
