"""``python -m training.evaluate``: forwards to ``crawler_gym.training.evaluate`` (see its docstring)."""

import sys

from crawler_gym.training.evaluate import main

if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
