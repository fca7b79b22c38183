# PPO with an observation history (SB3's VecFrameStack): the history-based PPO of the algorithm comparison.
#   python -m training.train --config configs/ppo_history.yaml --out runs/ppo_history
base: ppo.yaml
# The last 4 observations (80 ms at 50 Hz): enough to average sensor noise and see the pitch trend and a
# latency-delayed response, short enough that the MLP input stays small (36).
frame_stack: 4
