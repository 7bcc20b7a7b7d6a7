"""Episode loops on CartPole: backends, seeding and episode records.

Two backends give the same dynamics (the native one is gymnasium's CartPole
ported bit for bit, see ``tests/test_cartpole_parity.py``):

- ``"gymnasium"`` drives ``gymnasium.make(env_id)``;
- ``"native"`` drives the Rust :class:`sapsom_rs.CartPole` (its own random
  reset streams; greedy control runs entirely in Rust, parallel across cores).

Exploration episodes run on the unwrapped environment and end by termination
only, as the paper trained; evaluation episodes are capped (200 steps, the
paper's ``CartPole-v0`` setting).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal, Protocol

import gymnasium
import numpy as np
import numpy.typing as npt

from sapsom_rs._core import CartPole, Goal, SapSom, SapSomError

Backend = Literal["gymnasium", "native"]
BACKENDS: tuple[Backend, ...] = ("gymnasium", "native")

#: Guard against an exploration episode that never terminates (a random
#: CartPole episode lasts about 22 steps).
MAX_EXPLORATION_STEPS = 100_000


PlannerName = Literal["search", "path", "value"]
#: Every readout :meth:`sapsom_rs.SapSom.predict` knows.
ReadoutName = Literal[
    "mode",
    "expectation",
    "displacement",
    "local_linear",
    "displacement_density",
    "local_linear_density",
]
#: The readouts a planner plans on: the mode walk's tables, or rollouts of a
#: continuous readout (search and path planners only).
PlanReadoutName = Literal[
    "mode", "displacement", "local_linear", "displacement_density", "local_linear_density"
]


@dataclass(frozen=True)
class Planning:
    """The planner an agent controls with (see :class:`sapsom_rs.Planner`).

    The default is the paper's one-step greedy search."""

    planner: PlannerName = "search"
    horizon: int | None = None
    discount: float | None = None
    #: ``"mode"`` plans on the mode walk's tables (the paper's); a continuous
    #: readout makes the search or path planner search rollouts of it.
    readout: PlanReadoutName = "mode"

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


#: The paper's planning, the default of agents and control loops.
PAPER_PLANNING = Planning()


@dataclass(frozen=True)
class Episode:
    """One episode: ``states`` (T + 1, 4) float32 observations, ``actions`` (T,)."""

    states: npt.NDArray[np.float32]
    actions: npt.NDArray[np.int64]
    terminated: bool

    @property
    def steps(self) -> int:
        return len(self.actions)


@dataclass(frozen=True)
class Symmetry:
    """A reflection the dynamics are invariant under: if ``u_0, a_0, u_1, ...``
    can happen, so can ``signs * u_0, actions[a_0], signs * u_1, ...``.
    An agent given one learns each exploration episode and its mirror image
    (no extra environment steps)."""

    signs: tuple[float, ...]
    actions: tuple[int, ...]

    def check(self, dim: int, n_actions: int) -> None:
        """Fails unless the symmetry fits a model of ``dim`` and ``n_actions``."""
        if len(self.signs) != dim or sorted(self.actions) != list(range(n_actions)):
            raise SapSomError(
                f"a symmetry needs {dim} signs and a permutation of the {n_actions} actions, "
                f"got signs={self.signs}, actions={self.actions}"
            )

    def mirror(self, episode: Episode) -> Episode:
        """The mirror image of ``episode``."""
        signs = np.asarray(self.signs, dtype=np.float32)
        actions = np.asarray(self.actions, dtype=np.int64)[episode.actions]
        return Episode(episode.states * signs, actions, episode.terminated)


#: CartPole's mirror symmetry: every state component changes sign, left and
#: right pushes swap (the dynamics and both termination borders are symmetric).
CARTPOLE_MIRROR = Symmetry((-1.0, -1.0, -1.0, -1.0), (1, 0))


class Environment(Protocol):
    """The few verbs the experiments need from a CartPole."""

    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]: ...

    def step(self, action: int) -> tuple[npt.NDArray[np.float32], bool]:
        """Returns the observation and whether the pole fell (termination)."""
        ...

    @property
    def state(self) -> npt.NDArray[np.float64]: ...

    @state.setter
    def state(self, value: npt.ArrayLike) -> None: ...


class GymnasiumEnvironment:
    """``gymnasium.make(env_id).unwrapped``: termination only, no time limit.

    Step caps are applied by the loops below, so one environment serves
    exploration (uncapped) and evaluation (capped) alike.
    """

    def __init__(self, env_id: str = "CartPole-v1", *, render: bool = False) -> None:
        env = gymnasium.make(env_id, render_mode="rgb_array" if render else None)
        # CartPoleEnv's state and steps_beyond_terminated are not on gymnasium's Env type.
        self._env: Any = env.unwrapped
        self._wrapped = env

    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]:
        obs, _ = self._env.reset(seed=seed)
        return np.asarray(obs, dtype=np.float32)

    def step(self, action: int) -> tuple[npt.NDArray[np.float32], bool]:
        obs, _, terminated, _, _ = self._env.step(action)
        return np.asarray(obs, dtype=np.float32), bool(terminated)

    @property
    def state(self) -> npt.NDArray[np.float64]:
        return np.array(self._env.state, dtype=np.float64)

    @state.setter
    def state(self, value: npt.ArrayLike) -> None:
        self._env.state = np.array(value, dtype=np.float64)
        # Forget an earlier termination so gymnasium does not warn on the next step.
        self._env.steps_beyond_terminated = None

    def render(self) -> npt.NDArray[np.uint8]:
        """An RGB frame of the current state (needs ``gymnasium[classic-control]``)."""
        return np.asarray(self._env.render(), dtype=np.uint8)

    def close(self) -> None:
        self._wrapped.close()


