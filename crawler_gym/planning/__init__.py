"""A privileged sampling-based planner (model-predictive control on the batched simulator): what a controller
could do under the env's rules when it knows the true state. Its success rates are the ceilings in the results.

``PlannerPolicy`` is the policy (``predict``, after ``bind_env``), ``SamplingPlanner`` the planner,
``PlannerConfig`` its settings, ``Rollouts`` the batched candidate rollouts and their score.
"""

from .config import METHODS, PlannerConfig
from .policy import PlannerPolicy
from .rollouts import Rollouts, score
from .sampling import SamplingPlanner

__all__ = ["METHODS", "PlannerConfig", "PlannerPolicy", "Rollouts", "SamplingPlanner", "score"]
