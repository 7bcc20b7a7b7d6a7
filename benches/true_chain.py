"""What limits a swing-up recipe: the model, or the chain on its units.

For each seed a model learns the task by its recipe (exploration only, no
reward). Its value planner's readout chain is then built again with every
point stepped by the environment's true dynamics instead of the readout (the
point set into the environment; the same holds, the same cost, the same
semi-Markov value iteration and the same decision between units), and both
planners are scored on the task's evaluation resets. The gap between the two
is what the readouts' errors cost; the gap between the true chain and the
best policy is what the chain's cells and the goal's cost cost. Each row
also has the readouts' one-step errors against the true dynamics on the
chain's points (``error_own``: each action's own readout; ``error_input``:
the one that takes the action as an input), relative to the points' spread.

``--optimum`` adds the best policy for the task's actions: on MountainCar-v0,
value iteration of the time to the flag on a 400 x 400 grid of the true
dynamics at the task's action repeat; on Pendulum-v1, of the environment's own
cost (discount 0.995) on a 301 x 301 grid of angle and velocity; acting
greedily on it. (A recipe on the point chain gets no true chain: Pendulum's rows
give the recipe and the best policy, MountainCar's the recipe, the one-step
errors on the point chain's points and the best policy.)

    .venv/bin/python benches/true_chain.py --env MountainCar-v0 --seeds 100-109
    .venv/bin/python benches/true_chain.py --env Acrobot-v1 --seeds 100-103 --episodes 30
    .venv/bin/python benches/true_chain.py --env MountainCar-v0 --seeds 10-19 --optimum
    .venv/bin/python benches/true_chain.py --env Pendulum-v1 --seeds 10-19 --optimum --episodes 100
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from dataclasses import replace

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from sapsom_rs import Planner, SapSom
from sapsom_rs.env import seeds_for
from sapsom_rs.studies.grid import parse_seeds
from sapsom_rs.tasks import registry
from sapsom_rs.tasks.solve import SolveConfig, evaluate, train

Step = Callable[[npt.NDArray[np.float64], int], tuple[npt.NDArray[np.float64], bool]]
MOUNTAIN_CAR = "MountainCar-v0"


def true_step(env_id: str, repeat: int) -> Step:
    """One decision (``repeat`` environment steps) of the true dynamics from
    an observation: the next observation and whether the episode ended."""
    raw = gym.make(env_id).unwrapped
    if env_id == MOUNTAIN_CAR:

        def car(x: npt.NDArray[np.float64], a: int) -> tuple[npt.NDArray[np.float64], bool]:
            p, v, _, done = mountain_car(np.array([x[0]]), np.array([x[1]]), a, repeat)
            return np.array([p[0], v[0]]), bool(done[0])

        return car
    if env_id == "Acrobot-v1":

        def acrobot(x: npt.NDArray[np.float64], a: int) -> tuple[npt.NDArray[np.float64], bool]:
            raw.state = np.array([np.arctan2(x[1], x[0]), np.arctan2(x[3], x[2]), x[4], x[5]])
            for _ in range(repeat):
                obs, _, terminated, _, _ = raw.step(a)
                if terminated:
                    break
            return np.asarray(obs, np.float64), bool(terminated)

        return acrobot
    raise SystemExit(
        f"the true dynamics are written for {MOUNTAIN_CAR} and Acrobot-v1, not {env_id}"
    )


def mountain_car(
    p: npt.NDArray[np.float64], v: npt.NDArray[np.float64], a: int, repeat: int
) -> tuple[
    npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]
]:
    """gymnasium's MountainCar-v0 for ``repeat`` steps of action ``a`` from
    arrays of states, each frozen once at the flag: the states, the steps
    taken and whether the flag was reached."""
    steps, done = np.zeros_like(p), np.zeros(p.shape, bool)
    for _ in range(repeat):
        v2 = np.clip(v + (a - 1) * 0.001 + np.cos(3 * p) * -0.0025, -0.07, 0.07)
        p2 = np.clip(p + v2, -1.2, 0.6)
        v2 = np.where((p2 == -1.2) & (v2 < 0), 0.0, v2)
        steps += ~done
        p, v = np.where(done, p, p2), np.where(done, v, v2)
        done |= (p >= 0.5) & (v >= 0)
    return p, v, steps, done


PENDULUM = "Pendulum-v1"
PENDULUM_TORQUES = (-2.0, 0.0, 2.0)


def pendulum(
    theta: npt.NDArray[np.float64], omega: npt.NDArray[np.float64], torque: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """gymnasium's Pendulum-v1 for one step of ``torque`` from arrays of
    angles and velocities: the next ones and the step's cost."""
    wrapped = (theta + np.pi) % (2 * np.pi) - np.pi
    cost = wrapped**2 + 0.1 * omega**2 + 0.001 * torque**2
    omega2 = np.clip(omega + (15.0 * np.sin(theta) + 3.0 * torque) * 0.05, -8.0, 8.0)
    return theta + omega2 * 0.05, omega2, cost


