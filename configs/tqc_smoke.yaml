# Smoke test of TQC (tests/test_training.py): the SAC smoke config with TQC's quantile critics.
base: sac_smoke.yaml
algo: TQC
policy_kwargs:
  n_quantiles: 5
top_quantiles_to_drop_per_net: 1
