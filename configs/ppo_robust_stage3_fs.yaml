# The robust stage 3 (configs/ppo_robust_stage3.yaml) with observation history, started from a policy trained
# without history (--init puts its weights on the newest frame, zeros on the older ones: the same actions until
# training uses the history). Not a shipped recipe: its training evaluation fell where ppo_robust_stage3.yaml's rose.
#   python -m training.recipes train --config configs/ppo_robust_stage3_fs.yaml --out runs/ppo_robust_stage3_fs \
#       --minutes 70 --init <a selected nominal stage-3 policy>
base: ppo_robust_stage3.yaml
# The last 4 observations (80 ms at 50 Hz): a memoryless policy cannot tell how late its commands act (the
# randomized world's latency), a history of command and belt speed can.
frame_stack: 4
