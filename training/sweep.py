"""``python -m training.sweep``: forwards to ``crawler_gym.training.sweep`` (see its docstring)."""

from crawler_gym.training.sweep import main

if __name__ == "__main__":
    main()
