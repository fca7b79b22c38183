# The algorithm comparison: PPO, history-based PPO, RecurrentPPO, SAC and TQC, 3 seeds each, each at its config's
# budget (the configs set total_timesteps for about equal wall clock).
#   python -m training.sweep --config configs/sweep_algos.yaml               # embedded local Ray
#   python -m training.sweep --config configs/sweep_algos.yaml --address auto  # a running Ray cluster
configs: [ppo.yaml, ppo_history.yaml, recurrent_ppo.yaml, sac.yaml, tqc.yaml]
seeds: [0, 1, 2]
# Every trial single-threaded (torch_threads: 1 in the configs): one CPU each, as many at once as there are cores.
num_cpus: 1
out: runs/sweeps
