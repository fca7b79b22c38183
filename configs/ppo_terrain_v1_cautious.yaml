# configs/ppo_terrain_v1.yaml with a tip-over charged three metres of progress instead of one: on CrawlerTerrain-v1
# that policy learned full speed (tipping cost no more than holding back); this one is paid to hold.
#   crawler-gym train --config configs/ppo_terrain_v1_cautious.yaml --out runs/ppo_terrain_v1_cautious
base: ppo_terrain_v1.yaml  # the v1 course, its curriculum and the PPO setup
env_kwargs:  # the training task's reward (the env's rules are unchanged)
  failure_penalty: 30.0  # a tip-over or back-off: 3 m of progress reward (the env's default 10 is 1 m)
total_timesteps: 12000000  # the first v1 run's curriculum had levelled off by 2M steps