class NativeEnvironment:
    """The Rust CartPole behind the same verbs."""

    def __init__(self, seed: int = 0) -> None:
        self._pole = CartPole(seed=seed)

    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]:
        return self._pole.reset(seed)

    def step(self, action: int) -> tuple[npt.NDArray[np.float32], bool]:
        return self._pole.step(action)

    @property
    def state(self) -> npt.NDArray[np.float64]:
        return self._pole.state

    @state.setter
    def state(self, value: npt.ArrayLike) -> None:
        self._pole.state = value


def make_environment(backend: Backend, env_id: str = "CartPole-v1", seed: int = 0) -> Environment:
    """An environment of ``backend``; the native one only knows CartPole."""
    if backend == "gymnasium":
        return GymnasiumEnvironment(env_id)
    if backend == "native":
        if not env_id.startswith("CartPole"):
            raise SapSomError(f"the native backend simulates CartPole only, not {env_id!r}")
        return NativeEnvironment(seed)
    raise SapSomError(f"backend must be one of {BACKENDS}, got {backend!r}")


def rollout(
    env: Environment,
    first: npt.NDArray[np.float32],
    choose: Callable[[npt.NDArray[np.float32]], int],
    max_steps: int,
) -> Episode:
    """Steps ``env`` from observation ``first`` with ``choose(obs)`` until the
    pole falls or ``max_steps`` steps have been made."""
    states = [first]
    actions: list[int] = []
    obs, terminated = first, False
    while not terminated and len(actions) < max_steps:
        action = choose(obs)
        obs, terminated = env.step(action)
        actions.append(action)
        states.append(obs)
    return Episode(np.asarray(states, dtype=np.float32), np.asarray(actions, np.int64), terminated)


def exploration_episode(
    env: Environment, choose: Callable[[npt.NDArray[np.float32]], int], *, seed: int | None = None
) -> Episode:
    """An exploration episode: ``choose(obs)`` from a reset until the pole falls."""
    first = env.reset(seed)
    episode = rollout(env, first, choose, MAX_EXPLORATION_STEPS)
    if not episode.terminated:
        raise SapSomError(f"an exploration episode lasted {MAX_EXPLORATION_STEPS} steps")
    return episode


def random_episode(
    env: Environment, rng: np.random.Generator, *, seed: int | None = None
) -> Episode:
    """Playful exploration: uniformly random pushes until the pole falls."""
    return exploration_episode(env, lambda _: int(rng.integers(2)), seed=seed)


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
) -> list[Episode]:
    """Control towards ``goal``, one episode per reset seed: compiled once
    for ``planning``, or, with ``learn=True``, learning on (each episode
    streamed into the model, each decision by the planner refreshed on the
    model as it is then).

    The gymnasium backend steps gymnasium in Python, asking the planner for
    each action; the native backend runs every episode in one Rust call.
    """
    settings = planning.as_dict()
    if backend == "native":
        if learn:
            run = model.control_cartpole_online(goal, seeds, max_steps=max_steps, **settings)
        else:
            run = model.planner(goal, **settings).control_cartpole(seeds, max_steps=max_steps)
        return [
            Episode(
                run.states[i, : steps + 1].astype(np.float32),
                run.actions[i, :steps].copy(),
                bool(run.terminated[i]),
            )
            for i, steps in enumerate(run.steps.tolist())
        ]
    env = make_environment(backend, env_id)
    episodes = []
    for seed in seeds:
        first = env.reset(int(seed))
        if learn:
            episodes.append(_learning_rollout(model, env, first, goal, settings, max_steps))
        else:
            planner = model.planner(goal, **settings)
            episodes.append(rollout(env, first, planner.act, max_steps))
    return episodes


def _learning_rollout(
    model: SapSom,
    env: Environment,
    first: npt.NDArray[np.float32],
    goal: Goal,
    settings: dict[str, Any],
    max_steps: int,
) -> Episode:
    """One control episode streamed into ``model`` as it happens (what
    ``SapSom.control_cartpole_online`` does natively)."""
    model.begin_episode(first)
    last: list[int] = []

    def choose(obs: npt.NDArray[np.float32]) -> int:
        if last:
            model.observe(last[-1], obs)
        last.append(model.act(obs, goal, **settings))
        return last[-1]

    episode = rollout(env, first, choose, max_steps)
    model.observe(last[-1], episode.states[-1])
    model.end_episode()
    return episode


def seeds_for(seed: int, purpose: str, count: int) -> list[int]:
    """``count`` reset seeds for one purpose of a run, derived from its seed so
    that experiments draw independent streams and one seed fixes them all."""
    key = [seed, *purpose.encode()]
    state = np.random.SeedSequence(key).generate_state(count, dtype=np.uint32)
    return [int(s) for s in state]
