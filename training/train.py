"""``python -m training.train``: forwards to ``crawler_gym.training.train`` (see its docstring)."""

from crawler_gym.training.train import main

if __name__ == "__main__":
    main()
