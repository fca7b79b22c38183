"""CrawlerStepVectorEnv: ``num_envs`` CrawlerStep crawlers advanced by one ``BatchSimulator(num_envs)`` call.

The native vector version of ``CrawlerStepEnv`` (``gym.make_vec("crawler_gym:CrawlerStep-v0", num_envs=N)``
creates it through the registered ``vector_entry_point``). Observation, reward and termination are the same
``CrawlerStepTask`` code as the single env's, batch-first, so sub-env ``i`` reset with seed ``s + i`` follows the
trajectory of ``gym.make("crawler_gym:CrawlerStep-v0")`` reset with seed ``s + i`` under the same actions.

- Spaces: ``single_observation_space`` / ``single_action_space`` are the single env's; ``observation_space`` is
  ``(num_envs, 9)`` float32 and ``action_space`` ``(num_envs, 1)`` float32 in [-1, 1].
- Seeding: each sub-env has its own generator; ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (a list seeds
  them one by one, ``None`` entries keep their generator). Scenarios and sensor noise of sub-env ``i`` come from
  its generator only, so they do not depend on ``num_envs`` or on the other sub-envs' episode ends.
- ``reset(options=...)`` takes the single env's options, applied to every sub-env (or a list of ``num_envs``
  option dicts, one per sub-env). Autoresets draw new scenarios without options.
- Time limit: the vector env truncates itself after ``max_episode_steps`` steps (default and registered:
  ``CRAWLER_STEP_MAX_EPISODE_STEPS`` = 1500), as ``TimeLimit`` does for the single env.
- Autoreset: the keyword argument ``autoreset_mode`` (an ``AutoresetMode`` or its value string), see
  https://farama.org/Vector-Autoreset-Mode:

  - ``SAME_STEP`` (the default, also of ``gym.make_vec``): a sub-env whose episode ends is reset within the same
    ``step``; its last observation is ``infos["final_obs"][i]`` and its last info (with ``is_success``) is in
    ``infos["final_info"]``, masked by ``infos["_final_obs"]`` / ``infos["_final_info"]``; the returned
    observation and info of that sub-env are those of the new episode. The infos have exactly the layout that
    ``gymnasium.vector.SyncVectorEnv`` in SAME_STEP mode builds from the single env's infos.
  - ``NEXT_STEP`` (gymnasium's own default): the step that ends an episode returns its last observation and
    info; the sub-env's next ``step`` ignores its action, resets it and returns the new episode's first
    observation and reset info with reward 0 and ``terminated = truncated = False`` (the infos are
    ``SyncVectorEnv``'s in NEXT_STEP mode).
  - ``DISABLED``: no autoreset; reset ended sub-envs with ``reset(options={"reset_mask": mask})`` before the next
    ``step`` (a ``step`` with an ended sub-env raises ``RuntimeError``).

  ``reset(options={"reset_mask": mask})`` ((num_envs,) bool, gymnasium's partial reset) resets only the masked
  sub-envs in every mode; the other options in that dict apply to them, the unmasked sub-envs keep their state
  and their current observation is returned.

  Which to use: ``SAME_STEP`` for this project's training (``crawler_gym.sb3.CrawlerVecEnv``, which is
  correct over either mode, and code that reads ``final_obs`` to bootstrap truncated episodes); ``NEXT_STEP``
  for gymnasium's vector wrappers (``NormalizeObservation``, ``TransformObservation``, ``DtypeObservation``,
  ``FlattenObservation``, ... refuse SAME_STEP; ``RecordEpisodeStatistics`` handles both) and CleanRL-style
  loops; the same seeds and actions give the same episodes in both modes (NEXT_STEP spends one extra call per
  episode on the reset). ``DISABLED`` for callers that manage episode ends themselves.
- Domain randomization (``randomization=``, or ``gym.make_vec("crawler_gym:CrawlerStepRandomized-v0", ...)``):
  each sub-env draws its own crawler at each reset from its own generator (so sub-env ``i`` with seed ``s + i``
  is the single env with seed ``s + i``); the draws are in the infos as ``rand_<name>`` arrays with masks, like
  the scenario keys (``rand_latency_steps`` an int array, as ``SyncVectorEnv`` batches it).
- States: ``get_state(indices)`` / ``set_state(state, indices)`` copy and restore sub-envs (see
  ``CrawlerStepEnv``); ``copy.deepcopy`` and pickle copy the whole vector env.
- Rendering: ``render_mode="rgb_array"``; ``render()`` returns a tuple of one frame per sub-env.

The seeding, reset, autoreset, infos, state and rendering machinery is ``BatchedVectorEnv``'s
(``batched_vector_env.py``), shared with ``CrawlerTerrainVectorEnv``; this module supplies the hooks of the task
(``CrawlerStepTask``, ``step_task.py``), as ``CrawlerStepEnv`` does for the single env's ``CrawlerEnv``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium.vector import AutoresetMode

from .batched_vector_env import BatchedVectorEnv
from .config import FAIL_FLAGS, REWARD_TERMS
from .step_task import CRAWLER_STEP_MAX_EPISODE_STEPS, CrawlerStepConfig, CrawlerStepTask, make_spaces, parse_options

if TYPE_CHECKING:
    from .rendering import CrawlerRenderer


class CrawlerStepVectorEnv(BatchedVectorEnv):
    """``num_envs`` crawlers, one physics batch; see the module docstring and ``CrawlerStepEnv`` for the task."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.SAME_STEP}
    #: ``autoreset_mode`` unless given (``metadata`` of an instance carries its own).
    DEFAULT_AUTORESET_MODE = AutoresetMode.SAME_STEP
    REWARD_TERMS = REWARD_TERMS
    FAIL_FLAGS = FAIL_FLAGS

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int = CRAWLER_STEP_MAX_EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = DEFAULT_AUTORESET_MODE,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 400,
        **config: Any,
    ) -> None:
        """``config``: any ``CrawlerStepConfig`` field by name, as for ``CrawlerStepEnv``."""
        self._check_num_envs(num_envs)
        self._check_max_episode_steps(max_episode_steps, max_episode_steps)
        self.config = CrawlerStepConfig.from_kwargs(config, "CrawlerStepVectorEnv")
        self._setup(
            num_envs,
            max_episode_steps=max_episode_steps,
            autoreset_mode=autoreset_mode,
            render_mode=render_mode,
            width=width,
            height=height,
        )

    # ----------------------------------------------------------------------------------------------- hooks
    def _make_spaces(self) -> tuple[Any, Any]:
        return make_spaces(self.config.privileged_obs)

    def _make_task(self) -> CrawlerStepTask:
        return CrawlerStepTask(self.num_envs, self.config)

    def _parse_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        return parse_options(options)

    def _reset_scenarios(self, ids: np.ndarray, options: Sequence[dict[str, Any]]) -> None:
        task = self.task
        rows, draws = zip(*(task.draw(self._rng(i), o) for i, o in zip(ids, options, strict=True)), strict=True)
        task.reset(ids, np.array(rows), np.array(draws))

    def _render_frame(self, renderer: CrawlerRenderer, i: int) -> np.ndarray:
        return renderer.draw(self.task.sim, i)

    def __repr__(self) -> str:
        spec = getattr(self, "spec", None)
        spec_id = spec.id if spec is not None else "CrawlerStep"
        return f"CrawlerStepVectorEnv({spec_id}, num_envs={self.num_envs})"
