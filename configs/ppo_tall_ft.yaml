# Fine-tuning the quick recipe's policy (configs/ppo.yaml: 45M steps on 120-190 mm) towards 190 mm (a step-height
# curriculum in two stages): configs/ppo_tall.yaml's task and evaluation.
#   python -m training.recipes train --config configs/ppo_tall_ft.yaml --out runs/ppo_tall_ft \
#       --minutes 13 --init <a configs/ppo.yaml run>
base: ppo_tall.yaml
# Lower than ppo_tall.yaml's, so the first updates do not undo the climb the policy already has.
learning_rate: 1.0e-4
