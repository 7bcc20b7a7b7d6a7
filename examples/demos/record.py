"""Records the demonstrations in this folder, each from a controller written for its task.

    python examples/demos/record.py --all            # rewrites every .npz here
    python examples/demos/record.py cartpole_sway    # one of them
    python examples/demos/record.py --all --out DIR  # somewhere else (the test compares)

Each controller acts on the environment's observations alone (and the step index, for its
reference), from the task's known physics: linear-quadratic regulators on a linearisation
of the dynamics (CartPole's equations as gymnasium writes them, central differences of
the MuJoCo simulation for InvertedPendulum), energy pumping and a feed-forward hold for Pendulum,
and inverse kinematics with a joint-space PD law for Reacher. None of SapSom's planners is
used. Everything is deterministic: the same command writes the same arrays.

File format (numpy .npz, see README.md): observations (T + 1, obs_dim) float64 from the
reset on, actions (T,) int64 or (T, M) float64 as passed to env.step, env_id, reset_seed,
score_from, max_episode_steps, description.
"""

from __future__ import annotations

import argparse
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

HERE = Path(__file__).resolve().parent


@dataclass
class Demo:
    """One recorded demonstration, as written to NAME.npz."""

    env_id: str
    observations: np.ndarray
    actions: np.ndarray
    reset_seed: int
    score_from: int
    max_episode_steps: int
    description: str

    def save(self, path: Path) -> None:
        np.savez_compressed(
            path,
            observations=self.observations.astype(np.float64),
            actions=self.actions,
            env_id=np.array(self.env_id),
            reset_seed=np.int64(self.reset_seed),
            score_from=np.int64(self.score_from),
            max_episode_steps=np.int64(self.max_episode_steps),
            description=np.array(self.description),
        )


def roll(
    env_id: str,
    steps: int,
    max_episode_steps: int,
    reset_seed: int,
    controller: Callable[[int, np.ndarray], object],
) -> tuple[np.ndarray, list[object]]:
    """Runs `controller(t, obs)` for `steps` steps; fails if the episode ends before."""
    env = gym.make(env_id, max_episode_steps=max_episode_steps)
    obs, _ = env.reset(seed=reset_seed)
    observations = [np.asarray(obs, dtype=np.float64)]
    actions: list[object] = []
    for t in range(steps):
        action = controller(t, observations[-1])
        obs, _, terminated, truncated, _ = env.step(action)
        observations.append(np.asarray(obs, dtype=np.float64))
        actions.append(action)
        if terminated or (truncated and t + 1 < steps):
            raise RuntimeError(f"{env_id}: the demonstration ended at step {t + 1} of {steps}")
    env.close()
    return np.stack(observations), actions


def dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The gain K of u = -K x for x' = A x + B u, by iterating the Riccati equation."""
    p = q.copy()
    for _ in range(5000):
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p_next = q + a.T @ p @ (a - b @ k)
        if np.max(np.abs(p_next - p)) < 1e-10 * max(1.0, np.max(np.abs(p))):
            p = p_next
            break
        p = p_next
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)


def min_jerk(t: float, knots: list[tuple[float, float]]) -> tuple[float, float, float, float]:
    """Position, velocity, acceleration and jerk at t of a path through (time, position)
    knots, each leg a minimum-jerk blend (it holds where two knots share a position)."""
    if t <= knots[0][0]:
        return knots[0][1], 0.0, 0.0, 0.0
    for (t0, x0), (t1, x1) in itertools.pairwise(knots):
        if t <= t1:
            span, d = t1 - t0, x1 - x0
            s = (t - t0) / span
            return (
                x0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5),
                d * (30 * s**2 - 60 * s**3 + 30 * s**4) / span,
                d * (60 * s - 180 * s**2 + 120 * s**3) / span**2,
                d * (60 - 360 * s + 360 * s**2) / span**3,
            )
    return knots[-1][1], 0.0, 0.0, 0.0


# CartPole-v1 -------------------------------------------------------------------------------

CARTPOLE_TAU = 0.02


