"""A value planner's decision interpolated over the nearest units
(``neighbours=k``): against a float64 numpy computation of the same rule, the
winner's action for k = 1 and on a codebook vector, LQR inside a hybrid's
region, its ``interpolated`` policy artifact, and the errors."""

from __future__ import annotations

import pickle
import struct
from pathlib import Path

import numpy as np
import pytest
from sapsom_rs import Goal, PlannerSpec, Policy, PolicyFileError, SapSom, SapSomError
from test_embedded import with_checksum
from test_model_control import train
from test_readout_chain import UPRIGHT, unstable_model


@pytest.fixture(scope="module")
def cartpole() -> SapSom:
    return train(SapSom(rows=6, cols=6, seed=4, learn_termination=True), 40, seed=2)


def interpolated(model: SapSom, q: np.ndarray, k: int, u: np.ndarray) -> int:
    """The rule in float64: inverse squared distances (recognition metric)
    over the k nearest units, ties to the lower unit and the lower action."""
    w = model.codebook.reshape(model.n_units, -1).astype(np.float64)
    lam = model.recognition_weights
    lam = np.ones(w.shape[1]) if lam is None else np.asarray(lam, np.float64)
    d = ((w - u.astype(np.float64)) ** 2 * lam).sum(axis=1)
    nearest = np.lexsort((np.arange(len(d)), d))[:k]
    weights = 1.0 / d[nearest]
    return int(np.argmin(q[:, nearest] @ (weights / weights.sum())))


def states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, [0.3, 0.3, 0.08, 0.4], size=(n, 4)).astype(np.float32)


@pytest.mark.parametrize(
    ("k", "options"),
    [(4, {}), (12, {}), (36, {}), (5, {"chain": "readout", "samples": 8})],
)
def test_a_decision_interpolates_the_nearest_units_action_values(
    cartpole: SapSom, k: int, options: dict[str, object]
) -> None:
    planner = cartpole.planner(UPRIGHT, "value", discount=0.95, neighbours=k, **options)
    q = planner.q_values
    us = states(200)
    expected = [interpolated(cartpole, q, k, u) for u in us]
    np.testing.assert_array_equal(planner.act_batch(us), expected)
    assert planner.act(us[0]) == expected[0]
    # Interpolating differs from the winner's action somewhere on these states.
    assert (np.array(expected) != planner.policy[cartpole.winners(us)]).any()


def test_one_neighbour_is_the_winners_action_and_a_codebook_vector_its_own_unit(
    cartpole: SapSom,
) -> None:
    one = cartpole.planner(UPRIGHT, "value", discount=0.95, neighbours=1)
    us = states(100, seed=1)
    np.testing.assert_array_equal(one.act_batch(us), one.policy[cartpole.winners(us)])
    many = cartpole.planner(UPRIGHT, "value", discount=0.95, neighbours=8)
    codebook = cartpole.codebook.reshape(cartpole.n_units, -1)
    own = np.argmin(many.q_values, axis=0)
    assert list(many.act_batch(codebook)) == list(own)


def test_inside_the_local_lqr_region_lqr_decides() -> None:
    model = unstable_model()
    goal = Goal([0.0], [1.0], imprint=False)
    spec = {"chain": "readout", "local": "lqr", "discount": 0.99}
    plain = model.planner(goal, "value", **spec)
    smooth = model.planner(goal, "value", neighbours=6, **spec)
    assert smooth.region == plain.region
    p, level = plain.cost_to_go["p"], plain.region
    xs = np.linspace(-0.9, 0.9, 181)
    inside = xs[(p[0, 0] * xs**2 + 2 * p[0, 1] * xs + p[1, 1]) <= level]
    assert len(inside) > 10
    grid = inside[:, None].astype(np.float32)
    np.testing.assert_array_equal(smooth.act_batch(grid), plain.act_batch(grid))


def test_neighbours_travel_in_the_spec_and_are_checked(cartpole: SapSom, tmp_path: Path) -> None:
    spec = PlannerSpec("value", neighbours=16)
    assert spec.neighbours == 16
    assert PlannerSpec("value").neighbours == 1
    assert PlannerSpec("search").neighbours is None
    assert pickle.loads(pickle.dumps(spec)) == spec
    assert PlannerSpec(**spec.to_dict()) == spec
    assert spec != PlannerSpec("value")
    for bad in (0, 1025):
        with pytest.raises(SapSomError, match="neighbours"):
            PlannerSpec("value", neighbours=bad)
    with pytest.raises(SapSomError, match="only the value planner takes neighbours"):
        PlannerSpec("search", horizon=2, neighbours=4)
    planner = cartpole.planner(UPRIGHT, spec)
    planner.save_policy(tmp_path / "policy.bin")
    policy = Policy.load(tmp_path / "policy.bin")
    assert policy.kind == "interpolated"
    us = states(300, seed=3)
    assert [policy.decide(u) for u in us] == planner.act_batch(us).tolist()
    # The kind is version 3's: a version-2 header is refused.
    data = bytearray((tmp_path / "policy.bin").read_bytes())
    data[8:12] = struct.pack("<I", 2)
    with pytest.raises(PolicyFileError):
        Policy.from_bytes(with_checksum(data))
    # More neighbours than the 36 units: the artifact reads them all.
    wide = cartpole.planner(UPRIGHT, "value", neighbours=65)
    wide.save_policy(tmp_path / "wide.bin")
    policy = Policy.load(tmp_path / "wide.bin")
    assert [policy.decide(u) for u in us] == wide.act_batch(us).tolist()
    with pytest.raises(SapSomError, match="neighbours"):
        cartpole.explorer(PlannerSpec("value", chain="readout", neighbours=4))
    # More neighbours than units reads them all.
    every = cartpole.planner(UPRIGHT, "value", discount=0.95, neighbours=1024)
    us = states(50, seed=2)
    q = every.q_values
    np.testing.assert_array_equal(
        every.act_batch(us), [interpolated(cartpole, q, cartpole.n_units, u) for u in us]
    )
