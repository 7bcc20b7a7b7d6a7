"""Episode loops: backends, seeding and episode records.

Two backends give CartPole's dynamics (the native one is gymnasium's CartPole
ported bit for bit, see ``tests/test_cartpole_parity.py``):

- ``"gymnasium"`` drives ``gymnasium.make(env_id)``, for any environment with
  a ``Box`` observation space and a ``Discrete`` action space, or a ``Box``
  action space through a named discretization (:class:`GymnasiumEnvironment`);
- ``"native"`` drives the Rust :class:`sapsom_rs.CartPole` (its own random
  reset streams; greedy control runs entirely in Rust, parallel across cores).

Exploration episodes run without gymnasium's time limit and end by
termination (as the paper trained on CartPole) or at a step cap; evaluation
episodes are capped (200 steps, the paper's ``CartPole-v0`` setting).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal, Protocol

import gymnasium
import numpy as np
import numpy.typing as npt

from sapsom_rs._core import CartPole, Goal, PlannerSpec, SapSom, SapSomError

Backend = Literal["gymnasium", "native"]
BACKENDS: tuple[Backend, ...] = ("gymnasium", "native")

#: Guard against an exploration episode that never terminates (a random
#: CartPole episode lasts about 22 steps).
MAX_EXPLORATION_STEPS = 100_000

#: The packages that register a namespace of gymnasium environments when
#: imported, by namespace (gymnasium does not import them itself):
#: ``dm_control/...`` is shimmy's (the ``tasks`` extra).
REGISTERING_PACKAGES = {"dm_control": "shimmy"}


def register_namespace(env_id: str) -> None:
    """Imports the package that registers ``env_id``'s namespace with
    gymnasium (:data:`REGISTERING_PACKAGES`), unless gymnasium knows the id;
    nothing for the other ids."""
    package = REGISTERING_PACKAGES.get(env_id.partition("/")[0]) if "/" in env_id else None
    if package is None or env_id in gymnasium.registry:
        return
    try:
        importlib.import_module(package)
    except ImportError as err:
        raise SapSomError(
            f"{env_id} is registered by the {package} package, which failed to import "
            f"({err}): pip install 'sapsom_rs[tasks]'"
        ) from err


#: The wrappers ``gymnasium.make`` puts on the outside of every environment,
#: which :class:`GymnasiumEnvironment` drives without: the time limit (the
#: loops cap episodes themselves) and the order and API checks (a loop may set
#: a state and step from it without a reset).
MAKE_WRAPPERS: tuple[type[gymnasium.Wrapper[Any, Any, Any, Any]], ...] = (
    gymnasium.wrappers.TimeLimit,
    gymnasium.wrappers.OrderEnforcing,
    gymnasium.wrappers.PassiveEnvChecker,
)


#: Maps an environment's observation, and the state it mapped the previous
#: one to (None at a reset), to the model's state: a feature map, which may
#: carry what the observation forgets (an angle unwrapped across steps). The
#: observation of a flat ``Box`` space comes as a float32 array, any other as
#: the environment gives it (a dict of arrays for a ``Dict`` space).
Observation = Callable[[Any, npt.NDArray[np.float32] | None], npt.ArrayLike]

PlannerName = Literal["search", "path", "value", "lqr", "mpc", "ilqr"]
#: Every readout :meth:`sapsom_rs.SapSom.predict` knows.
ReadoutName = Literal[
    "mode",
    "expectation",
    "displacement",
    "local_linear",
    "displacement_density",
    "local_linear_density",
]
#: The readouts a planner plans on: the mode walk's tables, or a continuous
#: readout (rollouts for the search and path planners, the local linear model
#: for LQR and MPC).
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
    #: ``rho`` of LQR's action cost ``R = rho I`` (``"lqr"`` and ``"mpc"`` only).
    action_cost: float | None = None
    #: Sequences per round of the model-predictive search (``"mpc"`` only).
    samples: int | None = None
    #: What the state at the model-predictive horizon costs: ``"lqr"`` (the
    #: default) or ``"value"`` (the value planner's; ``"mpc"`` only).
    terminal: Literal["lqr", "value"] | None = None
    #: ``"mode"`` plans on the mode walk's tables (the paper's); a continuous
    #: readout makes the search or path planner search rollouts of it, and is
    #: what LQR and MPC linearise. None: ``"mode"`` for the table planners,
    #: ``"local_linear"`` for LQR and MPC.
    readout: PlanReadoutName | None = None
    #: Plan continuous actions (a model with action values): ``"lqr"`` as
    #: :class:`sapsom_rs.ContinuousPlanner`'s LQR, clipped to a ``Box``
    #: environment's action space (else to the actions' box); ``"ilqr"``
    #: always plans them. A ``Box`` action space then receives the action
    #: itself, a discrete one the action whose value is nearest.
    continuous: bool = False
    #: Most iterations of ``"ilqr"`` (default 10).
    iterations: int | None = None
    #: The value planner's chain: ``"counted"`` (the paper's ``T_a``, the
    #: default) or ``"readout"`` (synthesised from the continuous readout;
    #: :class:`sapsom_rs.PlannerSpec`).
    chain: Literal["counted", "readout"] | None = None
    #: A readout chain's least and longest hold, its blend with the counted
    #: chain and the seed of its draws (:class:`sapsom_rs.PlannerSpec`).
    hold: int | None = None
    max_hold: int | None = None
    blend: float | None = None
    seed: int | None = None
    #: ``"lqr"``: the value planner holds the goal with LQR where the model
    #: says LQR holds it.
    local: Literal["lqr"] | None = None

    def __post_init__(self) -> None:
        # Checked once, by the core (a continuous planning is checked when
        # its planner is compiled).
        if not self.is_continuous:
            self.spec()

    @property
    def is_continuous(self) -> bool:
        """Whether this plans continuous actions (``"ilqr"``, or ``continuous``)."""
        return self.continuous or self.planner == "ilqr"

    def as_dict(self) -> dict[str, Any]:
        """The keywords of :meth:`sapsom_rs.SapSom.planner` (table and
        model-based planners): those given, the others left to their
        defaults."""
        if self.is_continuous:
            raise SapSomError(
                f"planner={self.planner!r} plans continuous actions: use continuous_settings()"
            )
        settings = {k: v for k, v in asdict(self).items() if v is not None}
        del settings["continuous"]
        return settings

    def spec(self) -> PlannerSpec:
        """The :class:`sapsom_rs.PlannerSpec` of a table or model-based
        planning, checked by the core."""
        return PlannerSpec(**self.as_dict())

    def continuous_settings(self, env: Environment | None = None) -> dict[str, Any]:
        """The keywords of :meth:`sapsom_rs.SapSom.continuous_planner`; with
        ``env``, a gymnasium environment of a ``Box`` action space, actions
        are clamped to that space (else to the box the action values span)."""
        if self.planner not in ("lqr", "ilqr") or self.samples or self.terminal:
            raise SapSomError(
                f"continuous actions are planned by 'lqr' or 'ilqr' (no samples or terminal), "
                f"got planner={self.planner!r}"
            )
        settings: dict[str, Any] = {
            "planner": self.planner,
            "horizon": self.horizon,
            "iterations": self.iterations,
            "discount": self.discount,
            "action_cost": self.action_cost,
        }
        if self.readout is not None:
            settings["readout"] = self.readout
        if isinstance(env, GymnasiumEnvironment) and env.action_bounds is not None:
            settings["bounds"] = env.action_bounds
        return settings


#: The paper's planning, the default of agents and control loops.
PAPER_PLANNING = Planning()


@dataclass(frozen=True)
class Episode:
    """One episode: ``states`` (T + 1, D) float32 observations, ``actions`` (T,)
    (indices of the model's actions), and, where the loop recorded them, the
    environment's ``rewards`` (T,) (summed over an action's repeats; used to
    score, never to learn) and the continuous ``inputs`` (T, M) taken (then
    ``actions`` holds the discrete action nearest each)."""

    states: npt.NDArray[np.float32]
    actions: npt.NDArray[np.int64]
    terminated: bool
    rewards: npt.NDArray[np.float64] | None = None
    inputs: npt.NDArray[np.float64] | None = None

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
        return Episode(episode.states * signs, actions, episode.terminated, episode.rewards)


#: CartPole's mirror symmetry: every state component changes sign, left and
#: right pushes swap (the dynamics and both termination borders are symmetric).
CARTPOLE_MIRROR = Symmetry((-1.0, -1.0, -1.0, -1.0), (1, 0))


class Environment(Protocol):
    """The few verbs the experiments need from an environment."""

    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]: ...

    def step(self, action: int) -> tuple[npt.NDArray[np.float32], bool]:
        """Returns the observation and whether the episode terminated (for
        CartPole: the pole fell)."""
        ...

    @property
    def state(self) -> npt.NDArray[np.float64]: ...

    @state.setter
    def state(self, value: npt.ArrayLike) -> None: ...


class GymnasiumEnvironment:
    """A gymnasium environment behind the verbs the loops use.

    ``env_id`` is made with ``gymnasium.make`` (or ``env``, an environment
    object, is used with the wrappers it has, such as ``FlattenObservation``).
    Its observation space must be a flat ``Box`` unless ``observation`` maps
    its observations; its action space ``Discrete`` (the model's actions are
    its actions) or a ``Box``, whose model actions are the entries of
    ``actions`` (the discretization, one value or one vector each: for
    example Pendulum's torques ``[-2, 0, 2]``). ``action_repeat`` k holds
    each action for k environment steps (the model sees every k-th
    observation; k = 1 is the paper's).

    The loops drive the environment without the wrappers ``gymnasium.make``
    puts on the outside of every environment (:data:`MAKE_WRAPPERS`: the
    time limit and the order and API checks), so that episodes end by
    termination only and the loops cap them (one environment serves
    exploration and evaluation alike); every other wrapper stays, and so
    does a time limit under one (its truncation ends episodes). With
    ``max_steps`` a ``TimeLimit`` of that many environment steps is put back
    on the outside, whose truncation ends an evaluation episode as
    gymnasium's own loop does. ``observation`` maps each observation the
    environment gives, with the state it mapped the previous one to (None
    at a reset), to the state the model sees (a feature map: for example
    Reacher's joint angles, unwrapped, or the state of a ``Dict``
    observation); the environment's own, flattened (``gymnasium.spaces.flatten``),
    is kept in :attr:`observation_given`. Default: the observation as it is.
    """

    def __init__(
        self,
        env_id: str = "CartPole-v1",
        *,
        env: gymnasium.Env[Any, Any] | None = None,
        actions: Sequence[float] | Sequence[Sequence[float]] | None = None,
        action_repeat: int = 1,
        max_steps: int | None = None,
        render: bool = False,
        observation: Observation | None = None,
    ) -> None:
        if action_repeat < 1:
            raise SapSomError(f"action_repeat must be >= 1, got {action_repeat}")
        if env is None:
            register_namespace(env_id)
            kwargs: dict[str, Any] = {"render_mode": "rgb_array"} if render else {}
            env = gymnasium.make(env_id, **kwargs)
        self.env_id = env_id if env.spec is None else env.spec.id
        self._wrapped = env
        # CartPoleEnv's state and steps_beyond_terminated are not on gymnasium's Env type.
        self._env: Any = env.unwrapped
        driven = env
        while isinstance(driven, MAKE_WRAPPERS):
            driven = driven.env
        if max_steps is not None:
            driven = gymnasium.wrappers.TimeLimit(driven, max_steps)
        self._driven: Any = driven
        space = env.observation_space
        self._space = space
        self._flat = _is_flat_box(space)
        if not self._flat and observation is None:
            raise SapSomError(
                f"SapSom needs a flat Box observation space, {self.env_id} has {space}: wrap "
                "the environment in gymnasium.wrappers.FlattenObservation, or give an "
                "observation map (observation=...) that makes the model's state of its "
                "observations"
            )
        self._observation = observation
        self._state: npt.NDArray[np.float32] | None = None
        #: The environment's own observation at the last reset or step,
        #: flattened (before ``observation`` maps it to the model's state).
        self.observation_given = np.zeros(gymnasium.spaces.flatdim(space), dtype=np.float32)
        self.dim = self.observation_given.size
        if observation is not None:
            sample = space.sample()
            self.dim = _mapped_dim(
                observation, np.asarray(sample, dtype=np.float32) if self._flat else sample
            )
        self._actions = discretization(env.action_space, actions)
        self.n_actions = len(self._actions)
        #: The continuous action of each model action, (n_actions, M), for a
        #: ``Box`` action space (None for a ``Discrete`` one).
        self.action_values: npt.NDArray[np.float64] | None = None
        #: ``(low, high)`` of a ``Box`` action space, flat (None for a ``Discrete`` one).
        self.action_bounds: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None = None
        if isinstance(env.action_space, gymnasium.spaces.Box):
            self.action_values = np.array([np.ravel(a) for a in self._actions], dtype=np.float64)
            self._box: gymnasium.spaces.Box = env.action_space
            self.action_bounds = (
                np.ravel(self._box.low).astype(np.float64),
                np.ravel(self._box.high).astype(np.float64),
            )
        self.action_repeat = action_repeat
        #: The environment's reward of the last :meth:`step` (summed over its repeats).
        self.reward = 0.0
        #: Whether the last :meth:`step` was truncated by the time limit.
        self.truncated = False
        #: Environment steps since the last reset (repeats counted).
        self.steps = 0

    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]:
        obs, _ = self._driven.reset(seed=seed)
        self.reward, self.truncated, self.steps = 0.0, False, 0
        self._state = None
        return self._observe(obs)

    def _observe(self, obs: Any) -> npt.NDArray[np.float32]:
        """The model's state for the environment's observation ``obs``."""
        if self._flat:
            self.observation_given = np.asarray(obs, dtype=np.float32)
        else:
            flat = gymnasium.spaces.flatten(self._space, obs)
            self.observation_given = np.asarray(flat, dtype=np.float32)
        if self._observation is None:
            return self.observation_given
        given = self.observation_given if self._flat else obs
        state = np.asarray(self._observation(given, self._state), np.float32)
        self._state = state
        return state

    def step(self, action: int) -> tuple[npt.NDArray[np.float32], bool]:
        """Model action ``action`` held for ``action_repeat`` environment
        steps, or until the episode terminates or is truncated."""
        return self._hold(self._actions[action])

    def step_input(self, value: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], bool]:
        """The continuous action ``value`` (M numbers, clipped to the ``Box``
        action space), held as :meth:`step` holds a model action."""
        if self.action_values is None:
            raise SapSomError(f"{self.env_id} has a Discrete action space: it takes no inputs")
        box = self._box
        flat = np.asarray(value, dtype=np.float64).reshape(-1)
        if flat.size != self.action_values.shape[1] or not np.all(np.isfinite(flat)):
            raise SapSomError(
                f"an input needs {self.action_values.shape[1]} finite numbers, got {value!r}"
            )
        env_action = np.clip(flat.reshape(box.shape), box.low, box.high).astype(box.dtype)
        return self._hold(env_action)

    def nearest_action(self, value: npt.ArrayLike) -> int:
        """The model action whose value is nearest (Euclidean) ``value``."""
        if self.action_values is None:
            raise SapSomError(f"{self.env_id} has a Discrete action space: it takes no inputs")
        flat = np.asarray(value, dtype=np.float64).reshape(1, -1)
        return int(np.argmin(((self.action_values - flat) ** 2).sum(axis=1)))

    def _hold(self, env_action: Any) -> tuple[npt.NDArray[np.float32], bool]:
        self.reward, terminated = 0.0, False
        for _ in range(self.action_repeat):
            obs, reward, terminated, truncated, _ = self._driven.step(env_action)
            self.reward += float(reward)
            self.truncated = bool(truncated)
            self.steps += 1
            if terminated or truncated:
                break
        return self._observe(obs), bool(terminated)

    @property
    def state(self) -> npt.NDArray[np.float64]:
        return np.array(self._env.state, dtype=np.float64)

    @state.setter
    def state(self, value: npt.ArrayLike) -> None:
        self._env.state = np.array(value, dtype=np.float64)
        # Forget an earlier termination so gymnasium does not warn on the next step.
        self._env.steps_beyond_terminated = None

    def render(self) -> npt.NDArray[np.uint8]:
        """An RGB frame of the current state (needs ``gymnasium[classic-control]``
        and ``render=True``)."""
        return np.asarray(self._env.render(), dtype=np.uint8)

    def close(self) -> None:
        self._wrapped.close()


def _is_flat_box(space: gymnasium.Space[Any]) -> bool:
    """Whether ``space`` is a flat ``Box`` (observations a map recognises as they are)."""
    return isinstance(space, gymnasium.spaces.Box) and len(space.shape) == 1


def _mapped_dim(observation: Observation, sample: Any) -> int:
    """D of the states ``observation`` maps observations to (one flat,
    non-empty array per observation, checked on ``sample``, one
    observation as the map receives it)."""
    state = np.asarray(observation(sample, None))
    if state.ndim != 1 or state.size == 0:
        raise SapSomError(
            f"an observation map must give a flat, non-empty state, got shape {state.shape}"
        )
    return int(state.size)


def discretization(
    space: gymnasium.Space[Any], actions: Sequence[float] | Sequence[Sequence[float]] | None
) -> list[Any]:
    """The environment action of each model action: ``0 .. n - 1`` for a
    ``Discrete`` space (``actions`` must then be None), the entries of
    ``actions`` (each inside the space's bounds) for a ``Box`` space."""
    if isinstance(space, gymnasium.spaces.Discrete):
        if actions is not None:
            raise SapSomError("a Discrete action space takes no discretization (actions=None)")
        return [int(space.start) + a for a in range(int(space.n))]
    if not isinstance(space, gymnasium.spaces.Box):
        raise SapSomError(f"SapSom needs a Discrete or Box action space, got {space}")
    if actions is None or len(actions) < 2:
        raise SapSomError(
            f"a Box action space {space} needs a discretization of at least 2 actions, "
            "for example actions=[-2, 0, 2]"
        )
    out = []
    for value in actions:
        a = np.broadcast_to(np.asarray(value, dtype=space.dtype), space.shape).copy()
        if not space.contains(a):
            raise SapSomError(f"action {value!r} is outside the action space {space}")
        out.append(a)
    return out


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


def make_environment(
    backend: Backend, env_id: str = "CartPole-v1", seed: int = 0, **gymnasium_options: Any
) -> Environment:
    """An environment of ``backend``; the native one only knows CartPole
    (``gymnasium_options`` go to :class:`GymnasiumEnvironment`)."""
    if backend == "gymnasium":
        return GymnasiumEnvironment(env_id, **gymnasium_options)
    if backend == "native":
        if not env_id.startswith("CartPole") or any(
            v not in (None, 1) for v in gymnasium_options.values()
        ):
            raise SapSomError(
                f"the native backend simulates CartPole only (no discretization or action "
                f"repeat), not {env_id!r} with {gymnasium_options}"
            )
        return NativeEnvironment(seed)
    raise SapSomError(f"backend must be one of {BACKENDS}, got {backend!r}")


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
    nearest model action."""
    scored = env if isinstance(env, GymnasiumEnvironment) else None
    states = [first]
    actions: list[int] = []
    rewards: list[float] = []
    inputs: list[npt.NDArray[np.float64]] = []
    obs, terminated, truncated = first, False, False
    while not (terminated or truncated) and len(actions) < max_steps:
        action = choose(obs)
        if isinstance(action, np.ndarray):
            if scored is None:
                raise SapSomError(
                    "continuous actions need a gymnasium environment with a Box space"
                )
            obs, terminated = scored.step_input(action)
            inputs.append(action)
            action = scored.nearest_action(action)
        else:
            obs, terminated = env.step(action)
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
        np.asarray(inputs, np.float64) if inputs else None,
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
