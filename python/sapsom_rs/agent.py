"""The gymnasium-facing SapSom agent: learn by playful exploration, then act.

>>> from sapsom_rs import Goal
>>> from sapsom_rs.agent import SapSomAgent
>>> agent = SapSomAgent(seed=0, rows=8, cols=8, progress=False)
>>> agent = agent.pretrain(20).learn(50)
>>> goal = Goal([0, 0, 0, 0], [0, 0, 1, 1])
>>> obs = agent.env.reset(seed=1)
>>> agent.predict(obs, goal) in (0, 1)
True

Training collects each episode in Python (random actions, the paper's
"playful exploration", or goal babbling: control towards goals drawn at
random, see :meth:`SapSomAgent.babble`) and hands it to the Rust core in one
call. Any gymnasium environment with a ``Box`` observation space and a
``Discrete`` action space works, or a ``Box`` action space through a named
discretization:

>>> pendulum = SapSomAgent(env_id="Pendulum-v1", actions=[-2, 0, 2], scale="auto",
...                        exploration_steps=50, rows=6, cols=6, progress=False)
>>> pendulum = pendulum.pretrain(4).learn(4)
>>> pendulum.model.dim, pendulum.model.n_actions
(3, 3)

One seed fixes the whole run: the codebook initialisation, the
exploration environment's resets (seeded once, on the first episode, as
gymnasium intends) and the action draws. ``env_steps`` counts every
environment step the agent learned from.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import replace
from typing import Any, Literal

import gymnasium
import numpy as np
import numpy.typing as npt

from sapsom_rs._core import EpisodeStats, Goal, SapSom, SapSomError, exponential_schedule
from sapsom_rs.env import (
    BACKENDS,
    MAX_EXPLORATION_STEPS,
    PAPER_PLANNING,
    Backend,
    Environment,
    Episode,
    GymnasiumEnvironment,
    Observation,
    Planning,
    ReadoutName,
    Symmetry,
    control_episodes,
    exploration_episode,
    make_environment,
    random_episode,
    rollout,
)
from sapsom_rs.hold import RestHold

#: A callback receiving ``(episode index, statistics)`` after each training episode.
Callback = Callable[[int, EpisodeStats], None]

#: Draws the goal of one goal-babbling episode from the agent's generator.
GoalSampler = Callable[[np.random.Generator], Goal]

#: Observation scaling: ``"auto"`` (learned from the pretraining episodes),
#: one scale per component (in the environment's units), or None (none).
Scale = Literal["auto"] | Sequence[float] | None


def scale_weights(scale: npt.ArrayLike) -> list[float]:
    """Recognition weights ``lambda_i = 1 / s_i^2`` for component scales ``s``
    (a component of scale 0 is not recognised: weight 0)."""
    s = np.asarray(scale, dtype=np.float64)
    if s.ndim != 1 or not np.all(np.isfinite(s)) or np.any(s < 0) or not np.any(s > 0):
        raise SapSomError(f"scales must be finite, >= 0 and not all 0, got {scale!r}")
    with np.errstate(divide="ignore"):
        return [float(w) for w in np.where(s > 0, 1.0 / np.square(s), 0.0)]


def learned_scale(episodes: Sequence[Episode]) -> npt.NDArray[np.float64]:
    """Each component's standard deviation over the states of ``episodes``."""
    states = np.vstack([e.states for e in episodes]).astype(np.float64)
    spread: npt.NDArray[np.float64] = states.std(axis=0)
    return spread


def _progress(
    iterable: Iterable[int], *, total: int, label: str, show: bool | None
) -> Iterable[int]:
    """A tqdm progress bar when asked (``show=True``) or, by default, when
    stderr is a terminal and tqdm is installed."""
    if show is None:
        show = sys.stderr.isatty()
    if not show:
        return iterable
    try:
        from tqdm import tqdm
    except ImportError:
        return iterable
    bar: Iterator[int] = tqdm(iterable, total=total, desc=label, unit="ep", leave=False)
    return bar


