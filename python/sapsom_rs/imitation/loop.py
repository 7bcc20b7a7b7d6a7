"""Imitation episodes: a tracker driving the environment along a demonstration.

An episode starts from a reset and lasts the demonstration's ``T``
environment steps (or until the environment ends it). Each decision is held
for the task's ``action_repeat`` environment steps, as the model learned, and
every environment step's observation is recorded, so that episodes compare
with the demonstration step by step.

Alignment says which target a decision aims at:

- ``"time"``: the ``k``-th decision tracks target ``k``, whatever the state:
  an agent that falls behind is pulled towards where the demonstration is by
  now, one ahead is held back;
- ``"phase"``: the phase ``p_k`` is the target nearest the state among
  ``p_{k-1} .. p_{k-1} + window`` (:meth:`sapsom_rs.Trajectory.locate`): it
  advances with progress along the path and waits for an agent that falls
  behind (never running backwards), so the path's shape is kept at the
  agent's own pace.

A guard (:class:`Guard`) keeps the tracker from a fall it cannot see: at
each decision the task's own planner for its goal scores the model's
actions, ``Q(u, a)`` (:meth:`sapsom_rs.Planner.action_values`), and where
the tracker's action costs more than the guard's ``margin`` above the best,
``Q(u, a_track) - min_a Q(u, a) > margin``, the planner's action is taken
instead. A tracked hold that can still be kept costs the goal's planner a
little (the tilt it holds); one that is lost costs it a swing round, far
above a margin set between the two.

Practice (:func:`practise`) runs the same episodes while the model learns
from them, so that the model comes to know the states the demonstration
visits (a shuttle's far ends, which random exploration from a reset rarely
reaches); it costs environment steps, counted as training.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Planner, SapSom, SapSomError, Tracker
from sapsom_rs.environment import GymnasiumEnvironment

__all__ = ["ALIGNMENTS", "Alignment", "Guard", "Imitation", "Lead", "imitate", "practise"]

Alignment = Literal["time", "phase"]
ALIGNMENTS: tuple[Alignment, ...] = ("time", "phase")


@dataclass(frozen=True)
class Lead:
    """The lead-in of a demonstration that is not scored (a swing-up from
    wherever the reset put the pendulum): ``policy`` (a model action, or a
    continuous action array) decides until environment step ``steps``, then
    the tracker takes over at that step's target."""

    policy: Callable[[npt.NDArray[np.float32]], Any]
    steps: int


@dataclass(frozen=True)
class Guard:
    """The task's planner for its goal, overriding a discrete tracker's
    action that costs it more than ``margin`` above its best (see the
    module)."""

    planner: Planner
    margin: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.margin) and self.margin > 0):
            raise SapSomError(f"a guard's margin must be positive and finite, got {self.margin}")

    def check(self, state: npt.NDArray[np.float32], action: int) -> int | None:
        """The planner's action where ``action`` costs more than the margin
        above it from ``state``, else None."""
        q = self.planner.action_values(state)
        best = int(np.argmin(q))
        return best if q[action] - q[best] > self.margin else None


@dataclass
class Imitation:
    """The observations of imitation episodes, (N, T + 1, dim) with NaN after
    an episode's end, the model states they were decided from, the
    decisions, their total time and how many a guard took over."""

    observations: npt.NDArray[np.float64]
    states: list[npt.NDArray[np.float32]]
    decisions: int
    decision_s: float
    overridden: int = 0


def imitate(
    env: GymnasiumEnvironment,
    tracker: Tracker,
    seeds: list[int],
    steps: int,
    *,
    repeat: int = 1,
    alignment: Alignment = "time",
    window: int = 10,
    lead: Lead | None = None,
    guard: Guard | None = None,
) -> Imitation:
    """One episode per reset seed of ``env`` (each action held once: the
    repeats are made here), ``steps`` environment steps each, decided by
    ``tracker`` every ``repeat`` steps (see the module); with ``lead``, its
    policy decides the decisions before its step instead; with ``guard``
    (a discrete tracker), the guard may take a decision over."""
    _check(env, repeat, alignment, window, steps)
    if guard is not None and tracker.continuous:
        raise SapSomError("a guard takes over discrete decisions; the tracker is continuous")
    out = np.full((len(seeds), steps + 1, env.observation_given.size), np.nan)
    states, decisions, spent, overridden = [], 0, 0.0, 0
    for n, seed in enumerate(seeds):
        episode = _episode(
            env,
            tracker,
            int(seed),
            steps,
            repeat,
            alignment,
            window,
            out[n],
            lead=lead,
            guard=guard,
        )
        states.append(episode.states)
        decisions, spent = decisions + episode.decisions, spent + episode.decision_s
        overridden += episode.overridden
    return Imitation(out, states, decisions, spent, overridden)


