"""sapsom_rs: state-action-prediction self-organizing maps (Stetter & Lang).

A Kohonen map represents the states of an environment, one transition matrix
per action learns which map unit follows which, and an agent plans by walking
the learned transitions towards a goal shown once. The numerics live in the
Rust core :mod:`sapsom_rs._core`; this package adds the gymnasium-facing
agent, the paper's experiments, figures and the ``sapsom`` command.
"""

from sapsom_rs._core import (
    MAX_HORIZON,
    CartPole,
    ContinuousPlanner,
    ControlResult,
    EpisodeStats,
    Explorer,
    Goal,
    ModelFileError,
    Plan,
    Planner,
    PlannerSpec,
    Policy,
    PolicyFileError,
    SapSom,
    SapSomError,
    Tracker,
    Trajectory,
    __version__,
    exponential_schedule,
)

__all__ = [
    "MAX_HORIZON",
    "CartPole",
    "ContinuousPlanner",
    "ControlResult",
    "EpisodeStats",
    "Explorer",
    "Goal",
    "ModelFileError",
    "Plan",
    "Planner",
    "PlannerSpec",
    "Policy",
    "PolicyFileError",
    "SapSom",
    "SapSomError",
    "Tracker",
    "Trajectory",
    "__version__",
    "exponential_schedule",
]
