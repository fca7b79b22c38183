"""Config plumbing shared by every crawler task: the episode rules and the building blocks of the env configs.

``EpisodeRules`` is the one home of the reward weights and episode ends that ``CrawlerStepConfig`` and
``TerrainTaskConfig`` share (with ``REWARD_TERMS``, ``REWARD_WEIGHTS`` and ``FAIL_FLAGS``, the columns they name);
``EnvConfigMixin`` builds a config from an env's keyword arguments and derives the control period;
``coerce_dataclass`` validates the nested dict form of a dataclass argument (what ``EnvSpec.to_json`` writes) and
``range_pair`` a (low, high) draw range.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, get_type_hints

from ..physics import CrawlerParams, Friction
from ..physics.parameters import check_range

#: Reward terms, in the order of the tasks' ``terms`` columns.
REWARD_TERMS = ("forward", "height", "ctrl", "success", "failure")
#: The ``EpisodeRules`` field that weights each reward term (same order as ``REWARD_TERMS``).
REWARD_WEIGHTS = (
    "forward_reward_weight",
    "height_reward_weight",
    "ctrl_cost_weight",
    "success_reward",
    "failure_penalty",
)
#: Failure flags of the tasks' ``step`` (columns of its ``flags``, keys of the step infos).
FAIL_FLAGS = ("tipped", "backed_off", "diverged")


def range_pair(name: str, value: Sequence[float], limits: tuple[float, float]) -> tuple[float, float]:
    """``value`` as a (low, high) float pair with ``limits[0] <= low <= high <= limits[1]`` (one-line ``ValueError``
    naming ``name`` otherwise)."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a (low, high) pair within [{limits[0]:g}, {limits[1]:g}], got {value!r}"
        ) from None
    check_range(f"{name}[0]", lo, *limits)
    check_range(f"{name}[1]", hi, lo, limits[1])
    return lo, hi


class UnknownArgumentError(ValueError, TypeError):
    """An unknown constructor argument: a ``ValueError`` (bad input, one line naming it and the allowed ones) that
    is also the ``TypeError`` Python raises for an unexpected keyword, so callers that catch either keep working."""


def coerce_dataclass(value: Any, cls: type, name: str) -> Any:
    """``value`` as a ``cls`` dataclass: an instance passes; a (nested) dict, e.g. the ``dataclasses.asdict``
    form that ``EnvSpec.to_json`` writes, is built field by field with ``cls``'s own validation. Errors are one
    line naming the nested field (``params.geometry.mass must be in ...``, ``params.motor: unknown field ...``)."""
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a {cls.__name__} or a dict of its fields, got {type(value).__name__}")
    hints = get_type_hints(cls)
    allowed = [f.name for f in fields(cls)]
    kwargs: dict[str, Any] = {}
    for key, item in value.items():
        if key not in allowed:
            raise ValueError(f"{name}: unknown field {key!r}; allowed: {', '.join(allowed)}")
        typ = hints[key]
        if typ is Friction and not isinstance(item, Mapping):
            item = Friction.coerce(item, f"{name}.{key}")  # a (mu_s, mu_d) pair
        elif isinstance(typ, type) and is_dataclass(typ):
            item = coerce_dataclass(item, typ, f"{name}.{key}")
        elif isinstance(item, list):
            item = tuple(item)  # JSON has no tuples
        kwargs[key] = item
    try:
        return cls(**kwargs)
    except ValueError as exc:  # the dataclasses name their fields "Class.field": name them by their path
        msg = str(exc)
        prefix = f"{cls.__name__}."
        raise ValueError(f"{name}.{msg[len(prefix) :]}" if msg.startswith(prefix) else f"{name}: {msg}") from None


class EnvConfigMixin:
    """What the env configs (``CrawlerStepConfig``, ``TerrainTaskConfig``) share: construction from an env's
    keyword arguments and the control period. Needs the dataclass fields ``frame_skip`` and ``params``."""

    frame_skip: int
    params: CrawlerParams

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any], owner: str | None = None) -> Any:
        """The config of an env's keyword arguments; an unknown name is a one-line ``ValueError`` naming it and
        the allowed ones (instead of ``TypeError``)."""
        # Sorted: the fields come from several bases (EpisodeRules first), so their order says nothing.
        allowed = sorted(f.name for f in fields(cls))  # type: ignore[arg-type]
        for key in kwargs:
            if key not in allowed:
                raise UnknownArgumentError(
                    f"{owner or cls.__name__} got an unknown argument {key!r}; allowed: {', '.join(allowed)}"
                )
        return cls(**kwargs)

    @property
    def control_dt(self) -> float:
        """Seconds of simulated time per env step."""
        return self.frame_skip * self.params.dt

    @property
    def render_fps(self) -> int | float:
        """The control rate ``1 / control_dt`` (an int where it is one), the frame rate of recorded videos."""
        fps = 1.0 / self.control_dt
        return int(round(fps)) if abs(fps - round(fps)) < 1e-9 else fps


@dataclass(frozen=True)
class EpisodeRules:
    """The reward weights and episode ends every crawler task shares (``CrawlerStepConfig``, ``TerrainTaskConfig``):
    the one home of their defaults and allowed ranges. The reward terms are ``REWARD_TERMS`` weighted by the fields
    ``REWARD_WEIGHTS`` names; an episode fails when the pitch passes ``max_pitch_deg`` (the tip-over rule) or when
    its CG backs off more than ``max_backoff`` [m] behind its start."""

    forward_reward_weight: float = 10.0
    height_reward_weight: float = 10.0
    ctrl_cost_weight: float = 0.01
    success_reward: float = 10.0
    # Subtracted once when an episode fails; 0 in the stage-3 recipes (configs/ppo_tall_stage3.yaml), so that a
    # tipped attempt earns what a wait in front of the step earns.
    failure_penalty: float = 10.0
    max_pitch_deg: float = 80.0
    max_backoff: float = 0.3

    def _check_episode_rules(self) -> None:
        """Validate (and coerce to float) the fields above; called by the subclasses' ``__post_init__``."""
        for name in REWARD_WEIGHTS:
            object.__setattr__(self, name, check_range(name, getattr(self, name), 0.0, 1e6))
        object.__setattr__(self, "max_pitch_deg", check_range("max_pitch_deg", self.max_pitch_deg, 1.0, 180.0))
        object.__setattr__(self, "max_backoff", check_range("max_backoff", self.max_backoff, 0.0, 10.0))