def practise(
    env: GymnasiumEnvironment,
    model: SapSom,
    tracker_for: Callable[[], Tracker],
    seeds: list[int],
    steps: int,
    *,
    repeat: int = 1,
    alignment: Alignment = "time",
    window: int = 10,
    lead: Lead | None = None,
) -> int:
    """Practice: one imitation episode per reset seed, each streamed into
    ``model`` as it happens (continuous actions learned by the readout on
    ``(u, v)``), the tracker compiled anew by ``tracker_for()`` on the model
    as it is before each: the demonstration directs where the model
    learns. Returns the environment steps taken."""
    _check(env, repeat, alignment, window, steps)
    taken = 0
    row = np.full((steps + 1, env.observation_given.size), np.nan)
    for seed in seeds:
        tracker = tracker_for()
        _episode(env, tracker, int(seed), steps, repeat, alignment, window, row, model, lead)
        taken += env.steps
    return taken


def _check(env: GymnasiumEnvironment, repeat: int, alignment: str, window: int, steps: int) -> None:
    if alignment not in ALIGNMENTS:
        raise SapSomError(f"alignment must be one of {ALIGNMENTS}, got {alignment!r}")
    if env.action_repeat != 1:
        raise SapSomError("imitation holds each decision itself: give an environment of repeat 1")
    if repeat < 1 or window < 1 or steps < 1:
        raise SapSomError("repeat, window and steps must be >= 1")


def _episode(
    env: GymnasiumEnvironment,
    tracker: Tracker,
    seed: int,
    steps: int,
    repeat: int,
    alignment: Alignment,
    window: int,
    out: npt.NDArray[np.float64],
    model: SapSom | None = None,
    lead: Lead | None = None,
    guard: Guard | None = None,
) -> _Episode:
    """One episode into ``out`` (T + 1 rows, NaN after an early end), learned
    by ``model`` where given."""
    path = tracker.trajectory
    state = env.reset(seed)
    out[:] = np.nan
    out[0] = env.observation_given
    if model is not None:
        model.begin_episode(state)
    visited = [state]
    floor = lead.steps // repeat if lead is not None else 0
    phase, done, t, spent, overridden = 0, False, 0, 0.0, 0
    terminated = False
    while t < steps and not done:
        started = time.perf_counter()
        k = len(visited) - 1
        if lead is not None and t < lead.steps:
            action = lead.policy(state)
        else:
            if alignment == "phase":
                phase = path.locate(state, max(phase, floor), window)
            else:
                phase = k
            action = tracker.act(state, phase)
            taken = guard.check(state, action) if guard is not None else None
            if taken is not None:
                action, overridden = taken, overridden + 1
        spent += time.perf_counter() - started
        continuous = isinstance(action, np.ndarray)
        for _ in range(repeat):
            if continuous:
                state, terminated = env.step_input(action)
            else:
                state, terminated = env.step(action)
            t += 1
            out[t] = env.observation_given
            done = terminated or env.truncated
            if done or t == steps:
                break
        if model is not None:
            if continuous:
                model.observe(env.nearest_action(action), state, action_input=action)
            else:
                model.observe(action, state)
        visited.append(state)
    if model is not None:
        model.end_episode(terminated=terminated)
    return _Episode(np.asarray(visited, dtype=np.float32), len(visited) - 1, spent, overridden)


@dataclass
class _Episode:
    """One episode's model states, its decisions, their time and the
    decisions a guard took over."""

    states: npt.NDArray[np.float32]
    decisions: int
    decision_s: float
    overridden: int
