"""``python -m training.train``: forwards to ``crawler_gym.training.cli`` (see its docstring)."""

from crawler_gym.training.cli import main

if __name__ == "__main__":
    main()
