# Fine-tuning the shipped policy (crawler_gym/models/ppo_crawler_step, configs/ppo.yaml: 45M steps on 120-190 mm)
# towards 190 mm (issue 7 item 3, a step-height curriculum in two stages): configs/ppo_tall.yaml's task and
# evaluation, a lower constant learning rate so the first updates do not undo the climb it already has.
#   python benchmarks/recipes.py train --config configs/ppo_tall_ft.yaml --out /work/runs/ppo_tall_ft_s0 \
#       --minutes 13 --init crawler_gym/models/ppo_crawler_step
base: ppo_tall.yaml
learning_rate: 1.0e-4
