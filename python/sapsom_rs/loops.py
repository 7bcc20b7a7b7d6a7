"""Episode loops: exploration, rollout and control, and their seeding.

Exploration episodes run without gymnasium's time limit and end by
termination (as the paper trained on CartPole) or at a step cap; evaluation
episodes are capped (200 steps, the paper's ``CartPole-v0`` setting). Greedy
control on the native backend runs entirely in Rust, parallel across cores.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Goal, PlannerSpec, SapSom, SapSomError
from sapsom_rs.environment import Backend, Environment, GymnasiumEnvironment, make_environment
from sapsom_rs.episodes import Episode
from sapsom_rs.planning import PAPER_PLANNING, Planning

#: Guard against an exploration episode that never terminates (a random
#: CartPole episode lasts about 22 steps).
MAX_EXPLORATION_STEPS = 100_000


def rollout(
    env: Environment,
    first: npt.NDArray[np.float32],
    choose: Callable[[npt.NDArray[np.float32]], int | npt.NDArray[np.float64]],
    max_steps: int,
) -> Episode:
    """Steps ``env`` from observation ``first`` with ``choose(obs)`` until the
    episode terminates (the pole falls), is truncated (an environment with a
    time limit) or ``max_steps`` actions have been taken; the rewards are
    recorded where the environment reports them (:class:`GymnasiumEnvironment`).
    ``choose`` returns a model action, or a continuous action (an array) for
    a ``Box`` action space, recorded in the episode's ``inputs`` beside the
    nearest model action. An episode with a continuous action records an
    input for every step: a model action's is its action value."""
    scored = env if isinstance(env, GymnasiumEnvironment) else None
    states = [first]
    actions: list[int] = []
    rewards: list[float] = []
    inputs: list[npt.NDArray[np.float64]] = []
    continuous = False
    obs, terminated, truncated = first, False, False
    while not (terminated or truncated) and len(actions) < max_steps:
        action = choose(obs)
        if isinstance(action, np.ndarray):
            if scored is None:
                raise SapSomError(
                    "continuous actions need a gymnasium environment with a Box space"
                )
            obs, terminated = scored.step_input(action)
            inputs.append(np.asarray(action, np.float64).reshape(-1))
            action = scored.nearest_action(action)
            continuous = True
        else:
            obs, terminated = env.step(action)
            if scored is not None and scored.action_values is not None:
                inputs.append(scored.action_values[action])
        actions.append(action)
        states.append(obs)
        if scored is not None:
            rewards.append(scored.reward)
            truncated = scored.truncated
    return Episode(
        np.asarray(states, dtype=np.float32),
        np.asarray(actions, np.int64),
        terminated,
        None if scored is None else np.asarray(rewards, np.float64),
        np.asarray(inputs, np.float64) if continuous else None,
    )


def exploration_episode(
    env: Environment,
    choose: Callable[[npt.NDArray[np.float32]], int],
    *,
    seed: int | None = None,
    max_steps: int | None = None,
) -> Episode:
    """An exploration episode: ``choose(obs)`` from a reset until the episode
    terminates (the pole falls), or for at most ``max_steps`` actions."""
    first = env.reset(seed)
    episode = rollout(env, first, choose, max_steps or MAX_EXPLORATION_STEPS)
    if max_steps is None and not episode.terminated:
        raise SapSomError(f"an exploration episode lasted {MAX_EXPLORATION_STEPS} steps")
    return episode


def random_episode(
    env: Environment,
    rng: np.random.Generator,
    *,
    seed: int | None = None,
    n_actions: int = 2,
    max_steps: int | None = None,
    hold: float = 1.0,
) -> Episode:
    """Playful exploration: uniformly random actions (for CartPole: pushes)
    until the episode terminates or ``max_steps`` actions. With ``hold`` h > 1
    a new action is drawn with probability 1 / h at each step (draws come a
    geometric number of steps apart, mean h; a draw may repeat the action), so
    actions persist; h = 1 draws each step's action (the paper's, and the same
    random stream)."""
    if hold < 1.0:
        raise SapSomError(f"hold must be >= 1, got {hold}")
    if hold == 1.0:
        return exploration_episode(
            env, lambda _: int(rng.integers(n_actions)), seed=seed, max_steps=max_steps
        )
    held = [int(rng.integers(n_actions))]

    def choose(_: npt.NDArray[np.float32]) -> int:
        if rng.random() < 1.0 / hold:
            held[0] = int(rng.integers(n_actions))
        return held[0]

    return exploration_episode(env, choose, seed=seed, max_steps=max_steps)


def replay(env: Environment, start: npt.ArrayLike, actions: Sequence[int]) -> Episode:
    """The real episode from the float64 state ``start`` under ``actions``,
    stopped where the pole falls."""
    env.state = start
    first = np.asarray(env.state, dtype=np.float32)
    planned = iter(actions)
    return rollout(env, first, lambda _: next(planned), len(actions))


