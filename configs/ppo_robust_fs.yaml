# The robust recipe with observation history: configs/ppo_robust.yaml's task (CrawlerStepRandomized-v0, 140-195 mm),
# trained from scratch.
#   python -m training.recipes train --config configs/ppo_robust_fs.yaml --out runs/ppo_robust_fs --minutes 35
base: ppo_robust.yaml
# The last 4 observations (80 ms at 50 Hz): a memoryless policy loses most to sensor noise and cannot see its own
# 0-60 ms actuation latency; a short history can average the one and see the other.
frame_stack: 4
# Constant: the run is stopped by a wall-clock budget.
learning_rate: 3.0e-4
