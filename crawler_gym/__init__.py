"""crawler_gym: a physically validated Gymnasium environment for a tracked crawler climbing a step."""

import warnings as _warnings
from importlib import metadata as _metadata

from .envs import CrawlerStepEnv, CrawlerStepVectorEnv
from .physics import (
    CONCRETE,
    DEFAULT_PARAMS,
    TILE,
    BatchSimulator,
    ContactLaw,
    CrawlerGeometry,
    CrawlerParams,
    Friction,
    MotorLimits,
    Trajectory,
    climb_threshold,
    geometric_step_limit,
    simulate,
)


def _read_version() -> str:
    """The installed distribution's version: pyproject.toml's ``version``, its one home."""
    try:
        return _metadata.version("crawler_gym")
    except _metadata.PackageNotFoundError:
        # A source tree that is imported without being installed (e.g. PYTHONPATH=.) has no metadata: read the
        # version from the pyproject.toml beside the package, if there is one (`pip install -e .` records it).
        import re
        from pathlib import Path

        pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
        text = pyproject.read_text(encoding="utf-8") if pyproject.is_file() else ""
        match = re.search(r'^version\s*=\s*"([^"]+)"', text, flags=re.MULTILINE)
        return match.group(1) if match else "0+unknown"


__version__ = _read_version()


def _register_envs() -> None:
    # gym.make("crawler_gym:CrawlerStep-v0") imports this module first; guard against a second registration
    # (re-import, importlib.reload), which gymnasium would warn about.
    from gymnasium.envs.registration import register, registry

    from .envs.crawler_terrain import TERRAIN_MAX_EPISODE_STEPS_BY_KIND
    from .envs.randomization import EVERYTHING_TOGETHER, EVERYTHING_TOGETHER_TERRAIN
    from .envs.step_task import CRAWLER_STEP_MAX_EPISODE_STEPS

    # Variants of one task share the entry points and differ in their kwargs (as gymnasium's
    # BipedalWalkerHardcore-v3 does): CrawlerStepRandomized-v0 is CrawlerStep-v0 with the "everything together"
    # domain randomization (every randomization at once, crawler_gym.envs.randomization).
    variants = {"CrawlerStep-v0": {}, "CrawlerStepRandomized-v0": {"randomization": EVERYTHING_TOGETHER}}
    for env_id, kwargs in variants.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="crawler_gym.envs.crawler_step:CrawlerStepEnv",
                vector_entry_point="crawler_gym.envs.crawler_step_vector:CrawlerStepVectorEnv",
                max_episode_steps=CRAWLER_STEP_MAX_EPISODE_STEPS,
                kwargs=kwargs,
            )
    # The terrain envs: one entry point, the task picked by ``kind`` (crawler_gym.envs.crawler_terrain). Their
    # randomized variants: the "everything together" world with the height scan's noise in place of the step env's
    # range-sensor readings (crawler_gym.envs.randomization.EVERYTHING_TOGETHER_TERRAIN).
    for env_id, kind, extra in (
        ("CrawlerStairs-v0", "stairs", {}),
        ("CrawlerTerrain-v0", "course", {}),
        ("CrawlerTerrain-v1", "course", {"course_scale": "extended"}),
        ("CrawlerStairsRandomized-v0", "stairs", {"randomization": EVERYTHING_TOGETHER_TERRAIN}),
        ("CrawlerTerrainRandomized-v0", "course", {"randomization": EVERYTHING_TOGETHER_TERRAIN}),
    ):
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="crawler_gym.envs.crawler_terrain:CrawlerTerrainEnv",
                vector_entry_point="crawler_gym.envs.crawler_terrain:CrawlerTerrainVectorEnv",
                max_episode_steps=TERRAIN_MAX_EPISODE_STEPS_BY_KIND[kind],
                kwargs={"kind": kind, **extra},
            )


_register_envs()
# CrawlerTerrain-v1 is a harder difficulty scale beside -v0, not its replacement: gymnasium's "out of date, consider
# upgrading" note on every gym.make("CrawlerTerrain-v0") would tell users to leave a maintained benchmark.
_warnings.filterwarnings("ignore", message=r".*The environment CrawlerTerrain-v0 is out of date")

__all__ = [
    "BatchSimulator",
    "CONCRETE",
    "ContactLaw",
    "CrawlerGeometry",
    "CrawlerParams",
    "CrawlerStepEnv",
    "CrawlerStepVectorEnv",
    "DEFAULT_PARAMS",
    "Friction",
    "MotorLimits",
    "TILE",
    "Trajectory",
    "__version__",
    "climb_threshold",
    "geometric_step_limit",
    "simulate",
]