def control_episodes(
    model: SapSom,
    goal: Goal,
    seeds: Sequence[int],
    *,
    backend: Backend,
    env_id: str = "CartPole-v1",
    planning: Planning = PAPER_PLANNING,
    max_steps: int = 200,
    learn: bool = False,
    env: Environment | None = None,
    **gymnasium_options: Any,
) -> list[Episode]:
    """Control towards ``goal``, one episode per reset seed: compiled once
    for ``planning``, or, with ``learn=True``, learning on (each episode
    streamed into the model, each decision by the planner refreshed on the
    model as it is then).

    The gymnasium backend steps gymnasium in Python (``env`` when given, else
    ``env_id`` made with ``gymnasium_options``), asking the planner for each
    action; the native backend runs every episode in one Rust call.
    ``max_steps`` caps the actions taken.
    """
    if planning.rest_pool is not None:
        raise SapSomError(
            "control episodes plan with the chain alone: the rest hold decides through "
            "SapSomAgent.decider (and `sapsom solve`)"
        )
    if planning.is_continuous:
        return _continuous_episodes(
            model, goal, seeds, backend, env_id, planning, max_steps, learn, env, gymnasium_options
        )
    spec = planning.spec()
    if backend == "native" and env is None:
        if learn:
            run = model.control_cartpole_online(goal, seeds, spec, max_steps=max_steps)
        else:
            run = model.planner(goal, spec).control_cartpole(seeds, max_steps=max_steps)
        return [
            Episode(
                run.states[i, : steps + 1].astype(np.float32),
                run.actions[i, :steps].copy(),
                bool(run.terminated[i]),
            )
            for i, steps in enumerate(run.steps.tolist())
        ]
    if env is None:
        env = make_environment(backend, env_id, **gymnasium_options)
    episodes = []
    for seed in seeds:
        first = env.reset(int(seed))
        if learn:
            decide = _table_decision(model, goal, spec)
            episodes.append(_learning_rollout(model, env, first, decide, max_steps))
        else:
            planner = model.planner(goal, spec)
            episodes.append(rollout(env, first, planner.act, max_steps))
    return episodes


def _continuous_episodes(
    model: SapSom,
    goal: Goal,
    seeds: Sequence[int],
    backend: Backend,
    env_id: str,
    planning: Planning,
    max_steps: int,
    learn: bool,
    env: Environment | None,
    gymnasium_options: dict[str, Any],
) -> list[Episode]:
    """:func:`control_episodes` for a planning of continuous actions: a ``Box``
    action space receives them, a discrete one the nearest model action.
    With ``learn=True`` each episode is streamed into the model (the inputs
    taken into its readout on ``(u, v)``) and the planner compiled anew for
    each decision."""
    if env is None:
        env = make_environment(backend, env_id, **gymnasium_options)
    box = isinstance(env, GymnasiumEnvironment) and env.action_values is not None
    settings = planning.continuous_settings(env)
    episodes = []
    for seed in seeds:
        first = env.reset(int(seed))
        if learn:
            decide = _continuous_decision(model, env, goal, settings)
            episodes.append(_learning_rollout(model, env, first, decide, max_steps))
        else:
            planner = model.continuous_planner(goal, **settings)
            act = planner.act if box else planner.act_discrete
            episodes.append(rollout(env, first, act, max_steps))
    return episodes


#: What a decision during a learning episode gives: the model action, the
#: continuous action it stands for where one was planned (else None), and what
#: the environment receives (the model action, or the continuous action).
Decision = tuple[int, npt.NDArray[np.float64] | None, int | npt.NDArray[np.float64]]


def _table_decision(
    model: SapSom, goal: Goal, spec: PlannerSpec
) -> Callable[[npt.NDArray[np.float32]], Decision]:
    """Decisions by ``model.act``: the planner refreshed on the model as it is."""

    def decide(obs: npt.NDArray[np.float32]) -> Decision:
        action = model.act(obs, goal, spec)
        return action, None, action

    return decide


def _continuous_decision(
    model: SapSom, env: Environment, goal: Goal, settings: dict[str, Any]
) -> Callable[[npt.NDArray[np.float32]], Decision]:
    """Decisions by the continuous planner compiled anew on the model as it is:
    the action itself for a ``Box`` space, the nearest model action otherwise."""
    box = env if isinstance(env, GymnasiumEnvironment) and env.action_values is not None else None

    def decide(obs: npt.NDArray[np.float32]) -> Decision:
        planner = model.continuous_planner(goal, **settings)
        if box is None:
            action = planner.act_discrete(obs)
            return action, None, action
        value = planner.act(obs)
        return box.nearest_action(value), value, value

    return decide


def _learning_rollout(
    model: SapSom,
    env: Environment,
    first: npt.NDArray[np.float32],
    decide: Callable[[npt.NDArray[np.float32]], Decision],
    max_steps: int,
) -> Episode:
    """One control episode streamed into ``model`` as it happens (what
    ``SapSom.control_cartpole_online`` does natively), each decision by
    ``decide`` on the model as it is then; a continuous action taken is
    learned by the readout on ``(u, v)``."""
    model.begin_episode(first)
    last: list[tuple[int, npt.NDArray[np.float64] | None]] = []

    def observe(obs: npt.NDArray[np.float32]) -> None:
        action, value = last[-1]
        model.observe(action, obs, action_input=value)

    def choose(obs: npt.NDArray[np.float32]) -> int | npt.NDArray[np.float64]:
        if last:
            observe(obs)
        action, value, sent = decide(obs)
        last.append((action, value))
        return sent

    episode = rollout(env, first, choose, max_steps)
    observe(episode.states[-1])
    model.end_episode(terminated=episode.terminated)
    return episode


def seeds_for(seed: int, purpose: str, count: int) -> list[int]:
    """``count`` reset seeds for one purpose of a run, derived from its seed so
    that experiments draw independent streams and one seed fixes them all."""
    key = [seed, *purpose.encode()]
    state = np.random.SeedSequence(key).generate_state(count, dtype=np.uint32)
    return [int(s) for s in state]
