"""Robustness suite: success at chosen step heights under each perturbation alone and all together, each
perturbed world with its own best constant-speed height as the reference.

    crawler-gym evaluate robustness --policy crawler_gym/models/ppo_crawler_step/model.zip \\
        [--heights 0.165,0.17,0.175] [--gaps 0.10:0.35:0.01] [--seeds 0,1] [--perturbations all] \\
        [--speeds 0.1:0.6:0.05] [--out results/robustness]

A perturbation is a world: env constructor kwargs (the env's domain randomization ``randomization=``, fixed values
as degenerate ranges; the scalar ``obs_noise``; or ``params=``) and optionally an actuation delay of whole control
steps applied on the evaluation side (``crawler_gym.policies.DelayedActionPolicy``; the default suite uses the
env's own ``latency_steps``). For every world:

- the policies meet every start gap of ``--gaps`` (a grid over the env's 0.10-0.35 m) at every ``--heights``
  value, once per ``--seeds`` entry (the seed drives the sensor noise and any randomization draws), at the
  paper's concrete step on tile; success with its Wilson 95 % interval;
- the constant-speed reference: for each speed of ``--speeds`` the highest step height climbed in >= 50 % of the
  same gap x seed grid (a batched bisection to ``--tolerance`` in 100-250 mm, all speeds at once; one seed
  where the world has no random draws, since a constant command ignores the sensors), and the best of them.

Outputs in ``--out``: ``robustness.csv`` (``ROBUSTNESS_COLUMNS``, one row per world x policy x height),
``reference.csv`` (``REFERENCE_COLUMNS``, one row per world x speed), ``robustness.json`` (settings, worlds,
both tables) and ``robustness.png`` (a heat map with the intervals and each world's reference height).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..physics import DEFAULT_PARAMS, CrawlerParams
from .runner import DEFAULT_ENV_ID, NamedPolicy, Scenario, env_config, progress_bar, run_episodes
from .sweeps import DEFAULT_GROUND_FRICTION, DEFAULT_STEP_FRICTION, table_row, write_csv

ROBUSTNESS_COLUMNS = (
    "perturbation",
    "policy",
    "step_height_m",
    "episodes",
    "successes",
    "success_rate",
    "ci_low",
    "ci_high",
    "reference_height_m",
    "reference_speed_m_s",
)
REFERENCE_COLUMNS = ("perturbation", "speed_m_s", "height_m", "episodes_per_height")
DEFAULT_HEIGHTS = (0.165, 0.170, 0.175)
DEFAULT_GAPS = "0.10:0.35:0.01"
DEFAULT_SPEEDS = "0.1:0.6:0.05"
#: Bracket of the constant-speed reference search [m] and its resolution.
REFERENCE_BRACKET = (0.10, 0.25)
REFERENCE_TOLERANCE = 0.0025


# -------------------------------------------------------------------------------------------------- worlds
@dataclass(frozen=True)
class Perturbation:
    """One perturbed world: env kwargs plus an evaluation-side action delay [control steps]."""

    name: str
    description: str
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    action_delay_steps: int = 0

    def to_dict(self) -> dict[str, Any]:
        kw = {}
        for k, v in self.env_kwargs.items():
            if isinstance(v, CrawlerParams):
                v = _params_diff(v)
            elif hasattr(v, "__dataclass_fields__"):
                v = {f: getattr(v, f) for f in v.__dataclass_fields__}
            kw[k] = v
        return {"name": self.name, "description": self.description, "env_kwargs": kw,
                "action_delay_steps": self.action_delay_steps}  # fmt: skip


def _params_diff(p: CrawlerParams) -> dict[str, Any]:
    """The fields of ``p`` that differ from ``DEFAULT_PARAMS`` (for the JSON record of a world)."""
    out = {}
    for group in ("geometry", "contact", "motor"):
        a, b = getattr(p, group), getattr(DEFAULT_PARAMS, group)
        for name in a.__dataclass_fields__:
            if getattr(a, name) != getattr(b, name):
                out[f"{group}.{name}"] = getattr(a, name)
    return {"params": out}


def scaled_params(base: CrawlerParams = DEFAULT_PARAMS, mass: float = 1.0, contact_k: float = 1.0,
                  max_accel: float = 1.0) -> CrawlerParams:  # fmt: skip
    """``base`` with its mass, contact stiffness k and motor max_accel multiplied (validated by the dataclasses)."""
    return replace(
        base,
        geometry=replace(base.geometry, mass=base.geometry.mass * mass),
        contact=replace(base.contact, k=base.contact.k * contact_k),
        motor=replace(base.motor, max_accel=base.motor.max_accel * max_accel),
    )


def control_steps(seconds: float, env_id: str = DEFAULT_ENV_ID) -> int:
    """A delay [s] in whole control steps of ``env_id`` (rounded)."""
    return int(round(seconds / env_config(env_id).control_dt))


def default_suite(env_id: str = DEFAULT_ENV_ID) -> list[Perturbation]:
    """The worlds of issue 7, through the env's domain randomization (contract B, ``randomization=``):

    - ``none``: the nominal world;
    - fixed perturbations (the issue's table): sensor noise 0.01 / 0.03 (the scalar ``obs_noise``: that std in
      each component's unit), max_accel x0.7, mass x0.8, contact k x2, a 60 ms actuation latency;
    - each range of ``CrawlerStepRandomized-v0`` (``EVERYTHING_TOGETHER``) alone, drawn per episode: the sensor
      noise, the latency (0-60 ms), max_accel x0.7-1.3, mass and inertia x0.8-1.2, contact k and b x0.5-2, the CG
      offsets;
    - ``all_together``: ``EVERYTHING_TOGETHER`` itself."""
    from ..envs.randomization import EVERYTHING_TOGETHER as E

    delay = control_steps(0.060, env_id)

    def fixed(name: str, description: str, **rand: Any) -> Perturbation:
        return Perturbation(name, description, {"randomization": rand})

    return [
        Perturbation("none", "nominal world"),
        Perturbation("obs_noise_0.01", "sensor noise std 0.01 (each component's unit)", {"obs_noise": 0.01}),
        Perturbation("obs_noise_0.03", "sensor noise std 0.03 (each component's unit)", {"obs_noise": 0.03}),
        fixed("max_accel_x0.7", "motor max_accel x0.7", max_accel_scale=(0.7, 0.7)),
        fixed("mass_x0.8", "mass x0.8 (inertia unchanged)", mass_scale=(0.8, 0.8)),
        fixed("contact_k_x2", "contact stiffness k x2", contact_k_scale=(2.0, 2.0)),
        fixed("latency_60ms", f"actuation latency {delay} control steps (60 ms)", latency_steps=(delay, delay)),
        fixed("rand_sensor_noise", "EVERYTHING_TOGETHER's per-component sensor noise", obs_noise_std=E.obs_noise_std),
        fixed(
            "rand_latency",
            f"latency {E.latency_steps[0]}-{E.latency_steps[1]} control steps",
            latency_steps=E.latency_steps,
        ),  # fmt: skip
        fixed("rand_max_accel", "max_accel x{:g}-{:g}".format(*E.max_accel_scale), max_accel_scale=E.max_accel_scale),
        fixed(
            "rand_mass_inertia",
            "mass and inertia x{:g}-{:g}".format(*E.mass_scale),
            mass_scale=E.mass_scale,
            inertia_scale=E.inertia_scale,
        ),  # fmt: skip
        fixed(
            "rand_contact",
            "contact k and b x{:g}-{:g}".format(*E.contact_k_scale),
            contact_k_scale=E.contact_k_scale,
            contact_b_scale=E.contact_b_scale,
        ),  # fmt: skip
        fixed(
            "rand_cg",
            "CG offset {:+g}..{:+g} m forward, {:+g}..{:+g} m up".format(*E.cg_forward_offset, *E.cg_up_offset),
            cg_forward_offset=E.cg_forward_offset,
            cg_up_offset=E.cg_up_offset,
        ),  # fmt: skip
        Perturbation(
            "all_together", "CrawlerStepRandomized-v0's ranges (EVERYTHING_TOGETHER)", {"randomization": E}
        ),  # fmt: skip
    ]


def select(suite: Sequence[Perturbation], names: str) -> list[Perturbation]:
    """``all`` or a comma list of world names (one-line ``ValueError`` naming the unknown ones)."""
    if names.strip() == "all":
        return list(suite)
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    known = {p.name: p for p in suite}
    bad = [n for n in wanted if n not in known]
    if bad or not wanted:
        raise ValueError(f"--perturbations: unknown {', '.join(bad) or '(none given)'}; allowed: all or "
                         f"{', '.join(known)}")  # fmt: skip
    return [known[n] for n in wanted]


# ---------------------------------------------------------------------------------------------- policies
class _SpeedPerScenario:
    """A constant belt speed per scenario (``bind_batch`` tells which scenario each sub-env runs)."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions = np.asarray(actions, dtype=np.float32)
        self._batch = self.actions[:1]

    def bind_batch(self, ids: np.ndarray) -> None:
        self._batch = self.actions[ids].reshape(-1, 1)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self._batch.copy(), state


def _has_random_draws(world: Perturbation) -> bool:
    """Whether episodes of ``world`` differ between seeds for a policy that ignores its observations: a physics
    or latency range that is not a single value (sensor noise and bias do not matter to such a policy)."""
    from ..envs.randomization import DomainRandomization

    rnd = DomainRandomization.coerce(world.env_kwargs.get("randomization"))
    names = ("mass_scale", "inertia_scale", "contact_k_scale", "contact_b_scale", "max_accel_scale",
             "max_speed_scale", "cg_forward_offset", "cg_up_offset", "latency_steps")  # fmt: skip
    return any(getattr(rnd, n)[0] != getattr(rnd, n)[1] for n in names)


def _delayed(policy: Any, steps: int) -> Any:
    if steps <= 0:
        return policy
    from ..policies import DelayedActionPolicy

    inner = DelayedActionPolicy(policy, steps)
    if hasattr(policy, "bind_batch"):
        inner.bind_batch = policy.bind_batch  # type: ignore[attr-defined]
    return inner


# -------------------------------------------------------------------------------------------------- suite
def _scenarios(heights: Sequence[float], gaps: np.ndarray, seeds: Sequence[int]) -> list[tuple[float, float, int]]:
    return [(float(h), float(g), int(s)) for h in heights for s in seeds for g in gaps]


def _run(policy, cells: list[tuple[float, float, int]], world: Perturbation, env_id: str, num_envs: int,
         step_friction, ground_friction, bar) -> np.ndarray:  # fmt: skip
    """Success of ``policy`` on (height, gap, seed) cells in ``world``; one runner call per seed (the seed is the
    vector env's reset seed, so each seed's episodes get their own noise and draws)."""
    success = np.zeros(len(cells), dtype=bool)
    kwargs = dict(world.env_kwargs)
    for seed in sorted({c[2] for c in cells}):
        idx = [i for i, c in enumerate(cells) if c[2] == seed]
        scen = [Scenario(cells[i][0], step_friction, ground_friction, cells[i][1]) for i in idx]
        pol = policy
        if isinstance(policy, _SpeedPerScenario):
            pol = _SpeedPerScenario(policy.actions[idx])
        res = run_episodes(_delayed(pol, world.action_delay_steps), scen, num_envs=num_envs, env_id=env_id,
                           env_kwargs=kwargs, seed=1_000_003 * seed, progress=bar)  # fmt: skip
        success[idx] = res["success"]
    return success


def constant_speed_reference(
    world: Perturbation,
    speeds: np.ndarray,
    gaps: np.ndarray,
    seeds: Sequence[int],
    env_id: str = DEFAULT_ENV_ID,
    num_envs: int = 256,
    step_friction=DEFAULT_STEP_FRICTION,
    ground_friction=DEFAULT_GROUND_FRICTION,
    bracket: tuple[float, float] = REFERENCE_BRACKET,
    tolerance: float = REFERENCE_TOLERANCE,
    bar: Any = None,
) -> dict[float, float | None]:
    """For each constant speed [m/s]: the highest step height [m] climbed in at least half of the gap x seed
    grid, bisected to ``tolerance`` in ``bracket`` (None if even the bracket's low end fails; its high end if
    that is climbed). All speeds advance together, 3 heights each per round (the bracket shrinks 4-fold)."""
    cfg = env_config(env_id, world.env_kwargs)
    umax = cfg.params.motor.max_speed
    if not _has_random_draws(world):
        # A constant command ignores the observations, and without randomization nothing else differs between
        # seeds: one seed gives the same episodes as all of them.
        seeds = list(seeds)[:1]
    lo = np.full(len(speeds), bracket[0])
    hi = np.full(len(speeds), bracket[1])
    n_cell = len(gaps) * len(seeds)

    def rates(ids: np.ndarray, hs: np.ndarray) -> np.ndarray:
        """Success rates (len(ids), m) of speeds ``ids`` at their heights ``hs`` (len(ids), m)."""
        cells, acts = [], []
        for i, row in zip(ids, hs, strict=True):
            cells += _scenarios(row, gaps, seeds)
            acts += [speeds[i] / umax] * (len(row) * n_cell)
        ok = _run(_SpeedPerScenario(np.array(acts)), cells, world, env_id, num_envs, step_friction,
                  ground_friction, bar)  # fmt: skip
        return ok.reshape(len(ids), hs.shape[1], n_cell).mean(axis=2)

    every = np.arange(len(speeds))
    r = rates(every, np.stack([lo, hi], axis=1))
    result: dict[float, float | None] = {}
    open_ = np.ones(len(speeds), dtype=bool)
    for i, v in enumerate(speeds):
        if r[i, 0] < 0.5:
            result[float(v)], open_[i] = None, False
        elif r[i, 1] >= 0.5:
            result[float(v)], open_[i] = float(hi[i]), False
    while open_.any():
        ids = np.flatnonzero(open_)
        hs = np.stack([np.linspace(lo[i], hi[i], 5)[1:-1] for i in ids])
        rr = rates(ids, hs)
        for row, i in enumerate(ids):
            # The first height (going up) below 50 % closes the bracket, as climb_threshold does.
            fail = np.flatnonzero(rr[row] < 0.5)
            j = int(fail[0]) if len(fail) else hs.shape[1]
            lo[i] = hs[row, j - 1] if j > 0 else lo[i]
            hi[i] = hs[row, j] if j < hs.shape[1] else hi[i]
            if hi[i] - lo[i] <= tolerance:
                open_[i] = False
    for i, v in enumerate(speeds):
        result.setdefault(float(v), float(np.round(lo[i], 6)))
    return result


def run_suite(
    policies: Sequence[NamedPolicy],
    worlds: Sequence[Perturbation],
    heights: Sequence[float],
    gaps: np.ndarray,
    seeds: Sequence[int],
    speeds: np.ndarray | None,
    env_id: str = DEFAULT_ENV_ID,
    num_envs: int = 256,
    step_friction=DEFAULT_STEP_FRICTION,
    ground_friction=DEFAULT_GROUND_FRICTION,
    tolerance: float = REFERENCE_TOLERANCE,
    progress: bool = False,
    log=print,
) -> tuple[list[dict], list[dict]]:
    """(robustness rows, reference rows) of every world; ``speeds`` None: no reference search."""
    rows, refs = [], []
    cells = _scenarios(heights, gaps, seeds)
    n_cell = len(gaps) * len(seeds)
    for world in worlds:
        t0 = time.perf_counter()
        ref_h, ref_v = None, None
        if speeds is not None:
            with progress_bar(None, f"{world.name}: constant-speed reference", progress) as bar:
                per_speed = constant_speed_reference(world, speeds, gaps, seeds, env_id, num_envs, step_friction,
                                                     ground_friction, tolerance=tolerance, bar=bar)  # fmt: skip
            for v, h in per_speed.items():
                n_ref = len(gaps) * (len(seeds) if _has_random_draws(world) else 1)
                refs.append({"perturbation": world.name, "speed_m_s": v, "height_m": h, "episodes_per_height": n_ref})
            climbed = {v: h for v, h in per_speed.items() if h is not None}
            if climbed:
                ref_v = max(climbed, key=lambda v: (climbed[v], -v))
                ref_h = climbed[ref_v]
        with progress_bar(len(cells) * len(policies), f"{world.name}: policies", progress) as bar:
            for pol in policies:
                ok = _run(pol.policy, cells, world, env_id, num_envs, step_friction, ground_friction, bar)
                for j, h in enumerate(heights):
                    row = table_row(pol.label, "step_height_m", float(h), ok[j * n_cell : (j + 1) * n_cell])
                    row.update(perturbation=world.name, reference_height_m=ref_h, reference_speed_m_s=ref_v)
                    rows.append(row)
        cells_txt = ", ".join(
            f"{r['policy']} {r['step_height_m'] * 1e3:.1f} mm {100 * r['success_rate']:.0f} %"
            for r in rows if r["perturbation"] == world.name
        )  # fmt: skip
        ref_txt = f"{ref_h * 1e3:.1f} mm at {ref_v:g} m/s" if ref_h is not None else "none climbs"
        log(f"  {world.name}: {cells_txt}; constant-speed reference {ref_txt} ({time.perf_counter() - t0:.0f} s)")
    return rows, refs


# ---------------------------------------------------------------------------------------------------- CLI
def _parse_list(spec: str, option: str, cast=float) -> list:
    try:
        values = [cast(v) for v in str(spec).split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{option} must be a comma list, got {spec!r}") from None
    if not values:
        raise ValueError(f"{option} must not be empty")
    return values


def build_parser():
    from ..cli_args import ArgumentParser, positive_int

    ap = ArgumentParser(prog="crawler-gym evaluate robustness", description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", action="append", dest="policies", metavar="baseline|PATH",
                    help="'baseline' (constant 0.12 m/s) or an SB3 model zip; repeatable (default: the shipped "
                    "policy)")  # fmt: skip
    ap.add_argument("--heights", default=",".join(f"{h:g}" for h in DEFAULT_HEIGHTS), metavar="H1,H2,...|LO:HI:STEP",
                    help="step heights [m] of the policy cells")  # fmt: skip
    ap.add_argument("--gaps", default=DEFAULT_GAPS, metavar="LO:HI:STEP", help="start-gap grid [m]")
    ap.add_argument("--seeds", default="0,1", metavar="S1,S2,...", help="seeds (sensor noise, draws) per gap")
    ap.add_argument("--perturbations", default="all", metavar="all|NAME,...",
                    help=f"worlds to evaluate: {', '.join(p.name for p in default_suite())}")  # fmt: skip
    ap.add_argument("--speeds", default=DEFAULT_SPEEDS, metavar="LO:HI:STEP",
                    help="constant belt speeds [m/s] of the reference search")  # fmt: skip
    ap.add_argument("--tolerance", type=float, default=REFERENCE_TOLERANCE, help="reference height resolution [m]")
    ap.add_argument("--no-reference", action="store_true", help="skip the constant-speed reference search")
    ap.add_argument("--num-envs", type=positive_int("--num-envs"), default=256, help="crawlers simulated at once")
    ap.add_argument("--out", default="results/robustness", help="output folder")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars (tqdm) on stderr")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    import crawler_gym

    from ..envs.crawler_step import START_GAP_LIMITS, STEP_HEIGHT_LIMITS
    from ..policies import shipped_model
    from ..training.evaluate import parse_range
    from .plots import plot_robustness
    from .runner import load_policies

    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        if ":" in args.heights:
            heights = parse_range(args.heights, "--heights", STEP_HEIGHT_LIMITS).tolist()
        else:
            heights = _parse_list(args.heights, "--heights")
            lo, hi = STEP_HEIGHT_LIMITS
            if not all(math.isfinite(h) and lo < h <= hi for h in heights):
                raise ValueError(f"--heights must be within ({lo:g}, {hi:g}] m, got {args.heights}")
        gaps = parse_range(args.gaps, "--gaps", START_GAP_LIMITS, low_open=False)
        seeds = _parse_list(args.seeds, "--seeds", int)
        if len(set(seeds)) != len(seeds) or min(seeds) < 0:
            raise ValueError(f"--seeds must be distinct ints >= 0, got {args.seeds}")
        speeds = None
        if not args.no_reference:
            umax = DEFAULT_PARAMS.motor.max_speed
            speeds = parse_range(args.speeds, "--speeds", (0.0, umax), low_open=True)
        if not 1e-5 <= args.tolerance <= 0.05:
            raise ValueError(f"--tolerance must be in [1e-05, 0.05] m, got {args.tolerance}")
        worlds = select(default_suite(), args.perturbations)
    except ValueError as exc:
        ap.error(str(exc))
    specs = args.policies or [str(shipped_model())]
    try:
        policies = load_policies(specs)
    except (OSError, ValueError) as exc:
        ap.error(f"--policy: {exc}")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print(
        f"robustness: {len(worlds)} worlds x {len(policies)} policies x {len(heights)} heights x {len(gaps)} gaps "
        f"x {len(seeds)} seeds" + ("" if speeds is None else f"; reference over {len(speeds)} constant speeds")
    )
    rows, refs = run_suite(policies, worlds, heights, gaps, seeds, speeds, num_envs=args.num_envs,
                           tolerance=args.tolerance, progress=not args.no_progress)  # fmt: skip
    write_csv(out / "robustness.csv", rows, ROBUSTNESS_COLUMNS)
    write_csv(out / "reference.csv", refs, REFERENCE_COLUMNS)
    plot_robustness(
        rows,
        out / "robustness.png",
        f"success under perturbations\n({len(gaps)} gaps x {len(seeds)} seeds a cell; Wilson 95 % CI in brackets)",
    )
    summary = {
        "crawler_gym_version": crawler_gym.__version__,
        "settings": {"heights_m": heights, "gaps_m": gaps.tolist(), "seeds": seeds,
                     "speeds_m_s": None if speeds is None else speeds.tolist(), "tolerance_m": args.tolerance,
                     "step_friction": DEFAULT_STEP_FRICTION, "ground_friction": DEFAULT_GROUND_FRICTION,
                     "policies": {p.label: p.source for p in policies}},
        "worlds": [w.to_dict() for w in worlds],
        "table": [{k: r[k] for k in ROBUSTNESS_COLUMNS} for r in rows],
        "reference": refs,
        "wall_time_s": time.perf_counter() - t0,
    }  # fmt: skip
    (out / "robustness.json").write_text(json.dumps(summary, indent=2))
    print(format_table(rows))
    print(f"written to {out}/ in {summary['wall_time_s']:.0f} s")
    return summary


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table: one line per world, a column per policy x height (rate and Wilson interval), the
    world's constant-speed reference last."""
    worlds = list(dict.fromkeys(r["perturbation"] for r in rows))
    cols = list(dict.fromkeys((r["policy"], float(r["step_height_m"])) for r in rows))
    by = {(r["perturbation"], r["policy"], float(r["step_height_m"])): r for r in rows}
    head = ["perturbation", *(f"{p} {h * 1e3:g} mm" for p, h in cols), "constant-speed reference"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for w in worlds:
        cells = []
        for p, h in cols:
            r = by.get((w, p, h))
            cells.append("" if r is None else f"{100 * r['success_rate']:.0f} % ({100 * r['ci_low']:.0f}-"
                         f"{100 * r['ci_high']:.0f})")  # fmt: skip
        any_row = next(r for r in rows if r["perturbation"] == w)
        rh, rv = any_row.get("reference_height_m"), any_row.get("reference_speed_m_s")
        cells.append("-" if rh is None else f"{rh * 1e3:.1f} mm at {rv:g} m/s")
        lines.append(f"| {w} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
