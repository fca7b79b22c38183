# PPO on CrawlerTerrain-v1 (the course on the extended difficulty scale): configs/ppo_terrain.yaml from scratch on the
# harder levels.
#   crawler-gym train --config configs/ppo_terrain_v1.yaml --out runs/ppo_terrain_v1
base: ppo_terrain.yaml  # the course task, its curriculum and the PPO setup
env_id: CrawlerTerrain-v1
progress_bar: false  # an unattended run: the log lines, not a bar
total_timesteps: 30000000  # the linear rate decay's length; the curriculum's mean level shows whether it suffices
eval:  # uniformly drawn difficulties, as the sweeps measure, in one batch
  n_envs: 128  # one batch per evaluation
  n_eval_episodes: 128  # one course per crawler
