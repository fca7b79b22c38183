"""Training and evaluation of crawler_gym policies (Stable-Baselines3).

``crawler-gym train`` / ``python -m crawler_gym.training.train`` and ``crawler-gym evaluate`` /
``python -m crawler_gym.training.evaluate``; in a clone of the repository ``python -m training.train`` and
``python -m training.evaluate`` are the same commands.
"""
