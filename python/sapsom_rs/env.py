"""The environment adapter, the episode loops and the planning settings, by
the names they have always been imported by: each lives in a module of its
own (:mod:`sapsom_rs.environment`, :mod:`sapsom_rs.loops`,
:mod:`sapsom_rs.episodes`, :mod:`sapsom_rs.planning`)."""

from __future__ import annotations

from sapsom_rs.environment import (
    BACKENDS,
    MAKE_WRAPPERS,
    REGISTERING_PACKAGES,
    Backend,
    Environment,
    GymnasiumEnvironment,
    NativeEnvironment,
    Observation,
    discretization,
    make_environment,
    register_namespace,
)
from sapsom_rs.episodes import (
    CARTPOLE_MIRROR,
    Episode,
    Symmetry,
)
from sapsom_rs.loops import (
    MAX_EXPLORATION_STEPS,
    Decision,
    control_episodes,
    exploration_episode,
    random_episode,
    replay,
    rollout,
    seeds_for,
)
from sapsom_rs.planning import (
    PAPER_PLANNING,
    PlannerName,
    Planning,
    PlanReadoutName,
    ReadoutName,
)

__all__ = [
    "BACKENDS",
    "CARTPOLE_MIRROR",
    "MAKE_WRAPPERS",
    "MAX_EXPLORATION_STEPS",
    "PAPER_PLANNING",
    "REGISTERING_PACKAGES",
    "Backend",
    "Decision",
    "Environment",
    "Episode",
    "GymnasiumEnvironment",
    "NativeEnvironment",
    "Observation",
    "PlanReadoutName",
    "PlannerName",
    "Planning",
    "ReadoutName",
    "Symmetry",
    "control_episodes",
    "discretization",
    "exploration_episode",
    "make_environment",
    "random_episode",
    "register_namespace",
    "replay",
    "rollout",
    "seeds_for",
]
