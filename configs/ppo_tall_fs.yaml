# configs/ppo_tall.yaml with observation history: the last 4 observations (80 ms at 50 Hz) through SB3's
# VecFrameStack, so the policy can read pitch and belt-speed trends (the history-based PPO at equal wall clock).
base: ppo_tall.yaml
frame_stack: 4
