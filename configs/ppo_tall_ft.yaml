# Fine-tuning the quick recipe's policy (configs/ppo.yaml: 45M steps on 120-190 mm; the shipped default before issue 7)
# towards 190 mm (issue 7 item 3, a step-height curriculum in two stages): configs/ppo_tall.yaml's task and
# evaluation, a lower constant learning rate so the first updates do not undo the climb it already has.
#   python benchmarks/recipes.py train --config configs/ppo_tall_ft.yaml --out /work/runs/ppo_tall_ft_s0 \
#       --minutes 13 --init <a configs/ppo.yaml run>
base: ppo_tall.yaml
learning_rate: 1.0e-4
