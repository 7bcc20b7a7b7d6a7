"""``sapsom solve``: SapSom on any gymnasium environment, one task at a time.

- :mod:`~sapsom_rs.tasks.registry`: what a task is (environment, goal, recipe,
  success test) and the registered ones; its names are this package's own
  (``sapsom_rs.tasks.get``, ``sapsom_rs.tasks.register``, ...);
- :mod:`~sapsom_rs.tasks.states`: what tasks read from observations (states to
  render, observation maps, goals drawn each episode), also this package's names;
- :mod:`~sapsom_rs.tasks.solve`: train for a task, evaluate, compare, write the outputs;
- :mod:`~sapsom_rs.tasks.tabular`: tabular Q-learning on the reward, the comparison;
- :mod:`~sapsom_rs.tasks.figures`: the figures and the GIF (matplotlib).
"""

from sapsom_rs.tasks.registry import (
    BALANCING,
    CAR_SWING_UP,
    DOUBLE_BALANCING,
    GENERIC,
    LANDING,
    POLE_SWING_UP,
    REACHING,
    TASKS,
    GoalOf,
    Reference,
    SuccessTest,
    Task,
    get,
    lands,
    pole_upright_at_end,
    reaches,
    register,
    survives,
    terminates,
    upright_at_end,
)
from sapsom_rs.tasks.states import (
    REACHER_LINKS,
    acrobot_state,
    cartpole_swingup_state,
    double_pendulum_state,
    lander_flight_state,
    observed_state,
    pendulum_state,
    reacher_goal,
    reacher_joints,
)

__all__ = [
    "BALANCING",
    "CAR_SWING_UP",
    "DOUBLE_BALANCING",
    "GENERIC",
    "LANDING",
    "POLE_SWING_UP",
    "REACHER_LINKS",
    "REACHING",
    "TASKS",
    "GoalOf",
    "Reference",
    "SuccessTest",
    "Task",
    "acrobot_state",
    "cartpole_swingup_state",
    "double_pendulum_state",
    "get",
    "lander_flight_state",
    "lands",
    "observed_state",
    "pendulum_state",
    "pole_upright_at_end",
    "reacher_goal",
    "reacher_joints",
    "reaches",
    "register",
    "survives",
    "terminates",
    "upright_at_end",
]
