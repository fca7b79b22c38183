"""``python -m training.recipes``: forwards to ``crawler_gym.training.recipes_cli`` (see its docstring)."""

from crawler_gym.training.recipes_cli import main

if __name__ == "__main__":
    main()
