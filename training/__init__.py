"""Training and evaluation of CrawlerStep-v0 policies.

``python -m training.train`` (PPO) and ``python -m training.evaluate`` (success vs step height).
"""
