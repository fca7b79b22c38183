"""The perturbed worlds of the robustness suite: each is env constructor kwargs (the env's domain randomization
``randomization=``, fixed values as degenerate ranges; the scalar ``obs_noise``; or ``params=``) plus an optional
actuation delay of whole control steps applied on the evaluation side (``crawler_gym.policies.DelayedActionPolicy``).
The default suite uses the env's own ``latency_steps`` for its delays.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from ..physics import DEFAULT_PARAMS, CrawlerParams
from ..protocol import DEFAULT_ENV_ID
from .runner import env_config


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
        return {
            "name": self.name,
            "description": self.description,
            "env_kwargs": kw,
            "action_delay_steps": self.action_delay_steps,
        }


def _params_diff(p: CrawlerParams) -> dict[str, Any]:
    """The fields of ``p`` that differ from ``DEFAULT_PARAMS`` (for the JSON record of a world)."""
    out = {}
    for group in ("geometry", "contact", "motor"):
        a, b = getattr(p, group), getattr(DEFAULT_PARAMS, group)
        for name in a.__dataclass_fields__:
            if getattr(a, name) != getattr(b, name):
                out[f"{group}.{name}"] = getattr(a, name)
    return {"params": out}


def scaled_params(
    base: CrawlerParams = DEFAULT_PARAMS, mass: float = 1.0, contact_k: float = 1.0, max_accel: float = 1.0
) -> CrawlerParams:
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
    """The robustness worlds, through the env's domain randomization (its ``randomization=`` kwarg):

    - ``none``: the nominal world;
    - fixed perturbations: sensor noise 0.01 / 0.03 (the scalar ``obs_noise``: that std in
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
        ),
        fixed("rand_max_accel", "max_accel x{:g}-{:g}".format(*E.max_accel_scale), max_accel_scale=E.max_accel_scale),
        fixed(
            "rand_mass_inertia",
            "mass and inertia x{:g}-{:g}".format(*E.mass_scale),
            mass_scale=E.mass_scale,
            inertia_scale=E.inertia_scale,
        ),
        fixed(
            "rand_contact",
            "contact k and b x{:g}-{:g}".format(*E.contact_k_scale),
            contact_k_scale=E.contact_k_scale,
            contact_b_scale=E.contact_b_scale,
        ),
        fixed(
            "rand_cg",
            "CG offset {:+g}..{:+g} m forward, {:+g}..{:+g} m up".format(*E.cg_forward_offset, *E.cg_up_offset),
            cg_forward_offset=E.cg_forward_offset,
            cg_up_offset=E.cg_up_offset,
        ),
        Perturbation("all_together", "CrawlerStepRandomized-v0's ranges (EVERYTHING_TOGETHER)", {"randomization": E}),
    ]


def select(suite: Sequence[Perturbation], names: str) -> list[Perturbation]:
    """``all`` or a comma list of world names (one-line ``ValueError`` naming the unknown ones)."""
    if names.strip() == "all":
        return list(suite)
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    known = {p.name: p for p in suite}
    bad = [n for n in wanted if n not in known]
    if bad or not wanted:
        raise ValueError(
            f"--perturbations: unknown {', '.join(bad) or '(none given)'}; allowed: all or {', '.join(known)}"
        )
    return [known[n] for n in wanted]


def has_random_draws(world: Perturbation) -> bool:
    """Whether episodes of ``world`` differ between seeds for a policy that ignores its observations: a physics
    or latency range that is not a single value (sensor noise and bias do not matter to such a policy)."""
    from ..envs.randomization import OFFSETS, SCALES, DomainRandomization

    rnd = DomainRandomization.coerce(world.env_kwargs.get("randomization"))
    names = (*SCALES, *OFFSETS, "latency_steps")
    return any(getattr(rnd, n)[0] != getattr(rnd, n)[1] for n in names)
