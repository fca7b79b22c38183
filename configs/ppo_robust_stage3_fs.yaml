# The robust stage 3 (configs/ppo_robust_stage3.yaml) with a 4-frame observation history (80 ms at 50 Hz), started
# from a policy trained without history (benchmarks/recipes.py --init puts its weights on the newest frame, zeros on
# the older ones: the same actions until training uses the history). Why: on CrawlerStepRandomized-v0 at 175 mm the
# shipped robust policy climbs 84 % of the episodes drawn with no latency and 47 % of those with 60 ms (512
# episodes); a memoryless policy cannot tell how late its commands act, a 4-frame history of command and belt speed
# can.
#   python benchmarks/recipes.py train --config configs/ppo_robust_stage3_fs.yaml --out /work/runs/ppo_robust3fs_tall_s0 \
#       --minutes 70 --init /work/runs/ppo_tall_stage3csel_s1
base: ppo_robust_stage3.yaml
frame_stack: 4
# Measured (seed 0, from /work/runs/ppo_tall_stage3csel_s1, 2 cores shared): the training eval success (randomized
# world, 165-180 mm, 128 episodes) fell from 61 % at 1M steps to 49 % at 12M, while configs/ppo_robust_stage3.yaml
# from the same policy rose from 70 % to 75 % at 17M; stopped at 12M steps. Not the shipped recipe.
