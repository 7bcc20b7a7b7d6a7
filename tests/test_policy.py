"""Policy artifacts (``Planner.save_policy``) read back by an independent numpy
decoder of the documented layout (``sapsom_infer::format``): the header, the
checksum, and decisions recomputed in float32 in the same order of operations
equal ``Planner.act_batch`` on 1,000 states."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from sapsom_rs import Goal, SapSom
from test_planners import train

BALANCE = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0])
WEIGHTS = [1e-4, 1e-4, 100.0, 1.0]


def fnv1a(data: bytes) -> int:
    h = 0x811C9DC5
    for b in data:
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    return h


def decode(data: bytes) -> dict[str, object]:
    """The artifact's fields, checked as the format says."""
    assert data[:8] == b"SAPSOMPL"
    version, header, rows, cols, dim, n_actions, flags, total, checksum = struct.unpack_from(
        "<9I", data, 8
    )
    assert (version, header, total) == (1, 64, len(data))
    assert checksum == fnv1a(data[:40] + data[44:])
    name = data[44:64].rstrip(b"\0").decode("ascii")
    n = rows * cols
    at = 64
    codebook = np.frombuffer(data, "<f4", n * dim, at).reshape(dim, n)
    at += 4 * n * dim
    weights = None
    if flags & 1:
        weights = np.frombuffer(data, "<f4", dim, at)
        at += 4 * dim
    table = np.frombuffer(data, np.uint8, n, at)
    assert len(data) == (at + n + 3) // 4 * 4
    assert not any(data[at + n :])
    return dict(
        rows=rows, cols=cols, dim=dim, n_actions=n_actions, planner=name,
        codebook=codebook, weights=weights, table=table,
    )  # fmt: skip


def decide(policy: dict[str, object], states: np.ndarray) -> np.ndarray:
    """``table[argmin_j sum_i lambda_i (u_i - w_j,i)^2]``, summed in float32
    feature by feature (weight-0 features skipped), first minimum."""
    codebook = np.asarray(policy["codebook"])
    weights = policy["weights"]
    d = np.zeros((len(states), codebook.shape[1]), np.float32)
    for i in range(codebook.shape[0]):
        e = states[:, i : i + 1] - codebook[i][None, :]
        if weights is None:
            d += e * e
        elif np.asarray(weights)[i] != 0:
            d += np.float32(np.asarray(weights)[i]) * (e * e)
    return np.asarray(policy["table"])[np.argmin(d, axis=1)].astype(np.int64)


@pytest.fixture(scope="module")
def states() -> np.ndarray:
    rng = np.random.default_rng(7)
    return (rng.uniform(-1, 1, (1000, 4)) * [2.4, 2.0, 0.21, 2.5]).astype(np.float32)


@pytest.mark.parametrize("weights", [None, WEIGHTS])
@pytest.mark.parametrize("planner", ["search", "value"])
def test_artifact_decisions_are_act_batch(
    tmp_path: Path, states: np.ndarray, weights: list[float] | None, planner: str
) -> None:
    model = train(SapSom(rows=8, cols=8, seed=4, recognition_weights=weights), 80, seed=3)
    compiled = model.planner(BALANCE, planner=planner)
    path = tmp_path / "policy.bin"
    compiled.save_policy(path)
    policy = decode(path.read_bytes())
    assert (policy["rows"], policy["cols"], policy["dim"]) == (8, 8, 4)
    assert (policy["n_actions"], policy["planner"]) == (2, planner)
    np.testing.assert_array_equal(policy["table"], compiled.policy)
    np.testing.assert_array_equal(
        np.asarray(policy["codebook"]).T, model.codebook.astype(np.float32)
    )
    if weights is None:
        assert policy["weights"] is None
    else:
        np.testing.assert_array_equal(policy["weights"], np.float32(weights))
    expected = compiled.act_batch(states)
    assert len(set(expected.tolist())) == 2, "both actions occur: the comparison can fail"
    np.testing.assert_array_equal(decide(policy, states), expected)


def test_save_policy_replaces_atomically_and_reports_os_errors(tmp_path: Path) -> None:
    model = train(SapSom(rows=4, cols=4, seed=1), 20, seed=1)
    compiled = model.planner(BALANCE)
    path = tmp_path / "policy.bin"
    path.write_bytes(b"old")
    compiled.save_policy(str(path))
    assert decode(path.read_bytes())["planner"] == "search"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.bin"]
    with pytest.raises(FileNotFoundError):
        compiled.save_policy(tmp_path / "missing" / "policy.bin")
