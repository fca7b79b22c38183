"""Repository entry points: ``python -m training.train``, ``python -m training.sweep``, ``python -m
training.recipes`` and ``python -m training.evaluate``.

The code lives in ``crawler_gym.training`` (so an installed crawler_gym claims no generic top-level name); these
modules only forward to it. This folder is not part of the installed distribution.
"""