def cartpole_step(s: np.ndarray, force: float) -> np.ndarray:
    """gymnasium's CartPole-v1 step (its Euler integrator) with a force of any value."""
    gravity, masscart, masspole, length = 9.8, 1.0, 0.1, 0.5
    total_mass, polemass_length = masscart + masspole, masspole * length
    x, x_dot, theta, theta_dot = s
    cos, sin = math.cos(theta), math.sin(theta)
    temp = (force + polemass_length * theta_dot**2 * sin) / total_mass
    theta_acc = (gravity * sin - cos * temp) / (
        length * (4.0 / 3.0 - masspole * cos**2 / total_mass)
    )
    x_acc = temp - polemass_length * theta_acc * cos / total_mass
    tau = CARTPOLE_TAU
    return np.array(
        [x + tau * x_dot, x_dot + tau * x_acc, theta + tau * theta_dot, theta_dot + tau * theta_acc]
    )


def cartpole_gain(q: list[float], r: float) -> np.ndarray:
    """LQR gain on CartPole's step linearised (central differences) at rest upright."""
    eps = 1e-6
    zero = np.zeros(4)
    a = np.column_stack(
        [
            (cartpole_step(zero + eps * e, 0.0) - cartpole_step(zero - eps * e, 0.0)) / (2 * eps)
            for e in np.eye(4)
        ]
    )
    b = ((cartpole_step(zero, eps) - cartpole_step(zero, -eps)) / (2 * eps)).reshape(4, 1)
    return dlqr(a, b, np.diag(q), np.array([[r]]))


def cartpole_tracker(
    reference: Callable[[float], tuple[float, float, float, float]], q: list[float], r: float
) -> Callable[[int, np.ndarray], int]:
    """Pushes right (1) where the LQR force towards the reference state is positive. The
    reference state leans the pole by a / g (and its rate by jerk / g), the tilt at which
    the pole rides a cart accelerating at a."""
    gain = cartpole_gain(q, r)

    def act(t: int, obs: np.ndarray) -> int:
        x, v, a, jerk = reference((t + 1) * CARTPOLE_TAU)
        error = obs - np.array([x, v, a / 9.8, jerk / 9.8])
        return int(-(gain @ error)[0] > 0.0)

    return act


def record_cartpole_shuttle() -> Demo:
    steps, seed = 500, 0
    knots = [(0.3, 0.0), (2.3, 0.8), (3.1, 0.8), (5.9, -0.8), (6.7, -0.8), (8.7, 0.0)]
    controller = cartpole_tracker(lambda t: min_jerk(t, knots), [10.0, 4.0, 10.0, 1.0], 1.0)
    obs, actions = roll("CartPole-v1", steps, 500, seed, controller)
    return Demo(
        "CartPole-v1",
        obs,
        np.array(actions, dtype=np.int64),
        seed,
        0,
        500,
        "CartPole-v1: the cart shuttled from 0 to +0.8 m, held, to -0.8 m, held, and back "
        "to 0 (minimum-jerk legs of 2-2.8 s, 10 s in all) while the pole stays balanced; "
        "LQR on the linearised dynamics, its force's sign as the action.",
    )


def record_cartpole_sway() -> Demo:
    steps, seed = 500, 1
    period, amplitude = 4.0, 0.4

    def sway(t: float) -> tuple[float, float, float, float]:
        w = 2 * math.pi / period
        sin, cos = math.sin(w * t), math.cos(w * t)
        return (
            amplitude * sin,
            amplitude * w * cos,
            -amplitude * w**2 * sin,
            -amplitude * w**3 * cos,
        )

    controller = cartpole_tracker(sway, [10.0, 1.0, 10.0, 1.0], 0.05)
    obs, actions = roll("CartPole-v1", steps, 500, seed, controller)
    return Demo(
        "CartPole-v1",
        obs,
        np.array(actions, dtype=np.int64),
        seed,
        0,
        500,
        "CartPole-v1: the cart swaying sinusoidally, +-0.4 m with a 4 s period, for 10 s "
        "while the pole stays balanced; LQR on the linearised dynamics, its force's sign "
        "as the action.",
    )


# Pendulum-v1 -------------------------------------------------------------------------------

# theta'' = 3 g / (2 l) sin(theta) + 3 / (m l^2) u = 15 sin(theta) + 3 u, dt = 0.05, |u| <= 2.
# (time s, angle rad from upright): caught upright, then +0.3 rad, then -0.3 rad.
PENDULUM_HOLDS = [(5.0, 0.0), (6.0, 0.3), (9.0, 0.3), (10.5, -0.3)]


