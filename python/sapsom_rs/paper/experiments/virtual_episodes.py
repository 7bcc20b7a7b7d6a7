"""Virtual episodes (paper Fig 3): the model plays an episode in imagination.

From a real start state and an action sequence, the model predicts the
state sequence by mode (each one-step prediction applied to the previous
predicted state, no intermediate sync), compared with the real episode under
the same actions: 8 left and 8 right pushes from one start (Fig 3a-c), five
random sequences from random starts (3d), and a 39-step oscillation: 3 left
pushes, then alternately 6 right and 6 left (3e). Fig 3a renders real and
predicted states side by side when ``gymnasium[classic-control]`` is there.
"""

from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import (
    Environment,
    GymnasiumEnvironment,
    ReadoutName,
    make_environment,
    replay,
    seeds_for,
)
from sapsom_rs.paper.experiments.common import Trace

LEFT, RIGHT = 0, 1


def oscillation(lead: int = 3, block: int = 6, blocks: int = 6) -> list[int]:
    """``lead`` left pushes, then ``blocks`` alternating blocks of ``block``
    right / left pushes (the paper's 3 + 6 x 6 = 39 steps)."""
    actions = [LEFT] * lead
    for b in range(blocks):
        actions += [RIGHT if b % 2 == 0 else LEFT] * block
    return actions


@dataclass(frozen=True)
class VirtualEpisodesConfig:
    pushes: int = 8
    random_sequences: int = 5
    random_length: int = 15
    render: bool = True


@dataclass(frozen=True)
class VirtualEpisodesResult:
    left: Trace
    right: Trace
    random: list[Trace]
    oscillation: Trace
    #: Rendered frames of the left-push trace, real and predicted (not saved
    #: to JSON); None where rendering is not installed.
    frames: dict[str, npt.NDArray[np.uint8]] | None = field(default=None, compare=False)
    render_skipped: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "left": self.left.to_dict(),
            "right": self.right.to_dict(),
            "random": [t.to_dict() for t in self.random],
            "oscillation": self.oscillation.to_dict(),
            "render_skipped": self.render_skipped,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VirtualEpisodesResult:
        return cls(
            Trace.from_dict(d["left"]),
            Trace.from_dict(d["right"]),
            [Trace.from_dict(t) for t in d["random"]],
            Trace.from_dict(d["oscillation"]),
            None,
            d.get("render_skipped"),
        )


def trace(
    agent: SapSomAgent,
    env: Environment,
    start: npt.ArrayLike,
    actions: list[int],
    readout: ReadoutName = "mode",
) -> Trace:
    """The real and the imagined episode (by ``readout``) from ``start``
    under ``actions``."""
    real = replay(env, start, actions)
    u0 = real.states[0]
    imagined = agent.imagine(u0, actions, readout=readout)
    predicted = np.vstack([u0[None, :], imagined]).astype(np.float64)
    return Trace(np.asarray(actions, dtype=np.int64), real.states.astype(np.float64), predicted)


def _start(env: Environment, seed: int) -> npt.NDArray[np.float64]:
    env.reset(seed)
    return env.state


def render_frames(env_id: str, tr: Trace) -> dict[str, npt.NDArray[np.uint8]]:
    """RGB frames of the real and of the predicted states of ``tr`` (the
    predicted ones by setting the environment's state, as the paper did)."""
    # pygame renders off-screen; without these it looks for a display and sound.
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    env = GymnasiumEnvironment(env_id, render=True)
    try:
        env.reset(0)
        frames = {}
        for name, states in (("real", tr.real), ("predicted", tr.predicted)):
            shots = []
            for s in states:
                env.state = s
                shots.append(env.render())
            frames[name] = np.stack(shots)
        return frames
    finally:
        env.close()


def run(
    agent: SapSomAgent,
    config: VirtualEpisodesConfig,
    *,
    seed: int,
    readout: ReadoutName = "mode",
) -> VirtualEpisodesResult:
    """The paper's virtual episodes, imagined by ``readout`` (the paper's
    mode by default)."""
    env = make_environment(agent.backend, agent.env_id, seed)
    rng = np.random.default_rng(seeds_for(seed, "virtual-episodes-actions", 1)[0])
    starts = seeds_for(seed, "virtual-episodes", config.random_sequences + 2)
    start = _start(env, starts[0])
    left = trace(agent, env, start, [LEFT] * config.pushes, readout)
    right = trace(agent, env, start, [RIGHT] * config.pushes, readout)
    random = [
        trace(
            agent,
            env,
            _start(env, s),
            rng.integers(2, size=config.random_length).tolist(),
            readout,
        )
        for s in starts[1:-1]
    ]
    osc = trace(agent, env, _start(env, starts[-1]), oscillation(), readout)
    frames, skipped = None, None
    if not config.render:
        skipped = "rendering switched off"
    elif importlib.util.find_spec("pygame") is None:
        skipped = "rendering needs gymnasium[classic-control] (pygame), not installed"
    else:
        frames = render_frames(agent.env_id, left)
    return VirtualEpisodesResult(left, right, random, osc, frames, skipped)
