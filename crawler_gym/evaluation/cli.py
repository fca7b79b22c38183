"""Evaluate crawler_gym policies: success rate vs step height (and vs step friction), belt-speed profiles, the
robustness suite and multi-seed aggregates.

    crawler-gym evaluate --policy baseline --policy crawler_gym/models/ppo_crawler_step/model.zip \\
        [--heights 0.10:0.22:0.005] [--episodes 100] [--step-friction 1.44,1.2] [--ground-friction 0.6,0.5] \\
        [--env-id CrawlerStep-v0] [--env-kwargs '{"obs_noise": 0.01}'] [--out results/evaluation] [--seed 0]
    crawler-gym evaluate robustness --policy ... [--heights 0.165,0.175] (see crawler-gym evaluate robustness -h)
    crawler-gym evaluate seeds --group ppo=runs/s0,runs/s1,... (multi-seed IQM, see crawler-gym evaluate seeds -h)

(``python -m training.evaluate`` in a clone, ``python -m crawler_gym.evaluation.cli`` anywhere: the same.)

This module is the command line only: it parses and validates the options against the evaluated env and calls
``evaluation.evaluate.evaluate_policies`` (what is run and which files it writes is documented there);
``robustness`` and ``seeds`` go to the commands of those modules.

``--refine N``: up to N rounds of three more heights inside a policy's 50 % interval where its success falls
within one grid cell (the fit cannot place the fall inside a cell; ``crawler-gym all`` uses 2).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from ..cli_args import ArgumentParser, parse_friction, parse_range, positive_int
from ..envs.crawler_step import MU_D_LIMITS, START_GAP_LIMITS, STEP_HEIGHT_LIMITS
from ..physics.parameters import PAPER_FAILED_HEIGHT
from ..protocol import (
    DEFAULT_ENV_ID,
    DEFAULT_EPISODES,
    DEFAULT_NUM_ENVS,
    GAP_GRID,
    PAPER_GROUND_FRICTION,
    PAPER_STEP_FRICTION,
)
from . import robustness, seeds
from .evaluate import DEFAULT_FRICTION_MU_D, DEFAULT_HEIGHTS, MAX_REFINE, evaluate_policies
from .runner import GAP_GRID_SPEC, env_config, load_policies

PROG = "crawler-gym evaluate"
#: Subcommands with their own parser: ``crawler-gym evaluate <name> ...``.
SUBCOMMANDS = {"robustness": robustness.main, "seeds": seeds.main}


# ------------------------------------------------------------------------------------------------- arguments
def parse_heights(spec: str) -> np.ndarray:
    """The ``--heights`` spec ``LO:HI:STEP`` [m] as an array, validated against the env's step-height range
    (a step of height 0 is no step: the range is open at 0)."""
    return parse_range(spec, "--heights", STEP_HEIGHT_LIMITS, low_open=True, example=DEFAULT_HEIGHTS)


def parse_env_kwargs(env_id: str, text: str | None) -> dict[str, Any]:
    """``--env-kwargs`` (a JSON object) checked by building the env once: a typo or an out-of-range value is a
    one-line ``ValueError`` (the env's own message)."""
    import gymnasium as gym

    kwargs: dict[str, Any] = {}
    if text:
        try:
            kwargs = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--env-kwargs must be a JSON object, e.g. '{{\"obs_noise\": 0.01}}': {exc}") from None
        if not isinstance(kwargs, dict):
            raise ValueError(f"--env-kwargs must be a JSON object, got {text!r}")
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as exc:
        raise ValueError(f"--env-id: {exc}") from None
    not_ours = f"--env-id {env_id} is not a crawler_gym step env (needs a native vector env and a step config)"
    if spec.vector_entry_point is None:
        raise ValueError(not_ours)
    try:
        cfg = env_config(env_id, kwargs)
    except (TypeError, ValueError) as exc:  # an unknown keyword argument or an out-of-range value
        raise ValueError(f"--env-kwargs: {exc}") from None
    except AttributeError:
        raise ValueError(not_ours) from None
    if not hasattr(cfg, "start_gap_range"):
        raise ValueError(not_ours)
    return kwargs


def build_parser() -> ArgumentParser:
    """The parser of ``crawler-gym evaluate`` (without its subcommands)."""
    ap = ArgumentParser(
        prog=PROG,
        description=__doc__.split("\n\n")[0]
        + f"\n\nSubcommands: 'robustness' and 'seeds' ({PROG} robustness -h, ... seeds -h).",
    )
    ap.add_argument(
        "--policy",
        action="append",
        dest="policies",
        metavar="baseline|PATH",
        help="'baseline' (constant 0.12 m/s) or an SB3 model zip (vecnormalize.pkl beside it); repeatable "
        "(default: baseline)",
    )
    ap.add_argument("--heights", default=DEFAULT_HEIGHTS, metavar="LO:HI:STEP", help="step heights [m], HI included")
    ap.add_argument(
        "--episodes",
        type=positive_int("--episodes"),
        default=DEFAULT_EPISODES,
        help="episodes (start gaps drawn uniformly from the env's range) per height and friction value",
    )
    ap.add_argument(
        "--gaps",
        metavar="LO:HI:STEP",
        help=f"a start-gap grid [m] instead of --episodes random gaps (e.g. {GAP_GRID_SPEC}, {len(GAP_GRID)} gaps)",
    )
    ap.add_argument(
        "--step-friction",
        default="{:g},{:g}".format(*PAPER_STEP_FRICTION),
        metavar="MU_S,MU_D",
        help="step friction [-] (Table 2: concrete)",
    )
    ap.add_argument(
        "--ground-friction",
        default="{:g},{:g}".format(*PAPER_GROUND_FRICTION),
        metavar="MU_S,MU_D",
        help="ground friction [-] (Table 2: plastic tile)",
    )
    ap.add_argument("--env-id", default=DEFAULT_ENV_ID, help="registered env id (with a native vector env)")
    ap.add_argument("--env-kwargs", metavar="JSON", help="env constructor kwargs as a JSON object")
    ap.add_argument("--out", default="results/evaluation", help="output folder")
    ap.add_argument("--seed", type=int, default=0, help="seed of the start-gap draws")
    ap.add_argument(
        "--num-envs", type=positive_int("--num-envs"), default=DEFAULT_NUM_ENVS, help="crawlers simulated at once"
    )
    ap.add_argument(
        "--friction-height",
        type=float,
        default=PAPER_FAILED_HEIGHT,
        help="step height of the friction sweep [m] (the paper's failed height)",
    )
    ap.add_argument(
        "--friction-mu-d",
        default=DEFAULT_FRICTION_MU_D,
        metavar="LO:HI:STEP",
        help="step mu_d values of the friction sweep [-] (mu_s = 1.2 mu_d)",
    )
    ap.add_argument(
        "--friction-episodes",
        type=positive_int("--friction-episodes"),
        help="episodes per friction value (default: --episodes)",
    )
    ap.add_argument(
        "--profile-height",
        type=float,
        help="step height of the speed-profile plot [m] (default: the highest height above 163 mm "
        "where the learned policy succeeds in at least half the episodes)",
    )
    ap.add_argument(
        "--refine",
        type=int,
        default=0,
        metavar="ROUNDS",
        help="rounds of 3 extra heights inside the 50 %% interval where the fall lies within one grid cell",
    )
    ap.add_argument("--no-friction-sweep", action="store_true", help="skip the friction sweep")
    ap.add_argument("--no-profile", action="store_true", help="skip the speed-profile episodes")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars (tqdm) on stderr")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """The command line (see the module docstring); ``argv[0]`` ``robustness`` or ``seeds`` runs that command.
    Returns the summary (also written as summary.json)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:
        return SUBCOMMANDS[argv[0]](argv[1:])
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        heights = parse_heights(args.heights)
        step_friction = parse_friction(args.step_friction, "--step-friction")
        ground_friction = parse_friction(args.ground_friction, "--ground-friction")
        mu_d = None
        if not args.no_friction_sweep:
            mu_d = parse_range(
                args.friction_mu_d, "--friction-mu-d", MU_D_LIMITS, low_open=False, example=DEFAULT_FRICTION_MU_D
            )
            lo, hi = STEP_HEIGHT_LIMITS
            if not lo < args.friction_height <= hi:
                raise ValueError(f"--friction-height must be within ({lo:g}, {hi:g}] m, got {args.friction_height}")
        if not 0 <= args.refine <= MAX_REFINE:
            raise ValueError(f"--refine must be an int in [0, {MAX_REFINE}], got {args.refine}")
        top = STEP_HEIGHT_LIMITS[1]
        if args.profile_height is not None and not 0 < args.profile_height <= top:
            raise ValueError(f"--profile-height must be within (0, {top:g}] m, got {args.profile_height}")
        env_kwargs = parse_env_kwargs(args.env_id, args.env_kwargs)
        gaps = None
        if args.gaps is not None:
            gaps = parse_range(args.gaps, "--gaps", START_GAP_LIMITS, low_open=False, example=GAP_GRID_SPEC)
    except ValueError as exc:
        ap.error(str(exc))
    try:
        policies = load_policies(args.policies or ["baseline"])
    except (OSError, ValueError) as exc:
        ap.error(f"--policy: {exc}")
    return evaluate_policies(
        policies,
        heights,
        args.out,
        episodes=args.episodes,
        gaps=gaps,
        step_friction=step_friction,
        ground_friction=ground_friction,
        env_id=args.env_id,
        env_kwargs=env_kwargs,
        seed=args.seed,
        num_envs=args.num_envs,
        refine=args.refine,
        sweep_friction=mu_d is not None,
        friction_mu_d=mu_d,
        friction_height=args.friction_height,
        friction_episodes=args.friction_episodes,
        profile=not args.no_profile,
        profile_height=args.profile_height,
        progress=not args.no_progress,
    )


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