def pendulum_controller() -> Callable[[int, np.ndarray], np.ndarray]:
    """Energy pumping until the pendulum comes near the held angle slowly enough, then a PD
    law about it with the torque that cancels gravity there (u = -5 sin(theta_ref))."""
    caught = False

    def act(t: int, obs: np.ndarray) -> np.ndarray:
        nonlocal caught
        theta, theta_dot = math.atan2(obs[1], obs[0]), float(obs[2])
        theta_ref, theta_ref_dot, _, _ = min_jerk(t * 0.05, PENDULUM_HOLDS)
        error = (theta - theta_ref + math.pi) % (2 * math.pi) - math.pi
        if not caught and abs(error) < 0.6 and abs(theta_dot) < 2.0:
            caught = True
        elif caught and abs(error) > 1.0:  # lost it: pump again
            caught = False
        if caught:
            u = -5.0 * math.sin(theta_ref) - 10.0 * error - 2.6 * (theta_dot - theta_ref_dot)
        else:
            energy = 0.5 * theta_dot**2 + 15.0 * (math.cos(theta) - 1.0)  # 0 at rest upright
            u = -4.0 * energy * theta_dot if abs(energy) > 0.5 else -2.0 * theta_dot
        return np.array([min(2.0, max(-2.0, u))])

    return act


def record_pendulum_swing_hold() -> Demo:
    steps, seed = 300, 53
    obs, actions = roll("Pendulum-v1", steps, steps, seed, pendulum_controller())
    theta = np.arctan2(obs[:, 1], obs[:, 0])
    reference = np.array([min_jerk(t * 0.05, PENDULUM_HOLDS)[0] for t in range(steps + 1)])
    off = np.flatnonzero(np.abs(theta - reference) >= 0.1)  # the swing-up is over after
    score_from = int(off[-1]) + 1 if len(off) else 0
    if score_from > steps - 150:
        raise RuntimeError("Pendulum-v1: the swing-up did not settle in time")
    return Demo(
        "Pendulum-v1",
        obs,
        np.stack(actions).astype(np.float64),
        seed,
        score_from,
        steps,
        "Pendulum-v1: a swing-up from near the bottom by energy pumping, caught upright, "
        "then holds at +0.3 rad (from 6 s) and -0.3 rad (from 10.5 s) from upright with "
        "the torque that cancels gravity there and a PD law; scored from score_from, "
        "where the swing-up is over (within 0.1 rad of the held angle from there on).",
    )


# Reacher-v5 --------------------------------------------------------------------------------

REACHER_LINKS = (0.1, 0.11)  # shoulder to elbow, elbow to fingertip (m)
REACHER_DT = 0.02
REACHER_CENTER, REACHER_RADIUS, REACHER_PERIOD = (0.12, 0.0), 0.07, 1.8
REACHER_APPROACH = 0.4  # s to the circle's first point, then two laps


