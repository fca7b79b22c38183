"""Policies, scenarios and the one batched episode runner of the evaluation, for any registered env id.

The runner builds its env with ``gym.make_vec(env_id, num_envs=..., **env_kwargs)`` (the registry decides the class)
and reads only what a user of the env reads: observations, the step ``infos`` and ``final_info``, the public
``config`` of the env (for its start-gap range and motor limits) and ``dt``.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict, overload

import numpy as np

from ..cli_args import range_spec
from ..protocol import DEFAULT_ENV_ID, DEFAULT_NUM_ENVS, GAP_GRID, GAP_GRID_STEP

# DEFAULT_ENV_ID is also imported from here by other layers (its home is crawler_gym.protocol).

#: The protocol's start-gap grid (``protocol.GAP_GRID``) as the ``LO:HI:STEP`` spec the commands take.
GAP_GRID_SPEC = range_spec(float(GAP_GRID[0]), float(GAP_GRID[-1]), GAP_GRID_STEP)
#: Columns of the time series ``run_episodes(..., record=i)`` returns (state after each control step).
TRACE_KEYS = ("time_s", "belt_command_m_s", "belt_speed_m_s", "pitch_deg", "cg_x_m", "cg_z_m", "step_distance_m")
#: Outcomes of an episode, in the order they are checked (success wins over a simultaneous failure flag).
OUTCOMES = ("success", "tipped", "backed_off", "diverged", "time_limit")


# -------------------------------------------------------------------------------------------------- policies
@dataclass
class NamedPolicy:
    label: str
    source: str  # "baseline", "constant:<speed>" or the model path
    policy: Any

    @property
    def is_baseline(self) -> bool:
        return self.source == "baseline"


def load_policies(specs: Sequence[str]) -> list[NamedPolicy]:
    """``baseline`` (the paper's constant 0.12 m/s), ``planner[:key=value,...]`` (the privileged sampling planner,
    ``crawler_gym.planning.PlannerConfig.from_spec``) or the path of an SB3 model zip (VecNormalize beside it).

    Raises ``FileNotFoundError`` / ``ValueError`` with one line naming the bad spec."""
    from crawler_gym.planning import PlannerPolicy
    from crawler_gym.policies import ConstantSpeedPolicy, Policy, load_policy

    out: list[NamedPolicy] = []
    for spec in specs:
        pol: Policy
        if spec == "baseline":
            label, pol = "baseline", ConstantSpeedPolicy()
        elif spec == "planner" or spec.startswith("planner:"):
            planner = PlannerPolicy.from_spec(spec)
            label, pol = planner.config.spec(), planner
        else:
            p = Path(spec)
            if not (p.is_file() or p.is_dir() or p.with_suffix(".zip").is_file()):
                raise FileNotFoundError(f"policy file not found: {spec} (give 'baseline' or an SB3 model .zip)")
            pol = load_policy(p)
            stem = p.stem if p.suffix == ".zip" else p.name
            label = p.parent.name if stem in ("model", "best_model") and p.parent.name else stem
        base, k = label, 2
        while any(o.label == label for o in out):
            label, k = f"{base}_{k}", k + 1
        out.append(NamedPolicy(label, "baseline" if spec == "baseline" else str(spec), pol))
    return out


# -------------------------------------------------------------------------------------------------- scenarios
@dataclass
class Scenario:
    """One episode's reset options: the step, both frictions and the start gap (plus any further options of
    the env, e.g. fixed randomization draws, in ``extra``)."""

    step_height: float
    step_friction: tuple[float, float]
    ground_friction: tuple[float, float]
    start_gap: float
    extra: dict[str, Any] = field(default_factory=dict)

    def options(self) -> dict[str, Any]:
        return {
            "step_height": float(self.step_height),
            "step_friction": tuple(self.step_friction),
            "ground_friction": tuple(self.ground_friction),
            "start_gap": float(self.start_gap),
            **self.extra,
        }


def env_config(env_id: str = DEFAULT_ENV_ID, env_kwargs: Mapping[str, Any] | None = None) -> Any:
    """The validated config (``CrawlerStepConfig``) of ``gym.make(env_id, **env_kwargs)``: the registered kwargs
    and the given ones, as the evaluated env sees them."""
    import gymnasium as gym

    import crawler_gym  # noqa: F401  (registers the env ids)

    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        unwrapped: Any = env.unwrapped  # the env class the registry names; crawler envs have a ``config``
        return unwrapped.config
    finally:
        env.close()


def start_gaps(n: int, seed: int, key: int = 0, gap_range: tuple[float, float] | None = None) -> np.ndarray:
    """``n`` start gaps drawn uniformly from ``gap_range`` [m] (stream ``key`` of ``seed``); ``gap_range`` None:
    the ``start_gap_range`` of the default ``CrawlerStep-v0``. Sweeps pass the evaluated env's range."""
    if gap_range is None:
        gap_range = env_config().start_gap_range
    lo, hi = gap_range
    return np.random.default_rng([int(seed), int(key)]).uniform(lo, hi, size=int(n))