def pendulum_optimum(size: int = 301, discount: float = 0.995) -> Callable[[npt.ArrayLike], int]:
    """The greedy policy on Pendulum's discounted cost with its three torques,
    by value iteration on a ``size`` x ``size`` grid of angle (periodic) and
    velocity (bilinear between nodes)."""
    thetas = np.linspace(-np.pi, np.pi, size, endpoint=False)
    omegas = np.linspace(-8.0, 8.0, size)

    def interpolate(v, theta, omega):
        ft = ((theta + np.pi) % (2 * np.pi)) / (2 * np.pi) * size
        fo = (np.clip(omega, -8.0, 8.0) + 8.0) / 16.0 * (size - 1)
        i, j = np.floor(ft).astype(int) % size, np.clip(np.floor(fo).astype(int), 0, size - 2)
        a, b = ft - np.floor(ft), fo - j
        k = (i + 1) % size
        return (
            v[i, j] * (1 - a) * (1 - b)
            + v[k, j] * a * (1 - b)
            + v[i, j + 1] * (1 - a) * b
            + v[k, j + 1] * a * b
        )

    tt, ww = np.meshgrid(thetas, omegas, indexing="ij")
    moves = [pendulum(tt, ww, u) for u in PENDULUM_TORQUES]
    v = np.zeros((size, size))
    for _ in range(5000):
        new = np.min([c + discount * interpolate(v, t, w) for t, w, c in moves], axis=0)
        if np.abs(new - v).max() < 1e-6:
            break
        v = new

    def act(u: npt.ArrayLike) -> int:
        theta, omega = np.array([np.arctan2(u[1], u[0])]), np.array([float(u[2])])
        q = [
            c[0] + discount * interpolate(v, t, w)[0]
            for t, w, c in (pendulum(theta, omega, torque) for torque in PENDULUM_TORQUES)
        ]
        return int(np.argmin(q))

    return act


def true_chain_q(model: SapSom, planner: Planner, step: Step) -> npt.NDArray[np.float64]:
    """The planner's readout chain with its points stepped by ``step``, and
    its action values by value iteration (the rule of ``planner/chain.rs``
    with the ends the environment gives, ``tau`` 1 where it ends)."""
    spec, goal = planner.spec, planner.goal
    chain = planner.readout_chain
    points, units = chain["points"].astype(np.float64), chain["point_units"]
    codebook = model.codebook.reshape(model.n_units, model.dim).astype(np.float64)
    lam = np.asarray(model.recognition_weights, np.float64)
    target, precision = goal.target.astype(np.float64), goal.precision.astype(np.float64)
    kappa, beta = spec.step_cost or 0.0, spec.discount
    end = 1.0 / (1.0 - beta) if goal.at_end == "stay" else 0.0
    n, k = model.n_units, model.n_actions
    cost, landing = np.zeros((k, n)), np.zeros((k, n, n))
    for x0, s in zip(points, units, strict=True):
        for a in range(k):
            x, c, discount, alive, unit = x0, 0.0, 1.0, True, s
            for i in range(1, spec.max_hold + 1):
                x, ended = step(x, a)
                unit = int(np.argmin((lam * (codebook - x) ** 2).sum(axis=1)))
                here = float((precision * (x - target) ** 2).sum()) + kappa
                if ended:
                    c += discount * here * end
                    alive = False
                    break
                c += discount * here
                discount *= beta
                if i >= spec.hold and unit != s:
                    break
            cost[a, s] += c
            if alive:
                landing[a, unit, s] += discount
    per_unit = np.maximum(np.bincount(units, minlength=n), 1)
    cost, landing = cost / per_unit, landing / per_unit
    v = np.zeros(n)
    while True:
        q = cost + np.einsum("ajs,j->as", landing, v)
        if np.abs(q.min(axis=0) - v).max() < 1e-9:
            return q
        v = q.min(axis=0)


def shepard(
    model: SapSom, q: npt.NDArray[np.float64], neighbours: int
) -> Callable[[npt.ArrayLike], int]:
    """The value planner's decision between units on the action values ``q``."""
    codebook = model.codebook.reshape(model.n_units, model.dim).astype(np.float64)
    lam = np.asarray(model.recognition_weights, np.float64)

    def act(u: npt.ArrayLike) -> int:
        d = (lam * (codebook - np.asarray(u, np.float64)) ** 2).sum(axis=1)
        near = np.argsort(d, kind="stable")[:neighbours]
        if d[near[0]] == 0:
            return int(np.argmin(q[:, near[0]]))
        w = 1 / d[near]
        return int(np.argmin(q[:, near] @ (w / w.sum())))

    return act


