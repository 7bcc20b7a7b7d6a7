"""The environment adapter: a gymnasium environment, or the native CartPole,
behind the few verbs the loops use (:class:`Environment`).

- ``"gymnasium"`` drives ``gymnasium.make(env_id)`` (or an environment given),
  for any environment with a flat ``Box`` observation space (or an observation
  map) and a ``Discrete`` action space, or a ``Box`` action space through a
  named discretization (:class:`GymnasiumEnvironment`);
- ``"native"`` drives the Rust :class:`sapsom_rs.CartPole`, gymnasium's
  CartPole ported bit for bit (``tests/test_cartpole_parity.py``), with its own
  random reset streams.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Any, Literal, Protocol

import gymnasium
import numpy as np
import numpy.typing as npt

from sapsom_rs._core import CartPole, SapSomError

Backend = Literal["gymnasium", "native"]
BACKENDS: tuple[Backend, ...] = ("gymnasium", "native")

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
