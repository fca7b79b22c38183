# The robust recipe with observation history (issue 7 item 3): configs/ppo_robust.yaml's task (CrawlerStepRandomized-v0,
# 140-195 mm) with the last 4 observations (80 ms at 50 Hz) through SB3's VecFrameStack, trained from scratch. Why:
# the shipped robust policy (no history) loses most at 175 mm to sensor noise (81 % at noise 0.01, 35 % at 0.03)
# and cannot see its own 0-60 ms actuation latency in one observation; a short history lets it average the noise and
# see the delayed response. Constant learning rate: the run is stopped by a wall-clock budget.
#   python benchmarks/recipes.py train --config configs/ppo_robust_fs.yaml --out /work/runs/ppo_robust_fs_s0 --minutes 35
base: ppo_robust.yaml
frame_stack: 4
learning_rate: 3.0e-4
