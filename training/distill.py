"""``python -m training.distill``: forwards to ``crawler_gym.training.distill`` (see its docstring)."""

import sys

from crawler_gym.training.distill import main

if __name__ == "__main__":
    main(sys.argv[1:])
