"""``PlannerConfig``: the validated settings of the sampling planner (``sampling.py``), the one home of their
defaults.

The defaults are the budget the ceilings in the docs are measured with; ``PlannerConfig(samples=..., ...)`` or the
``planner:samples=64,horizon=1.5`` policy spec (``PlannerConfig.from_spec``) changes them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

#: The planners: ``"sampling"`` is MuJoCo MPC's predictive sampling (perturb the nominal plan, keep the best
#: candidate); ``"cem"`` is the cross-entropy method (refit a Gaussian over the knots to the elite candidates).
METHODS = ("sampling", "cem")


@dataclass(frozen=True)
class PlannerConfig:
    """How the planner searches; every field is validated, one line naming it and its range.

    Attributes:
        method: ``"sampling"`` or ``"cem"`` (``METHODS``).
        samples: candidate command sequences per episode and iteration (the nominal one included).
        horizon: planned time [s] from the current state; rounded to whole control steps.
        knots: points of the piecewise-linear command sequence over the horizon; the perturbations act on them.
        noise: standard deviation of a knot's perturbation [normalised command, the action's units].
        replan_every: control steps between two plans; the steps between follow the last plan.
        iterations: CEM refits per plan (``"sampling"`` uses one).
        elites: CEM's elite fraction of ``samples``.
        prior: a feed-forward policy whose closed-loop rollouts (plus knot offsets) are candidates too: a shipped
            model's name (``crawler_gym.policies.shipped_model``) or a model path; empty: none.
        prior_samples: how many of the ``samples`` follow the prior (the first of them with no offset).
        commit: follow a plan that climbs to its end instead of replanning.
        seed: base seed of the perturbations; episode ``i`` draws from ``numpy.random.default_rng([seed, i])``.
    """

    method: str = "sampling"
    # 32 candidates x 3 s: a climb beyond 190 mm takes 2-4 s from the first contact with the face, and a plan must
    # see the whole manoeuvre (full speed, a reverse near the pitch limit, full speed) to prefer it over waiting;
    # 1-2 s horizons stall at the face (the docs' budget table).
    samples: int = 32
    horizon: float = 3.0
    # One knot every 0.3 s: the reverse near the pitch limit lasts about 0.5 s.
    knots: int = 11
    # Half the command range: smaller perturbations of a hesitant plan never reach a full-speed commitment.
    noise: float = 0.5
    # 10 Hz replanning: a fifth of the 50 Hz control rate, the plan is followed open loop in between.
    replan_every: int = 5
    iterations: int = 3
    elites: float = 0.125
    # No prior by default: the ceiling of the planner alone; a shipped policy as prior makes it at least as good
    # as that policy wherever the policy's own climb is inside the horizon.
    prior: str = ""
    prior_samples: int = 8
    # On: once a plan climbs, it is followed to the end. The rollouts are bitwise the env, so that plan climbs for
    # certain; replanning could only find a sooner climb, at the full cost of planning.
    commit: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"planner method must be one of {', '.join(METHODS)}, got {self.method!r}")
        for name, lo, hi in (
            ("samples", 2, 100_000),
            ("knots", 2, 100),
            ("replan_every", 1, 1000),
            ("iterations", 1, 100),
        ):
            count = getattr(self, name)
            if isinstance(count, bool) or not isinstance(count, int) or not lo <= count <= hi:
                raise ValueError(f"planner {name} must be an int in [{lo}, {hi}], got {count!r}")
        if not isinstance(self.commit, bool):
            raise ValueError(f"planner commit must be True or False, got {self.commit!r}")
        if not isinstance(self.prior, str):
            raise ValueError(f"planner prior must be a shipped model name or a model path, got {self.prior!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"planner seed must be an int >= 0, got {self.seed!r}")
        for name, low, high in (("horizon", 0.02, 30.0), ("noise", 0.0, 2.0), ("elites", 0.0, 1.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise ValueError(f"planner {name} must be a number in [{low}, {high}], got {value!r}")
            object.__setattr__(self, name, float(value))  # an int given for a float field
        if self.method == "cem" and int(self.elites * self.samples) < 1:
            raise ValueError(f"planner elites x samples must keep at least 1 elite, got {self.elites} x {self.samples}")

    def horizon_steps(self, control_dt: float) -> int:
        """The horizon in control steps (at least one knot interval)."""
        return max(self.knots - 1, round(self.horizon / control_dt))

    @property
    def rollouts_per_plan(self) -> int:
        """Candidate sequences simulated per episode and plan."""
        return self.samples * (self.iterations if self.method == "cem" else 1)

    @classmethod
    def from_spec(cls, spec: str) -> PlannerConfig:
        """``"planner"`` or ``"planner:key=value,key=value"`` (keys: the fields) -> a config; one-line errors."""
        head, _, tail = spec.partition(":")
        if head != "planner":
            raise ValueError(f"a planner spec starts with 'planner', got {spec!r}")
        kinds = {f.name: f.type for f in fields(cls)}
        values: dict[str, Any] = {}
        for item in filter(None, (part.strip() for part in tail.split(","))):
            key, eq, text = item.partition("=")
            if not eq or key not in kinds:
                raise ValueError(f"planner spec: expected key=value with key one of {', '.join(kinds)}, got {item!r}")
            kind = kinds[key]
            if kind == "str":
                values[key] = text
            elif kind == "bool":
                if text not in ("true", "false"):
                    raise ValueError(f"planner spec: {key} must be true or false, got {text!r}")
                values[key] = text == "true"
            else:
                try:
                    values[key] = int(text) if kind == "int" else float(text)
                except ValueError:
                    raise ValueError(f"planner spec: {key} must be a number, got {text!r}") from None
        return replace(cls(), **values)

    def spec(self) -> str:
        """The policy spec of this config (only the fields that differ from the defaults)."""
        default = PlannerConfig()
        parts = [
            f"{f.name}={str(getattr(self, f.name)).lower() if f.type == 'bool' else getattr(self, f.name)}"
            for f in fields(self)
            if getattr(self, f.name) != getattr(default, f.name)
        ]
        return "planner" + (":" + ",".join(parts) if parts else "")