class SapSomAgent:
    """A SapSom model with the environment it explores.

    ``backend="gymnasium"`` explores ``gymnasium.make(env_id).unwrapped``;
    ``backend="native"`` uses the Rust CartPole (the same dynamics, its own
    random streams, and control entirely in Rust). ``planning`` is the
    planner :meth:`predict` and :meth:`control` use unless told otherwise
    (default: the paper's one-step search), ``learn_during_control`` whether
    :meth:`control` keeps learning (default: no, as in the paper), and
    ``symmetry`` a reflection of the environment (for CartPole
    :data:`sapsom_rs.env.CARTPOLE_MIRROR`) under which every exploration
    episode is learned a second time, mirrored (default: none, as in the
    paper), and ``goals_in_metric`` whether a goal's precision is read in the
    map's recognition metric (``goal.in_metric(recognition_weights)``: the
    planner then weighs each component as recognition does; default: no, the
    paper's raw units). Hyperparameters are those of :class:`sapsom_rs.SapSom`.

    Beyond CartPole: ``env`` is an environment object to use instead of
    ``gymnasium.make(env_id)``; ``actions`` the discretization of a ``Box``
    action space, ``action_repeat`` the environment steps each action is
    held for and ``observation`` the model's state for an environment
    observation (:class:`sapsom_rs.env.GymnasiumEnvironment`); the map's ``dim``
    and ``n_actions`` follow from the spaces. ``scale`` scales the
    observations *inside the model*: with scales ``s_i`` (given, or ``"auto"``:
    each component's standard deviation over the pretraining episodes) the map
    recognises in the metric ``lambda_i = 1 / s_i^2`` (its recognition weights,
    stored in the model file), so the winner, the neighbourhood width and the
    density do not depend on each component's units while the codebook, the
    predictions and the goals stay in the environment's own units.
    ``exploration_steps`` caps an exploration episode (default: none, episodes
    end by termination as the paper's CartPole episodes do) and ``hold`` keeps
    a random action for a mean of that many steps (default 1: the paper's).
    Every learned episode tells the model whether the environment terminated
    it, which a model made with ``learn_termination=True`` learns
    (:attr:`sapsom_rs.SapSom.ends`).
    """

    def __init__(
        self,
        *,
        env_id: str = "CartPole-v1",
        rows: int = 16,
        cols: int = 16,
        seed: int = 0,
        backend: Backend = "gymnasium",
        progress: bool | None = None,
        planning: Planning = PAPER_PLANNING,
        learn_during_control: bool = False,
        symmetry: Symmetry | None = None,
        goals_in_metric: bool = False,
        env: gymnasium.Env[Any, Any] | None = None,
        actions: Sequence[float] | Sequence[Sequence[float]] | None = None,
        action_repeat: int = 1,
        observation: Observation | None = None,
        scale: Scale = None,
        exploration_steps: int | None = None,
        hold: float = 1.0,
        **hyperparameters: Any,
    ) -> None:
        if backend not in BACKENDS:
            raise SapSomError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if exploration_steps is not None and exploration_steps < 1:
            raise SapSomError(f"exploration_steps must be >= 1, got {exploration_steps}")
        if hold < 1.0:
            raise SapSomError(f"hold must be >= 1, got {hold}")
        if scale is not None and "recognition_weights" in hyperparameters:
            raise SapSomError("give scale or recognition_weights, not both")
        if env is not None and backend != "gymnasium":
            raise SapSomError("an environment object needs backend='gymnasium'")
        self.backend: Backend = backend
        self.planning = planning
        self.learn_during_control = learn_during_control
        self.seed = seed
        self.progress = progress
        self._gymnasium_options: dict[str, Any] = {
            "actions": actions,
            "action_repeat": action_repeat,
            "observation": observation,
        }
        if env is not None:
            self.env: Environment = GymnasiumEnvironment(env_id, env=env, **self._gymnasium_options)
        else:
            self.env = make_environment(backend, env_id, seed, **self._gymnasium_options)
        self._env_given = env is not None
        if isinstance(self.env, GymnasiumEnvironment):
            env_id = self.env.env_id
            for name, value in (("dim", self.env.dim), ("n_actions", self.env.n_actions)):
                if hyperparameters.setdefault(name, value) != value:
                    raise SapSomError(f"{env_id} has {name} {value}, not {hyperparameters[name]}")
            if self.env.action_values is not None:
                # A Box action space: the model learns what its actions are.
                hyperparameters.setdefault("action_values", self.env.action_values)
        self.env_id = env_id
        if scale is not None and not isinstance(scale, str):
            hyperparameters["recognition_weights"] = scale_weights(scale)
        elif scale not in (None, "auto"):
            raise SapSomError(f"scale must be 'auto', a sequence of scales or None, got {scale!r}")
        #: How observations are scaled: ``"auto"`` until pretraining learns it.
        self.scale = scale
        self._hyperparameters = dict(rows=rows, cols=cols, seed=seed, **hyperparameters)
        self.model = SapSom(**self._hyperparameters)
        if symmetry is not None:
            symmetry.check(self.model.dim, self.model.n_actions)
        self.symmetry = symmetry
        self.goals_in_metric = goals_in_metric
        self.exploration_steps = exploration_steps
        self.hold = hold
        self._rng = np.random.default_rng(seed)
        self._episodes = 0
        #: Environment steps learned from (exploration and control with learning).
        self.env_steps = 0
        #: The episodes of joint learning (``learn``, ``babble``) as the
        #: environment gave them (not mirrored): the experience the transitions
        #: and readouts learned from, which a baseline "on the same data" is
        #: fitted on. Empty for an agent around a loaded model.
        self.explored: list[Episode] = []

    @classmethod
    def from_model(
        cls,
        model: SapSom,
        *,
        env_id: str = "CartPole-v1",
        backend: Backend = "gymnasium",
        progress: bool | None = None,
        planning: Planning = PAPER_PLANNING,
        **environment: Any,
    ) -> SapSomAgent:
        """An agent around an existing (e.g. loaded) model; ``environment``
        takes the keywords ``env``, ``actions`` and ``action_repeat`` (the
        model's scaling is in its recognition weights)."""
        agent = cls(
            env_id=env_id,
            rows=model.rows,
            cols=model.cols,
            seed=model.seed,
            backend=backend,
            progress=progress,
            planning=planning,
            dim=model.dim,
            n_actions=model.n_actions,
            **environment,
        )
        agent.model = model
        return agent

    def _reset_seed(self) -> int | None:
        """The agent's seed for its environment's first reset, then None."""
        seed = self.seed if self._episodes == 0 else None
        self._episodes += 1
        return seed

    def planned(self, goal: Goal) -> Goal:
        """The goal the planner is given for ``goal``: its precision read in
        the recognition metric when the agent was asked to, else as it is."""
        weights = self.model.recognition_weights
        if not self.goals_in_metric or weights is None:
            return goal
        return goal.in_metric(weights)

    def _learned(self, episode: Episode) -> list[Episode]:
        """``episode`` and, with a symmetry, its mirror image: what is learned."""
        if self.symmetry is None:
            return [episode]
        return [episode, self.symmetry.mirror(episode)]

    def _explore(self) -> Episode:
        episode = random_episode(
            self.env,
            self._rng,
            seed=self._reset_seed(),
            n_actions=self.model.n_actions,
            max_steps=self.exploration_steps,
            hold=self.hold,
        )
        self._count(episode)
        return episode

    def _count(self, episode: Episode) -> None:
        """Counts the environment steps of ``episode``, which just ran on the
        agent's environment: exactly, repeats included (a gymnasium
        environment counts them since its reset; an action whose episode ended
        during its repeats counts the steps it made)."""
        if isinstance(self.env, GymnasiumEnvironment):
            self.env_steps += self.env.steps
        else:
            self.env_steps += episode.steps

    def _learn_scale(self, episodes: Sequence[Episode]) -> None:
        """With ``scale="auto"``: the model rebuilt (same seed, so the same
        initial codebook) with the recognition weights of the scales learned
        from ``episodes``."""
        if self.scale != "auto":
            return
        if self.model.episodes_pretrained or self.model.episodes_trained:
            raise SapSomError("scale='auto' is learned before any training")
        scale = learned_scale(episodes)
        self.model = SapSom(**self._hyperparameters, recognition_weights=scale_weights(scale))
        self.scale = [float(v) for v in scale]

    def pretrain(
        self,
        episodes: int = 1000,
        *,
        sigma: tuple[float, float] = (8.0, 0.1),
        eta: tuple[float, float] = (0.3, 0.01),
        callback: Callback | None = None,
    ) -> SapSomAgent:
        """Unfold the map: SOM-only learning on random episodes with a fixed
        width and rate decaying exponentially from the first to the second
        value of ``sigma`` and ``eta`` (the paper's (8, 0.1) and (0.3, 0.01))."""
        if episodes < 1:
            raise SapSomError(f"episodes must be >= 1, got {episodes}")
        sigmas = exponential_schedule(sigma[0], sigma[1], episodes)
        etas = exponential_schedule(eta[0], eta[1], episodes)
        # Learning the scale needs the episodes first (they do not depend on the model).
        collected = [self._explore() for _ in range(episodes)] if self.scale == "auto" else []
        self._learn_scale(collected)
        for k in _progress(range(episodes), total=episodes, label="pretrain", show=self.progress):
            episode = collected[k] if collected else self._explore()
            stats, *_ = [
                self.model.pretrain_episode(e.states, sigma=sigmas[k], eta=etas[k])
                for e in self._learned(episode)
            ]
            if callback is not None:
                callback(k, stats)
        return self

    def learn(
        self,
        episodes: int = 3000,
        *,
        curiosity: float = 0.0,
        callback: Callback | None = None,
    ) -> SapSomAgent:
        """Joint SOM and transition learning on exploration episodes: random
        pushes (the paper's), or, with ``curiosity`` > 0, each action with that
        probability the model's most novel one (``SapSom.curious_action``: the
        action whose outcome from the current unit the transitions know
        least, as they were when the episode began)."""
        if episodes < 1 or not 0.0 <= curiosity <= 1.0:
            raise SapSomError(
                f"episodes must be >= 1 and curiosity in [0, 1], got episodes={episodes}, "
                f"curiosity={curiosity}"
            )
        for k in _progress(range(episodes), total=episodes, label="learn", show=self.progress):
            episode = self._explore() if curiosity == 0.0 else self._explore_curious(curiosity)
            stats = self._learn_episode(episode)
            if callback is not None:
                callback(k, stats)
        return self

    def _learn_episode(self, episode: Episode) -> EpisodeStats:
        """Keeps ``episode`` among :attr:`explored` and learns it (see :meth:`_train`)."""
        self.explored.append(episode)
        return self._train(episode)

    def _train(self, episode: Episode) -> EpisodeStats:
        """Joint learning of ``episode`` (and of its mirror image under the
        symmetry, if any); the statistics of the episode itself."""
        stats, *_ = [
            self.model.train_episode(e.states, e.actions, terminated=e.terminated)
            for e in self._learned(episode)
        ]
        return stats

    def _or_random(
        self, act: Callable[[npt.NDArray[np.float32]], int], epsilon: float
    ) -> Callable[[npt.NDArray[np.float32]], int]:
        """``act``, but a uniformly random action with probability ``epsilon``."""

        def choose(obs: npt.NDArray[np.float32]) -> int:
            if self._rng.random() < epsilon:
                return int(self._rng.integers(self.model.n_actions))
            return act(obs)

        return choose

    def _explore_curious(self, curiosity: float) -> Episode:
        def choose(obs: npt.NDArray[np.float32]) -> int:
            if self._rng.random() < curiosity:
                return self.model.curious_action(obs)
            return int(self._rng.integers(self.model.n_actions))

        episode = exploration_episode(
            self.env, choose, seed=self._reset_seed(), max_steps=self.exploration_steps
        )
        self._count(episode)
        return episode

    def explore(
        self,
        episodes: int,
        *,
        support: float = 10.0,
        epsilon: float = 0.2,
        planning: Planning | None = None,
        callback: Callback | None = None,
    ) -> SapSomAgent:
        """Exploration directed by the model: ``episodes`` exploration
        episodes (of at most ``exploration_steps`` actions, as :meth:`learn`'s),
        each acting on an explorer compiled on the model as it is when the
        episode begins (``SapSom.explorer``: the options whose transitions the
        readouts have counted least, planned for on the readout chain of
        ``planning``, default the agent's, without its local controller or
        neighbours; a point chain's points as a readout chain) with
        probability ``1 - epsilon`` and at random otherwise; every episode is
        learned (map and transitions) before the next one is planned.
        ``support`` is the explorer's ``W_0``."""
        if episodes < 1 or not 0.0 <= epsilon <= 1.0:
            raise SapSomError(
                f"episodes must be >= 1 and epsilon in [0, 1], got episodes={episodes}, "
                f"epsilon={epsilon}"
            )
        # The chain alone: the explorer decides by its own table, at the winner.
        base = planning or self.planning
        chain = "readout" if base.chain == "points" else base.chain
        spec = replace(base, chain=chain, local=None, neighbours=None).spec()
        for k in _progress(range(episodes), total=episodes, label="explore", show=self.progress):
            choose = self._or_random(self.model.explorer(spec, support=support).act, epsilon)
            episode = exploration_episode(
                self.env, choose, seed=self._reset_seed(), max_steps=self.exploration_steps
            )
            self._count(episode)
            stats = self._learn_episode(episode)
            if callback is not None:
                callback(k, stats)
        return self

    def babble(
        self,
        env_steps: int,
        goals: GoalSampler,
        *,
        epsilon: float = 0.1,
        max_steps: int = 1000,
        planning: Planning | None = None,
        callback: Callback | None = None,
    ) -> SapSomAgent:
        """Goal babbling: exploration that reaches the states control visits.

        Episode after episode, until ``env_steps`` environment steps are
        spent: draw a goal with ``goals(rng)``, compile it on the model as it
        is (``planning``, default the agent's), act on it with probability
        ``1 - epsilon`` and at random otherwise, until the episode terminates
        or ``max_steps`` steps; then learn the episode (map and transitions).
        """
        if env_steps < 1 or max_steps < 1 or not 0.0 <= epsilon <= 1.0:
            raise SapSomError(
                f"env_steps and max_steps must be >= 1 and epsilon in [0, 1], got "
                f"env_steps={env_steps}, max_steps={max_steps}, epsilon={epsilon}"
            )
        max_steps = min(max_steps, MAX_EXPLORATION_STEPS)
        if (planning or self.planning).is_continuous:
            raise SapSomError("goal babbling plans with the table or model-based planners only")
        spec = (planning or self.planning).spec()
        spent, k = 0, 0
        while spent < env_steps:
            planner = self.model.planner(self.planned(goals(self._rng)), spec)
            choose = self._or_random(planner.act, epsilon)
            first = self.env.reset(self._reset_seed())
            episode = rollout(self.env, first, choose, min(max_steps, env_steps - spent))
            stats = self._learn_episode(episode)
            before = self.env_steps
            self._count(episode)
            spent += self.env_steps - before
            if callback is not None:
                callback(k, stats)
            k += 1
        return self

    def replay(self, passes: int = 1, *, callback: Callback | None = None) -> SapSomAgent:
        """Experience replay: every episode of joint learning so far
        (:attr:`explored`, each with its mirror image under a symmetry)
        learned again, in order, ``passes`` times; no environment steps. Each
        pass moves the transition columns on from where they are, so the
        uniform start of ``T_a`` (which the value planner reads as jumps to
        any unit) fades faster than by one pass at the same rate."""
        if passes < 1:
            raise SapSomError(f"passes must be >= 1, got {passes}")
        k = 0
        for _ in range(passes):
            for episode in list(self.explored):
                stats = self._train(episode)
                if callback is not None:
                    callback(k, stats)
                k += 1
        return self

    def predict(
        self, obs: npt.ArrayLike, goal: Goal, *, planning: Planning | None = None
    ) -> int | npt.NDArray[np.float64]:
        """The action to take now (the gymnasium convention): the first of the
        plan towards ``goal`` (by ``planning``, default the agent's); for a
        planning of continuous actions, the continuous action itself, and with
        ``rest_pool``, the rest hold's decision (compiled for this call: hold
        a :meth:`SapSom.continuous_planner` or a :meth:`decider` to decide
        often)."""
        planning = planning or self.planning
        if planning.rest_pool is not None:
            return self.decider(goal, planning=planning)(obs)
        if planning.is_continuous:
            planner = self.model.continuous_planner(
                self.planned(goal), **planning.continuous_settings(self.env)
            )
            return planner.act(obs)
        return self.model.act(obs, self.planned(goal), planning.spec())

    def decider(
        self, goal: Goal, *, planning: Planning | None = None
    ) -> Callable[[npt.ArrayLike], int | npt.NDArray[np.float64]]:
        """``goal`` compiled once by a table or model-based ``planning``
        (default the agent's): its decision, an action index; with
        ``rest_pool``, a :class:`sapsom_rs.hold.RestHold` whose region is
        estimated from the explored states, which answers LQR's continuous
        action inside it."""
        planning = planning or self.planning
        goal = self.planned(goal)
        planner = self.model.planner(goal, planning.spec())
        if planning.rest_pool is None:
            return planner.act
        if not self.explored:
            raise SapSomError("the rest hold's region is estimated from explored states: none yet")
        bounds = self.env.action_bounds if isinstance(self.env, GymnasiumEnvironment) else None
        if bounds is None:
            raise SapSomError(
                "the rest hold pushes continuous actions: it needs a gymnasium environment "
                "with a Box action space"
            )
        starts = np.vstack([e.states for e in self.explored])
        return RestHold(
            self.model,
            goal,
            planner,
            starts,
            planning.rest_pool,
            action_cost=planning.action_cost,
            bounds=bounds,
        ).act

    def imagine(
        self,
        obs: npt.ArrayLike,
        actions: npt.ArrayLike,
        *,
        readout: ReadoutName = "mode",
    ) -> npt.NDArray[np.float32]:
        """The predicted states after each of ``actions`` from ``obs`` (a
        virtual episode: the model simulates, nothing is executed)."""
        return self.model.predict(obs, actions, readout=readout)

    def control(
        self,
        goal: Goal,
        seeds: Sequence[int],
        *,
        planning: Planning | None = None,
        max_steps: int = 200,
        learn: bool | None = None,
    ) -> list[Episode]:
        """Control episodes towards ``goal``, one per reset seed, planned by
        ``planning`` (default the agent's). With ``learn=True`` (default the
        agent's ``learn_during_control``) learning stays on: each episode is
        learned as it happens and every decision uses the planner refreshed
        on the model as it is (the steps count in ``env_steps``)."""
        if learn is None:
            learn = self.learn_during_control
        episodes = control_episodes(
            self.model,
            self.planned(goal),
            seeds,
            backend=self.backend,
            env_id=self.env_id,
            planning=planning or self.planning,
            max_steps=max_steps,
            learn=learn,
            env=self.env if self._env_given else None,
            **self._gymnasium_options,
        )
        if learn:
            # Run on environments of their own: `action_repeat` steps per action
            # (an upper bound where an episode ended during an action's repeats).
            repeat = self.env.action_repeat if isinstance(self.env, GymnasiumEnvironment) else 1
            self.env_steps += sum(e.steps for e in episodes) * repeat
        return episodes

    def save(self, path: str | os.PathLike[str]) -> None:
        """Save the model (safetensors; the exploration state is not saved)."""
        self.model.save(path)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        *,
        env_id: str = "CartPole-v1",
        backend: Backend = "gymnasium",
        progress: bool | None = None,
        **environment: Any,
    ) -> SapSomAgent:
        """An agent around the model saved at ``path`` (``environment`` as
        for :meth:`from_model`)."""
        return cls.from_model(
            SapSom.load(path), env_id=env_id, backend=backend, progress=progress, **environment
        )
