"""Evaluation of crawler_gym policies on any registered env id.

- ``evaluate``: the one evaluation every command calls (``evaluate_policies``): the height sweep with the 50 %
  height, the friction sweep, the speed profiles, their files and summary.
- ``runner``: policies (``baseline`` or an SB3 zip), scenarios, start gaps from the evaluated env's own config, and
  one batched episode runner over ``gym.make_vec(env_id, ...)``.
- ``statistics``: Wilson intervals, the logistic 50 %-success height with its interval, IQM with stratified
  bootstrap intervals (rliable's definitions).
- ``sweeps``: success vs step height and vs step friction, the speed-profile episodes, CSV files, tables.
- ``robustness``: success at chosen heights under each perturbation alone and all together, with each perturbed
  world's best constant speed as its reference.
- ``worlds``: the perturbed worlds of the robustness suite (env kwargs and an evaluation-side action delay).
- ``seeds``: multi-seed aggregates (IQM over runs) and learning curves.
- ``terrain_sweeps``: success vs stair rise and vs course difficulty.
- ``plots``: the figures of all of the above (beside ``crawler_gym.plotting``, the reproduction's figures).
- ``cli``: the command line ``crawler-gym evaluate`` (and its ``robustness`` and ``seeds`` subcommands).

Defaults shared with the other layers (env id, gap grid, frictions, batch size, episodes) come from
``crawler_gym.protocol``. The evaluation imports the physics, the envs and the policies, never the training.
"""
