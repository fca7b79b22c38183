# TQC (sb3-contrib) on CrawlerStep-v0: SAC with truncated quantile critics (configs/sac.yaml, inherited below).
#   python -m training.train --config configs/tqc.yaml --out runs/tqc
base: sac.yaml
algo: TQC
policy_kwargs:
  # sb3-contrib's defaults, written out: 25 quantiles, 2 critics.
  n_quantiles: 25
  n_critics: 2
# Drop the top 2 of 25 quantiles per net (the TQC paper's and sb3-contrib's default): counters Q over-estimation,
# which on this task would over-value risky fast approaches that tip.
top_quantiles_to_drop_per_net: 2
# About ppo.yaml's wall-clock time: fewer steps than sac.yaml's, since 25 quantiles x 2 critics cost several times
# SAC's gradient step.
total_timesteps: 700000
