"""What limits InvertedDoublePendulum-v5: the learned fit at the goal against MuJoCo's.

1. MuJoCo's linearisation at upright and at rest, ``u' = A u + B v``, by central
   finite differences on the state ``tasks.double_pendulum_state`` gives (angles).
2. The model's at the goal (``ContinuousPlanner.linearisation``) after the double
   balancing recipe's exploration with full pushes (-1, 0, 1) and with the recipe's
   pushes (-0.3, 0, 0.3), on a 10 x 10 map, 50 + 500 episodes, no practice: the
   largest error per row of ``A`` and the second link's gravity term
   ``A[theta2_dot, theta2]``.
3. ``sapsom solve``'s evaluation by the task's recipe on each seed, and LQR on
   MuJoCo's linearisation (the task's precision, action cost 10, clipped to the
   action space) from the first state of every episode the recipe let fall.

    python benches/double_pendulum_fit.py --seeds 100-101    # about 1 minute

Needs the ``tasks`` extra (MuJoCo) and scipy.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import gymnasium
import numpy as np
import scipy.linalg
from sapsom_rs.recipes import train_agent
from sapsom_rs.studies.grid import parse_seeds
from sapsom_rs.tasks import double_pendulum_state, get, solve

ENV_ID = "InvertedDoublePendulum-v5"
STATE = ("x", "theta1", "theta2", "x_dot", "theta1_dot", "theta2_dot")


def mujoco_linearisation(eps: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (6 x 6) and ``B`` (6,) of one environment step at upright and at rest."""
    env = gymnasium.make(ENV_ID).unwrapped
    env.reset(seed=0)

    def step(u: np.ndarray, v: float) -> np.ndarray:
        env.set_state(u[:3], u[3:])
        obs, *_ = env.step(np.array([v]))
        return double_pendulum_state(np.asarray(obs, np.float32), None)

    zero = np.zeros(6)
    a = np.column_stack(
        [(step(zero + eps * e, 0.0) - step(zero - eps * e, 0.0)) / (2 * eps) for e in np.eye(6)]
    )
    b = (step(zero, eps) - step(zero, -eps)) / (2 * eps)
    return a, b


def lqr_gain(a: np.ndarray, b: np.ndarray, precision: np.ndarray, cost: float) -> np.ndarray:
    p = scipy.linalg.solve_discrete_are(a, b[:, None], np.diag(precision), cost * np.eye(1))
    return np.linalg.solve(cost + b[None, :] @ p @ b[:, None], b[None, :] @ p @ a)


def held_by_lqr(start: np.ndarray, gain: np.ndarray, steps: int = 1000) -> int:
    """Steps LQR on MuJoCo's linearisation keeps the pendulum up from ``start``."""
    env = gymnasium.make(ENV_ID, max_episode_steps=steps)
    env.reset(seed=0)
    env.unwrapped.set_state(start[:3].astype(np.float64), start[3:].astype(np.float64))
    u = start
    for t in range(steps):
        v = np.clip(-gain @ u, -1.0, 1.0)
        obs, _, terminated, truncated, _ = env.step(v.astype(np.float32))
        u = double_pendulum_state(np.asarray(obs, np.float32), None)
        if terminated or truncated:
            return t + 1
    return steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--seeds", type=parse_seeds, default=parse_seeds("100-101"))
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    np.set_printoptions(precision=3, suppress=True)
    a_true, b_true = mujoco_linearisation()
    print("MuJoCo's A:\n", a_true, "\nMuJoCo's B:", b_true)
    task = get(ENV_ID)
    gain = lqr_gain(a_true, b_true, np.asarray(task.precision), 10.0)
    for seed in args.seeds:
        for pushes in (1.0, 0.3):
            recipe = replace(task.recipe, rows=10, cols=10, train_episodes=500, practice_episodes=0)
            agent = train_agent(
                recipe,
                seed=seed,
                env_id=ENV_ID,
                actions=[-pushes, 0.0, pushes],
                observation=double_pendulum_state,
            )
            planner = agent.model.continuous_planner(
                task.goal(), **recipe.planning.continuous_settings(agent.env)
            )
            lin = planner.linearisation()
            error = np.abs(np.asarray(lin["a"]) - a_true).max(axis=1)
            print(
                f"seed {seed}, pushes +-{pushes:g}, {agent.env_steps} steps: largest error per "
                f"row of A {np.round(error, 3)}; A[theta2_dot, theta2] "
                f"{lin['a'][5][2]:.2f} (MuJoCo's {a_true[5, 2]:.2f})"
            )
        results, solved = solve.run(solve.SolveConfig(ENV_ID, seed=seed, episodes=args.episodes))
        fallen = [e for e in solved.sapsom.episodes if e.terminated]
        held = [held_by_lqr(e.states[0], gain) for e in fallen]
        print(
            f"seed {seed}: the recipe returns {results['evaluation']['mean_return']:.0f}; "
            f"{len(fallen)} of {args.episodes} episodes fell; LQR on MuJoCo's linearisation "
            f"from their starts holds {held} steps"
        )


if __name__ == "__main__":
    main()
