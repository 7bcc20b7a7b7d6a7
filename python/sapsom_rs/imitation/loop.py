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
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import SapSomError, Tracker
from sapsom_rs.environment import GymnasiumEnvironment

__all__ = ["ALIGNMENTS", "Alignment", "Imitation", "imitate"]

Alignment = Literal["time", "phase"]
ALIGNMENTS: tuple[Alignment, ...] = ("time", "phase")


@dataclass
class Imitation:
    """The observations of imitation episodes, (N, T + 1, dim) with NaN after
    an episode's end, the model states they were decided from and the
    decisions' total time."""

    observations: npt.NDArray[np.float64]
    states: list[npt.NDArray[np.float32]]
    decisions: int
    decision_s: float


def imitate(
    env: GymnasiumEnvironment,
    tracker: Tracker,
    seeds: list[int],
    steps: int,
    *,
    repeat: int = 1,
    alignment: Alignment = "time",
    window: int = 10,
) -> Imitation:
    """One episode per reset seed of ``env`` (each action held once: the
    repeats are made here), ``steps`` environment steps each, decided by
    ``tracker`` every ``repeat`` steps (see the module)."""
    if alignment not in ALIGNMENTS:
        raise SapSomError(f"alignment must be one of {ALIGNMENTS}, got {alignment!r}")
    if env.action_repeat != 1:
        raise SapSomError("imitation holds each decision itself: give an environment of repeat 1")
    if repeat < 1 or window < 1 or steps < 1:
        raise SapSomError("repeat, window and steps must be >= 1")
    path = tracker.trajectory
    out = np.full((len(seeds), steps + 1, env.observation_given.size), np.nan)
    states, decisions, spent = [], 0, 0.0
    for n, seed in enumerate(seeds):
        state = env.reset(int(seed))
        out[n, 0] = env.observation_given
        visited = [state]
        phase, done, t = 0, False, 0
        while t < steps and not done:
            started = time.perf_counter()
            k = len(visited) - 1
            phase = path.locate(state, phase, window) if alignment == "phase" else k
            action = tracker.act(state, phase)
            spent += time.perf_counter() - started
            decisions += 1
            for _ in range(repeat):
                if tracker.continuous:
                    state, terminated = env.step_input(action)
                else:
                    state, terminated = env.step(action)
                t += 1
                out[n, t] = env.observation_given
                done = terminated or env.truncated
                if done or t == steps:
                    break
            visited.append(state)
        if t < steps:
            # Ended early: NaN from the step after its last observation.
            out[n, t + 1 :] = np.nan
        states.append(np.asarray(visited, dtype=np.float32))
    return Imitation(out, states, decisions, spent)
