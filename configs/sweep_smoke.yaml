# Smoke sweep (tests/test_sweep.py): two tiny trials, two algorithms, on the embedded local Ray.
#   python -m training.sweep --config configs/sweep_smoke.yaml --out /tmp/sweeps
configs: [ppo_smoke.yaml, sac_smoke.yaml]
seeds: [0]
# Shorter than the smoke configs: the test is about the sweep machinery, not the learning.
overrides:
  total_timesteps: 1024
  eval.n_eval_episodes: 4
  eval.eval_freq: 512
num_cpus: 1
out: runs/sweeps
