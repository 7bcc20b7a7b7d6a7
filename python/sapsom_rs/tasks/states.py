"""What the tasks read from their environments' observations.

- states for rendering an imagined observation (``Task.state_of``):
  :func:`observed_state`, :func:`pendulum_state`, :func:`acrobot_state`;
- observation maps, the model's state for an observation (``Task.observation``):
  :func:`double_pendulum_state`, :func:`reacher_joints`, :func:`lander_flight_state`,
  :func:`cartpole_swingup_state`;
- goals the environment draws each episode (``Task.goal_of``): :func:`reacher_goal`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

__all__ = [
    "REACHER_LINKS",
    "acrobot_state",
    "cartpole_swingup_state",
    "double_pendulum_state",
    "lander_flight_state",
    "observed_state",
    "pendulum_state",
    "reacher_goal",
    "reacher_joints",
]


def observed_state(u: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
    """The state of an environment that observes it (CartPole, MountainCar)."""
    return np.asarray(u, dtype=np.float64)


def pendulum_state(u: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
    """Pendulum's ``(theta, theta_dot)`` from ``(cos theta, sin theta, theta_dot)``."""
    return np.array([np.arctan2(u[1], u[0]), u[2]], dtype=np.float64)


#: Reacher-v5's links: the shoulder-to-elbow and elbow-to-fingertip lengths
#: (m) of its model file, which the goal's inverse kinematics uses.
REACHER_LINKS = (0.1, 0.11)


def _wrapped(angle: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``angle`` in ``[-pi, pi)``."""
    return np.asarray((np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi, dtype=np.float64)


def reacher_joints(
    obs: npt.NDArray[np.float32], previous: npt.NDArray[np.float32] | None
) -> npt.NDArray[np.float64]:
    """Reacher-v5's state ``(q1, q2, q1_dot, q2_dot)`` from its observation
    ``(cos q1, cos q2, sin q1, sin q2, target, q_dot, fingertip - target)``:
    the shoulder angle ``q1`` unwrapped across the episode's steps (the
    shoulder turns freely), the elbow's ``q2`` within its limits of +-3 rad."""
    q1 = float(np.arctan2(obs[2], obs[0]))
    if previous is not None:
        q1 = float(previous[0]) + float(_wrapped(q1 - float(previous[0])))
    return np.array([q1, np.arctan2(obs[3], obs[1]), obs[6], obs[7]], dtype=np.float64)


def reacher_goal(
    obs: npt.NDArray[np.float32], state: npt.NDArray[np.float32]
) -> tuple[float, float, float, float]:
    """The joint angles that put the fingertip on the target the environment
    drew (``obs[4:6]``), at rest: two-link inverse kinematics with
    :data:`REACHER_LINKS` (the arm's geometry is given, not learned), the
    elbow's sign and the shoulder's turn (``2 pi k``) nearest the state."""
    (l1, l2), (x, y) = REACHER_LINKS, (float(obs[4]), float(obs[5]))
    cos_q2 = np.clip((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    best: tuple[float, float, float] | None = None
    for sign in (1.0, -1.0):
        q2 = sign * float(np.arccos(cos_q2))
        q1 = float(np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2)))
        q1 = float(state[0]) + float(_wrapped(q1 - float(state[0])))
        distance = abs(q1 - float(state[0])) + abs(q2 - float(state[1]))
        if best is None or distance < best[0]:
            best = (distance, q1, q2)
    assert best is not None
    return best[1], best[2], 0.0, 0.0


def acrobot_state(u: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
    """Acrobot's ``(theta1, theta2, theta1_dot, theta2_dot)`` from its observation
    ``(cos theta1, sin theta1, cos theta2, sin theta2, theta1_dot, theta2_dot)``."""
    return np.array([np.arctan2(u[1], u[0]), np.arctan2(u[3], u[2]), u[4], u[5]], dtype=np.float64)


def double_pendulum_state(
    obs: npt.NDArray[np.float32], _previous: npt.NDArray[np.float32] | None
) -> npt.NDArray[np.float64]:
    """InvertedDoublePendulum-v5's state ``(x, theta1, theta2, x_dot,
    theta1_dot, theta2_dot)`` from its observation ``(x, sin theta1, sin
    theta2, cos theta1, cos theta2, velocities, constraint force)``: the
    angles themselves (a linear fit across ``(sin, cos)`` gives the ``cos``
    components spurious growing modes at the goal) and no constraint force."""
    return np.array(
        [obs[0], np.arctan2(obs[1], obs[3]), np.arctan2(obs[2], obs[4]), *obs[5:8]],
        dtype=np.float64,
    )


def lander_flight_state(
    obs: npt.NDArray[np.float32], _previous: npt.NDArray[np.float32] | None
) -> npt.NDArray[np.float64]:
    """LunarLander-v3's flight state ``(x, y, vx, vy, angle, angular
    velocity)``: its observation without the two leg contacts, which switch
    only at touchdown."""
    return np.asarray(obs[:6], dtype=np.float64)


def cartpole_swingup_state(
    obs: Mapping[str, npt.NDArray[np.float64]], _previous: npt.NDArray[np.float32] | None
) -> npt.NDArray[np.float64]:
    """dm_control cartpole's state ``(x, cos theta, sin theta, x_dot,
    theta_dot)`` from its ``Dict`` observation (``position``: the cart's
    position and the pole angle's cosine and sine, 1 and 0 upright;
    ``velocity``: the cart's and the pole's)."""
    return np.concatenate([obs["position"], obs["velocity"]]).astype(np.float64)