# ---------------------------------------------------------------------------------------------------- progress
class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str) -> None:
        pass

    def close(self) -> None:
        pass


@contextmanager
def progress_bar(total: int | None, desc: str, enabled: bool = True, unit: str = "ep") -> Iterator[Any]:
    """A tqdm bar on stderr (``update(n)``), or a silent stand-in if ``enabled`` is False or tqdm is missing."""
    bar: Any = _NoBar()
    if enabled:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(
                total=total, desc=desc, unit=unit, file=sys.stderr, mininterval=0.5, dynamic_ncols=True, leave=False
            )
        except ImportError:
            bar = _NoBar()
    try:
        yield bar
    finally:
        bar.close()


# ------------------------------------------------------------------------------------------------------ runner
def _outcome(fi: Mapping[str, Any], j: int) -> str:
    if bool(fi["is_success"][j]):
        return "success"
    for flag in OUTCOMES[1:-1]:
        if flag in fi and bool(fi[flag][j]):
            return flag
    return "time_limit"


class _EpisodeResults(TypedDict):
    success: np.ndarray
    outcome: np.ndarray
    steps: np.ndarray


class EpisodeResults(_EpisodeResults, total=False):
    """What ``run_episodes`` returns: per-scenario arrays ``success`` (bool), ``outcome`` (str, one of
    ``OUTCOMES``) and ``steps`` (int), and with ``draws=True`` the randomization draws, a (n,) float array per
    drawn parameter."""

    draws: dict[str, np.ndarray]


@overload
def run_episodes(
    policy: Any,
    scenarios: Sequence[Scenario],
    num_envs: int = ...,
    record: None = None,
    env_id: str = ...,
    env_kwargs: Mapping[str, Any] | None = ...,
    seed: int = ...,
    progress: Any = ...,
    draws: bool = ...,
) -> EpisodeResults: ...


@overload
def run_episodes(
    policy: Any,
    scenarios: Sequence[Scenario],
    num_envs: int = ...,
    *,
    record: int,
    env_id: str = ...,
    env_kwargs: Mapping[str, Any] | None = ...,
    seed: int = ...,
    progress: Any = ...,
    draws: bool = ...,
) -> tuple[EpisodeResults, dict[str, np.ndarray]]: ...


@overload
def run_episodes(
    policy: Any,
    scenarios: Sequence[Scenario],
    num_envs: int = ...,
    record: int | None = ...,
    env_id: str = ...,
    env_kwargs: Mapping[str, Any] | None = ...,
    seed: int = ...,
    progress: Any = ...,
    draws: bool = ...,
) -> EpisodeResults | tuple[EpisodeResults, dict[str, np.ndarray]]: ...


