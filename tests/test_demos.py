"""The demonstrations shipped in examples/demos/: each file loads with the documented keys,
shapes and dtypes, and replaying its actions from its reset seed on its environment
reproduces its observations, without the episode ending before the last step."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest

DEMOS = Path(__file__).resolve().parent.parent / "examples" / "demos"
FILES = sorted(DEMOS.glob("*.npz"))
EXPECTED = {
    "cartpole_shuttle",
    "cartpole_sway",
    "pendulum_swing_hold",
    "reacher_circle",
    "inverted_pendulum_steps",
}
# Tasks whose observation is the whole MuJoCo state (qpos, qvel): replay restarts there.
ANCHOR = {"InvertedPendulum-v5": 50}
KEYS = {
    "observations",
    "actions",
    "env_id",
    "reset_seed",
    "score_from",
    "max_episode_steps",
    "description",
}


def load(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


def test_every_demonstration_is_shipped() -> None:
    assert {path.stem for path in FILES} == EXPECTED
    for path in FILES:
        assert path.stat().st_size < 100_000, path


@pytest.mark.parametrize("path", FILES, ids=lambda path: path.stem)
def test_demonstration_replays(path: Path) -> None:
    demo = load(path)
    assert set(demo) == KEYS
    env_id = str(demo["env_id"])
    assert demo["env_id"].shape == ()
    assert demo["description"].shape == ()
    assert str(demo["description"]).startswith(env_id)
    if "v5" in env_id:
        pytest.importorskip("mujoco")
    env = gymnasium.make(env_id, max_episode_steps=int(demo["max_episode_steps"]))

    observations, actions = demo["observations"], demo["actions"]
    steps = len(actions)
    assert observations.dtype == np.float64
    assert observations.shape == (steps + 1, *env.observation_space.shape)
    assert np.isfinite(observations).all()
    if isinstance(env.action_space, gymnasium.spaces.Discrete):
        assert actions.dtype == np.int64
        assert actions.shape == (steps,)
    else:
        assert actions.dtype == np.float64
        assert actions.shape == (steps, *env.action_space.shape)
        assert np.isfinite(actions).all()
        assert (actions >= env.action_space.low).all()
        assert (actions <= env.action_space.high).all()
    for key in ("reset_seed", "score_from", "max_episode_steps"):
        assert demo[key].shape == (), key
        assert np.issubdtype(demo[key].dtype, np.integer), key
    assert 0 <= int(demo["score_from"]) < steps
    assert int(demo["max_episode_steps"]) >= steps

    # Classic control integrates in float64 and rounds to float32 observations; MuJoCo
    # is deterministic on one machine but may differ in the last digits across builds.
    atol = 1e-5 if "v5" in env_id else 1e-7
    # A balanced pole amplifies such a last-digit difference about 100x a second when its
    # actions are replayed open-loop (MuJoCo 2.3.7's InvertedPendulum leaves this one by
    # 1e-5 after about 160 steps), so where the observation is the whole simulator state the
    # replay restarts from the recorded state every ANCHOR steps: each stretch is still
    # a replay of the recorded actions.
    anchor = ANCHOR.get(env_id)
    obs, _ = env.reset(seed=int(demo["reset_seed"]))
    np.testing.assert_allclose(obs, observations[0], rtol=0, atol=atol)
    discrete = isinstance(env.action_space, gymnasium.spaces.Discrete)
    for t, action in enumerate(actions):  # as recorded: an int, or a float64 array
        if anchor and t and t % anchor == 0:
            nq = env.unwrapped.model.nq
            env.unwrapped.set_state(observations[t, :nq], observations[t, nq:])
        obs, _, terminated, truncated, _ = env.step(int(action) if discrete else action)
        np.testing.assert_allclose(obs, observations[t + 1], rtol=0, atol=atol, err_msg=f"{t}")
        assert not terminated, f"terminated at step {t + 1} of {steps}"
        assert not truncated or t + 1 == steps, f"truncated at step {t + 1} of {steps}"
    env.close()
