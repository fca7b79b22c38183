"""Argument parsing shared by the ``crawler-gym`` commands: one-line errors (exit 2, no usage dump, no
traceback), help that shows every default, and the validators the commands share."""

from __future__ import annotations

import argparse
import math
import sys
from typing import NoReturn


class ArgumentParser(argparse.ArgumentParser):
    """An ``argparse.ArgumentParser`` whose errors are one line on stderr, ``<prog>: error: <message> (see
    <prog> --help)``, exit status 2; help lists each option's default (``ArgumentDefaultsHelpFormatter``)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        msg = " ".join(str(message).split())  # one line, whatever the message held
        self.exit(2, f"{self.prog}: error: {msg} (see {self.prog} --help)\n")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in the help of every option, the description printed as written."""


def positive_int(name: str):
    """An argparse ``type`` for an int >= 1 that names the option in its error."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1, got {v}")
        return v

    return parse


def float_in(name: str, lo: float, hi: float, unit: str = "", low_open: bool = False, high_open: bool = False):
    """An argparse ``type`` for a finite float in [lo, hi] (open ends as flagged) naming the option, the range and
    the unit in its error."""
    u = f" {unit}" if unit else ""
    rng = f"{'(' if low_open else '['}{lo:g}, {hi:g}{')' if high_open else ']'}{u}"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number in {rng}, got {text!r}") from None
        ok = math.isfinite(v) and (v > lo if low_open else v >= lo) and (v < hi if high_open else v <= hi)
        if not ok:
            raise argparse.ArgumentTypeError(f"{name} must be in {rng}, got {text}")
        return v

    return parse


def fail(prog: str, message: str) -> NoReturn:
    """Exit 2 with one line, as ``ArgumentParser.error`` does (for errors found after parsing)."""
    sys.stderr.write(f"{prog}: error: {' '.join(str(message).split())}\n")
    sys.exit(2)
