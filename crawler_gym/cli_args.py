"""Argument parsing shared by the ``crawler-gym`` commands: one-line errors (exit 2, no usage dump, no
traceback), help that shows every default, and the validators and value parsers the commands share.

A leaf: it imports nothing from crawler_gym, so every layer can use it. Parsers that need an env (its valid
ranges, its kwargs) take those as arguments or live with the command that knows the env.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import Any, NoReturn

import numpy as np

#: The most values one ``LO:HI:STEP`` spec may give (a typo such as a step of 1e-6 is an error, not a long run).
MAX_RANGE_VALUES = 10_000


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
    """Defaults in the help of every option, the description printed as written.

    No default is added where the help already says what the default is (``(default: ...)`` written by hand:
    a default that is None in code but means something, e.g. "the shipped policy"), nor where it is None or
    False (an option without a value, a flag): "(default: None)" says nothing."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "(default" in text or action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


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


# ------------------------------------------------------------------------------------------------- values
def range_spec(lo: float, hi: float, step: float) -> str:
    """The ``LO:HI:STEP`` spec of a grid (two decimals for the ends, as the grids are written in the docs)."""
    return f"{lo:.2f}:{hi:.2f}:{step:g}"


def parse_range(
    spec: str,
    option: str = "--heights",
    limits: tuple[float, float] | None = None,
    low_open: bool = True,
    example: str | None = None,
) -> np.ndarray:
    """``LO:HI:STEP`` as the values LO, LO + STEP, ... up to HI inclusive (within 1e-9).

    Raises ``ValueError`` naming ``option`` and the expected form (with ``example``) for a non-numeric spec,
    LO > HI, STEP <= 0, too many values, or values outside ``limits`` (open at the low end if ``low_open``)."""
    form = f"{option} must be LO:HI:STEP" + (f" (e.g. {example})" if example else "")
    parts = str(spec).split(":")
    if len(parts) != 3:
        raise ValueError(f"{form}, got {spec!r}")
    try:
        lo, hi, step = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{form}, got {spec!r}: not numbers") from None
    if not all(math.isfinite(v) for v in (lo, hi, step)):
        raise ValueError(f"{form}, got {spec!r}: values must be finite")
    if step <= 0:
        raise ValueError(f"{form}, got {spec!r}: STEP must be > 0")
    if lo > hi:
        raise ValueError(f"{form}, got {spec!r}: LO must be <= HI")
    count = int(math.floor((hi - lo) / step + 1e-9)) + 1
    if count > MAX_RANGE_VALUES:
        raise ValueError(f"{form}, got {spec!r}: {count} values, at most {MAX_RANGE_VALUES}")
    values = np.round(lo + step * np.arange(count), 12)
    if limits is not None:
        a, b = limits
        bad = values[(values <= a) | (values > b)] if low_open else values[(values < a) | (values > b)]
        if len(bad):
            rng = f"({a:g}, {b:g}]" if low_open else f"[{a:g}, {b:g}]"
            raise ValueError(f"{form}, got {spec!r}: values must be within the env's valid range {rng}")
    return values


def parse_list(spec: str, option: str, cast: Callable[[str], Any] = float) -> list:
    """A comma list (``H1,H2,...``) cast element-wise; one-line ``ValueError`` naming ``option``."""
    try:
        values = [cast(v) for v in str(spec).split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{option} must be a comma list, got {spec!r}") from None
    if not values:
        raise ValueError(f"{option} must not be empty")
    return values


def parse_friction(spec: str, option: str) -> tuple[float, float]:
    """``MU_S,MU_D`` with 0 <= mu_d <= mu_s <= 5."""
    form = f"{option} must be MU_S,MU_D with 0 <= MU_D <= MU_S <= 5 (e.g. 1.44,1.2)"
    try:
        mu_s, mu_d = (float(p) for p in str(spec).split(","))
    except ValueError:
        raise ValueError(f"{form}, got {spec!r}") from None
    if not (math.isfinite(mu_s) and math.isfinite(mu_d) and 0 <= mu_d <= mu_s <= 5):
        raise ValueError(f"{form}, got {spec!r}")
    return mu_s, mu_d