def optimum(repeat: int, size: int = 400) -> Callable[[npt.ArrayLike], int]:
    """The greedy policy on the time to MountainCar's flag, by value
    iteration on a ``size`` x ``size`` grid (bilinear between nodes)."""
    ps, vs = np.linspace(-1.2, 0.6, size), np.linspace(-0.07, 0.07, size)

    def interpolate(t, p, v):
        fp, fv = (p - ps[0]) / (ps[1] - ps[0]), (v - vs[0]) / (vs[1] - vs[0])
        i, j = np.clip(fp.astype(int), 0, size - 2), np.clip(fv.astype(int), 0, size - 2)
        a, b = np.clip(fp - i, 0, 1), np.clip(fv - j, 0, 1)
        return (
            t[i, j] * (1 - a) * (1 - b)
            + t[i + 1, j] * a * (1 - b)
            + t[i, j + 1] * (1 - a) * b
            + t[i + 1, j + 1] * a * b
        )

    pp, vv = np.meshgrid(ps, vs, indexing="ij")
    moves = [mountain_car(pp, vv, a, repeat) for a in range(3)]
    t = np.zeros((size, size))
    for _ in range(2000):
        new = np.min([c + np.where(d, 0.0, interpolate(t, p, v)) for p, v, c, d in moves], axis=0)
        new[(pp >= 0.5) & (vv >= 0)] = 0
        if np.abs(new - t).max() < 1e-6:
            break
        t = new

    def act(u: npt.ArrayLike) -> int:
        p, v = np.array([float(u[0])]), np.array([float(u[1])])
        q = []
        for a in range(3):
            p2, v2, c, d = mountain_car(p, v, a, repeat)
            q.append(c[0] + (0.0 if d[0] else interpolate(t, p2, v2)[0]))
        return int(np.argmin(q))

    return act


def one_step_errors(model: SapSom, planner: Planner, step: Step) -> dict[str, float]:
    """The readouts' one-step error against the true dynamics over the
    chain's points and every action, each component's RMSE relative to the
    points' spread in it, averaged over the components: each action's own
    readout, and (a model with action values) the one that takes the action
    as an input, both read as the planner reads them."""
    chain = planner.readout_chain or planner.point_chain
    points, readout = chain["points"], planner.spec.readout
    spread = points.std(axis=0) + 1e-12
    errors: dict[str, list[npt.NDArray[np.float64]]] = {"own": [], "input": []}
    for x in points:
        for a in range(model.n_actions):
            truth = step(x.astype(np.float64), a)[0]
            errors["own"].append(model.predict(x, [a], readout=readout)[0] - truth)
            if model.action_values is not None:
                v = model.action_values[a][None, :]
                errors["input"].append(model.predict_inputs(x, v, readout=readout)[0] - truth)
    return {
        f"error_{name}": round(float(np.mean(np.sqrt(np.mean(np.square(e), axis=0)) / spread)), 4)
        for name, e in errors.items()
        if e
    }


def score(
    task: registry.Task, policy: Callable[[npt.ArrayLike], int], resets: Sequence[int]
) -> float:
    """The mean return of ``policy`` on the task's evaluation ``resets``."""
    episodes = evaluate(task, lambda _: policy, resets).episodes
    return round(float(np.mean([e.rewards.sum() for e in episodes])), 1)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default=MOUNTAIN_CAR)
    parser.add_argument("--seeds", default="100-103")
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--rows", type=int, help="the map's side (default the recipe's)")
    parser.add_argument(
        "--optimum", action="store_true", help="add the best policy (MountainCar-v0, Pendulum-v1)"
    )
    args = parser.parse_args()
    task = registry.get(args.env)
    recipe = (
        task.recipe if args.rows is None else replace(task.recipe, rows=args.rows, cols=args.rows)
    )
    task = replace(task, recipe=recipe)
    step = None if args.env == PENDULUM else true_step(args.env, task.action_repeat)
    best = None
    if args.optimum and args.env == MOUNTAIN_CAR:
        best = optimum(task.action_repeat)
    elif args.optimum and args.env == PENDULUM:
        best = pendulum_optimum()
    for seed in parse_seeds(args.seeds):
        config = SolveConfig(args.env, seed=seed, episodes=args.episodes)
        agent, _ = train(task, recipe, config, False)
        planner = agent.model.planner(agent.planned(task.goal()), agent.planning.spec())
        resets = seeds_for(seed, "evaluation", args.episodes)
        row = {
            "env": args.env,
            "seed": seed,
            "rows": recipe.rows,
            "env_steps": agent.env_steps,
            "recipe": score(task, planner.act, resets),
        }
        if step is not None and planner.readout_chain is not None:
            q = true_chain_q(agent.model, planner, step)
            row["true_chain"] = score(
                task, shepard(agent.model, q, planner.spec.neighbours or 1), resets
            )
            row["unit_actions_agree"] = round(
                float(np.mean(q.argmin(0) == planner.q_values.argmin(0))), 3
            )
        if step is not None:
            row |= one_step_errors(agent.model, planner, step)
        if best is not None:
            row["best_policy"] = score(task, best, resets)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
