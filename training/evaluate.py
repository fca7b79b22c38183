"""``python -m training.evaluate``: the ``crawler-gym evaluate`` command (``crawler_gym.evaluation.cli``, see its
docstring)."""

import sys

from crawler_gym.evaluation.cli import main

if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