def reacher_ik(p: np.ndarray) -> np.ndarray:
    """Joint angles (elbow bent positively) that put the fingertip at p."""
    l1, l2 = REACHER_LINKS
    c2 = (p @ p - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = math.acos(min(1.0, max(-1.0, c2)))
    q1 = math.atan2(p[1], p[0]) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return np.array([q1, q2])


def reacher_controller() -> Callable[[int, np.ndarray], np.ndarray]:
    """Fingertip path to joint angles by inverse kinematics (velocities by differences),
    then a PD law on the joints with the velocity the path asks for as feed-forward."""
    start: list[np.ndarray] = []
    center = np.array(REACHER_CENTER)

    def path(t: float) -> np.ndarray:
        first = center + np.array([REACHER_RADIUS, 0.0])
        if t < REACHER_APPROACH:
            s = min_jerk(t, [(0.0, 0.0), (REACHER_APPROACH, 1.0)])[0]
            return start[0] + s * (first - start[0])
        phase = 2 * math.pi * (t - REACHER_APPROACH) / REACHER_PERIOD
        return center + REACHER_RADIUS * np.array([math.cos(phase), math.sin(phase)])

    def act(t: int, obs: np.ndarray) -> np.ndarray:
        q = np.arctan2(obs[2:4], obs[0:2])
        q_dot = obs[6:8]
        if not start:
            start.append(obs[8:10] + obs[4:6])
        now, ahead = (t + 1) * REACHER_DT, (t + 2) * REACHER_DT
        q_ref = reacher_ik(path(now))
        q_ref_dot = (reacher_ik(path(ahead)) - q_ref) / REACHER_DT
        error = (q - q_ref + math.pi) % (2 * math.pi) - math.pi
        u = -1.0 * error - 0.08 * (q_dot - q_ref_dot) + 0.005 * q_ref_dot
        return np.clip(u, -1.0, 1.0)

    return act


def record_reacher_circle() -> Demo:
    steps, seed = 200, 0
    obs, actions = roll("Reacher-v5", steps, steps, seed, reacher_controller())
    return Demo(
        "Reacher-v5",
        obs,
        np.stack(actions).astype(np.float64),
        seed,
        round(REACHER_APPROACH / REACHER_DT),
        steps,
        "Reacher-v5: the fingertip (obs[8:10] + obs[4:6]) moved to (0.19, 0) m and then "
        "tracing a circle of radius 0.07 m around (0.12, 0) m, two laps of 1.8 s; inverse "
        "kinematics and a joint PD law; scored from score_from, where the circle begins.",
    )


# InvertedPendulum-v5 -----------------------------------------------------------------------


def inverted_pendulum_gain() -> np.ndarray:
    """LQR gain on one env step of the MuJoCo model, linearised at rest upright by central
    differences of the simulation itself (state and control perturbed, one step run)."""
    env = gym.make("InvertedPendulum-v5").unwrapped
    env.reset(seed=0)
    nq = env.model.nq

    def step(state: np.ndarray, u: float) -> np.ndarray:
        env.set_state(state[:nq], state[nq:])
        env.do_simulation(np.array([u]), env.frame_skip)
        return np.concatenate([env.data.qpos, env.data.qvel])

    eps, zero = 1e-6, np.zeros(2 * nq)
    a = np.column_stack(
        [
            (step(zero + eps * e, 0.0) - step(zero - eps * e, 0.0)) / (2 * eps)
            for e in np.eye(2 * nq)
        ]
    )
    b = ((step(zero, eps) - step(zero, -eps)) / (2 * eps)).reshape(-1, 1)
    env.close()
    return dlqr(a, b, np.diag([100.0, 10.0, 10.0, 1.0]), np.array([[0.1]]))


def record_inverted_pendulum_steps() -> Demo:
    steps, seed, cap = 350, 0, 1000
    dt = 0.04
    knots = [(1.0, 0.0), (3.0, 0.3), (5.4, 0.3), (8.2, -0.3), (10.6, -0.3), (12.6, 0.0)]
    gain = inverted_pendulum_gain()

    def act(t: int, obs: np.ndarray) -> np.ndarray:
        # (cart x, hinge angle, their rates); the pole leans by a / g to ride the cart.
        x, v, a, jerk = min_jerk((t + 1) * dt, knots)
        error = obs - np.array([x, a / 9.81, v, jerk / 9.81])
        return np.clip(-(gain @ error), -3.0, 3.0)

    obs, actions = roll("InvertedPendulum-v5", steps, cap, seed, act)
    return Demo(
        "InvertedPendulum-v5",
        obs,
        np.stack(actions).astype(np.float64),
        seed,
        0,
        cap,
        "InvertedPendulum-v5: the cart stepping 0 -> +0.3 -> -0.3 -> 0 m (minimum-jerk "
        "legs of 2-2.8 s, each position held 2.4 s, 14 s in all) while the pole stays "
        "balanced; LQR on a linearisation of the MuJoCo simulation.",
    )


RECORDERS: dict[str, Callable[[], Demo]] = {
    "cartpole_shuttle": record_cartpole_shuttle,
    "cartpole_sway": record_cartpole_sway,
    "pendulum_swing_hold": record_pendulum_swing_hold,
    "reacher_circle": record_reacher_circle,
    "inverted_pendulum_steps": record_inverted_pendulum_steps,
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help=", ".join(RECORDERS))
    parser.add_argument("--all", action="store_true", help="record every demonstration")
    parser.add_argument("--out", type=Path, default=HERE, help="folder for the .npz files")
    args = parser.parse_args(argv)
    names = list(RECORDERS) if args.all else args.names
    unknown = sorted(set(names) - set(RECORDERS))
    if unknown:
        parser.error(f"no such demonstration: {', '.join(unknown)}")
    if not names:
        parser.error(f"name a demonstration ({', '.join(RECORDERS)}) or pass --all")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in names:
        demo = RECORDERS[name]()
        path = args.out / f"{name}.npz"
        demo.save(path)
        print(
            f"{path}: {demo.env_id}, T = {len(demo.actions)}, score_from = {demo.score_from}, "
            f"{path.stat().st_size / 1024:.1f} kB"
        )


if __name__ == "__main__":
    main()