def run_episodes(
    policy: Any,
    scenarios: Sequence[Scenario],
    num_envs: int = DEFAULT_NUM_ENVS,
    record: int | None = None,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
    progress: Any = None,
    draws: bool = False,
) -> EpisodeResults | tuple[EpisodeResults, dict[str, np.ndarray]]:
    """Run one episode per scenario on ``gym.make_vec(env_id, num_envs=..., **env_kwargs)``, ``num_envs`` at a
    time (one batched, deterministic ``predict`` per control step), until each ends (success, failure or the
    registered time limit).

    Args:
        policy: an object with SB3's ``predict(obs, state, episode_start, deterministic)`` (its recurrent state
            is carried, ``episode_start`` is True on each batch's first step); if it has ``bind_batch(ids)``, that
            is called with the scenario index of every sub-env before each batch; ``bind_env(env)`` (a privileged
            policy such as ``planning.PlannerPolicy``) is called once with the env, ``set_active(active)`` before
            every step with the sub-envs whose episode still runs.
        scenarios: the reset options of each episode.
        num_envs: crawlers simulated at once.
        record: the index of one scenario whose time series (``TRACE_KEYS``, state after each step) to return.
        env_id, env_kwargs: the evaluated env (default ``CrawlerStep-v0`` as registered).
        seed: reset seed of batch ``b``'s sub-env ``i`` is ``seed + b * num_envs + i`` (what the options leave
            random, e.g. sensor noise and randomization draws, comes from it).
        progress: an object with ``update(n)`` told of every finished episode (e.g. a tqdm bar).
        draws: also return ``draws``, the domain randomization's draws of every episode (the reset infos'
            ``rand_<name>``, a (n,) float array per name; empty without randomization).

    Returns per-scenario arrays ``success`` (bool), ``outcome`` (str, one of ``OUTCOMES``) and ``steps``
    (``EpisodeResults``), and with ``record`` also the time series."""
    import gymnasium as gym

    import crawler_gym  # noqa: F401  (registers the env ids)

    n = len(scenarios)
    success = np.zeros(n, dtype=bool)
    outcome = np.empty(n, dtype=object)
    steps = np.zeros(n, dtype=np.int64)
    drawn: dict[str, np.ndarray] = {}
    trace: dict[str, list] = {k: [] for k in TRACE_KEYS}
    if n == 0:
        result: EpisodeResults = {"success": success, "outcome": outcome, "steps": steps}
        return (result, {k: np.asarray(v) for k, v in trace.items()}) if record is not None else result
    batch = max(1, min(int(num_envs), n))
    # The vector env the registry names; the crawler ones (BatchedVectorEnv) take a list of per-sub-env options.
    env: Any = gym.make_vec(env_id, num_envs=batch, **dict(env_kwargs or {}))
    umax = float(env.unwrapped.config.params.motor.max_speed)
    dt = float(env.unwrapped.dt)
    if hasattr(policy, "bind_env"):  # a privileged policy (the planner) plans from the env's true state
        policy.bind_env(env)
    try:
        for b, start in enumerate(range(0, n, batch)):
            ids = np.arange(start, min(start + batch, n))
            k = len(ids)
            # Idle sub-envs of the last batch repeat its last scenario; their results are not used.
            opts = [scenarios[int(i)].options() for i in ids] + [scenarios[int(ids[-1])].options()] * (batch - k)
            obs, reset_info = env.reset(seed=int(seed) + b * batch, options=opts)
            for key in (name for name in reset_info if draws and name.startswith("rand_")):
                drawn.setdefault(key[len("rand_") :], np.full(n, np.nan))[ids] = np.asarray(reset_info[key], float)[:k]
            active = np.zeros(batch, dtype=bool)
            active[:k] = True
            t = 0
            rec = None if record is None or not (start <= record < start + k) else record - start
            if hasattr(policy, "bind_batch"):  # a policy that acts per scenario (e.g. one speed per episode)
                policy.bind_batch(np.concatenate([ids, np.full(batch - k, ids[-1])]))
            # SB3's predict signature: recurrent policies (and the action-delay wrapper) reset on episode_start.
            state, starts = None, np.ones(batch, dtype=bool)
            while active.any():
                if hasattr(policy, "set_active"):  # ended episodes need no commands (the planner skips them)
                    policy.set_active(active)
                act, state = policy.predict(obs, state=state, episode_start=starts, deterministic=True)
                starts = np.zeros(batch, dtype=bool)
                act = np.asarray(act, dtype=np.float32).reshape(batch, 1)
                act[~active] = 0.0
                obs, _, term, trunc, infos = env.step(act)
                t += 1
                ended = (term | trunc) & active
                if rec is not None and active[rec]:
                    src = infos["final_info"] if ended[rec] else infos
                    o = infos["final_obs"][rec] if ended[rec] else obs[rec]
                    trace["time_s"].append(t * dt)
                    trace["belt_command_m_s"].append(float(np.clip(act[rec, 0], -1, 1)) * umax)
                    trace["belt_speed_m_s"].append(float(src["belt_speed"][rec]))
                    trace["pitch_deg"].append(float(np.degrees(src["pitch"][rec])))
                    trace["cg_x_m"].append(float(src["x_position"][rec]))
                    trace["cg_z_m"].append(float(src["z_position"][rec]))
                    trace["step_distance_m"].append(float(o[6]))
                if ended.any():
                    fi = infos["final_info"]
                    for j in np.flatnonzero(ended):
                        i = ids[j]
                        outcome[i] = _outcome(fi, int(j))
                        success[i] = outcome[i] == "success"
                        steps[i] = t
                    active &= ~ended
                    if progress is not None:
                        progress.update(int(ended.sum()))
    finally:
        env.close()
    result = {"success": success, "outcome": outcome, "steps": steps}
    if draws:
        result["draws"] = drawn
    if record is not None:
        return result, {k: np.asarray(v) for k, v in trace.items()}
    return result
