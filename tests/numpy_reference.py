"""A plain numpy (float64) reference implementation of the SapSom model.

This module is the test oracle for ``sapsom_rs``. It is written from section 1 of
the project's SPEC (the model) only, independently of the Rust core, and favours
readability over speed: every quantity is computed the obvious way, in float64.

Notation (SPEC 1):

- a map of ``rows x cols`` units, N = rows * cols, codebook ``w`` of shape (N, D);
- K discrete actions, one transition matrix ``T[a]`` (N x N) per action, indexed
  ``T[a, next, current]`` so that ``T[a, s', s] ~ p(s' | s, do(a))``;
- grid position of unit j: ``pos(j) = (j // cols, j % cols)``.
"""

from __future__ import annotations

import itertools

import numpy as np

#: Units whose neighbourhood activation is below this learn no readout statistics.
READOUT_FLOOR = 1e-3
#: Neighbourhood activations below this are set to exactly 0 (the Rust core does
#: the same to keep subnormal floats out of its arithmetic).
FLUSH_BELOW = 1e-30


class ReferenceSapSom:
    """State-action-prediction SOM (Stetter & Lang), float64 reference.

    Parameters
    ----------
    codebook:
        Initial codebook ``w``, shape (N, D), with N = rows * cols. Copied to float64.
    rows, cols:
        Map shape.
    n_actions:
        Number K of discrete actions.
    sigma0:
        Scale of the adaptive neighbourhood width; default ``0.25 * max(rows, cols)``.
    sigma_min:
        Floor of the adaptive neighbourhood width (default 1.0).
    eta:
        SOM learning rate (default 0.05).
    gamma:
        Transition learning rate (default 0.05). Not a discount factor.
    readouts:
        Whether joint training also learns the continuous readouts' statistics
        (the model's default ``learn_readouts=True``): per action ``a`` and unit
        ``s``, the weight ``W``, means ``mu_u``, ``mu_d`` and scatters ``S_uu``,
        ``S_du`` of the transitions ``(u_t, d_t = u_{t+1} - u_t)`` weighted by
        ``h_s(u_t)`` (units below :data:`READOUT_FLOOR` skipped), online by
        West's update. Named as ``SapSom.readout_stats`` names them.
    """

    def __init__(
        self,
        codebook: np.ndarray,
        rows: int,
        cols: int,
        n_actions: int,
        sigma0: float | None = None,
        sigma_min: float = 1.0,
        eta: float = 0.05,
        gamma: float = 0.05,
        readouts: bool = False,
    ) -> None:
        w = np.array(codebook, dtype=np.float64)
        if w.ndim != 2 or w.shape[0] != rows * cols:
            raise ValueError(f"codebook must have shape ({rows * cols}, D), got {w.shape}")
        self.rows = int(rows)
        self.cols = int(cols)
        self.n_units = self.rows * self.cols
        self.dim = w.shape[1]
        self.n_actions = int(n_actions)
        self.sigma0 = 0.25 * max(rows, cols) if sigma0 is None else float(sigma0)
        self.sigma_min = float(sigma_min)
        self.eta = float(eta)
        self.gamma = float(gamma)
        self.codebook = w
        # T[a, next, current], uniform 1/N.
        self.T = np.full((self.n_actions, self.n_units, self.n_units), 1.0 / self.n_units)
        # pos[j] = (j // cols, j % cols)
        units = np.arange(self.n_units)
        self.pos = np.stack([units // self.cols, units % self.cols], axis=1).astype(np.float64)
        self.readout_stats: dict[str, np.ndarray] | None = None
        if readouts:
            cells, d = (self.n_actions, self.n_units), self.dim
            self.readout_stats = {
                "weight": np.zeros(cells),
                "mean_state": np.zeros((*cells, d)),
                "mean_displacement": np.zeros((*cells, d)),
                "state_scatter": np.zeros((*cells, d, d)),
                "cross_scatter": np.zeros((*cells, d, d)),
            }

    # ------------------------------------------------------------------ SOM

    def distances(self, u: np.ndarray) -> np.ndarray:
        """``d_j = ||u - w_j||`` (Euclidean, not squared), shape (N,)."""
        u = np.asarray(u, dtype=np.float64)
        return np.sqrt(np.sum((self.codebook - u) ** 2, axis=1))

    def winner(self, u: np.ndarray) -> int:
        """``s*(u) = argmin_j ||u - w_j||``; ties go to the lowest index."""
        return int(np.argmin(self.distances(u)))

    def winners(self, states: np.ndarray) -> np.ndarray:
        """Winner of each row of ``states``."""
        return np.array([self.winner(u) for u in np.asarray(states)], dtype=np.int64)

    def adaptive_sigma(self, d: np.ndarray) -> float:
        """Paper eq. 3 with the floor: ``sigma = max(sigma0 * d_min / d_mean, sigma_min)``.

        ``d`` are the distances ``||u - w_j||`` of one input to all units. (If every
        unit coincides with the input, ``d_mean = 0``; the floor is returned then.)
        """
        d_mean = float(np.mean(d))
        if d_mean == 0.0:
            return self.sigma_min
        return max(self.sigma0 * float(np.min(d)) / d_mean, self.sigma_min)

    def neighbourhood(self, s: int, sigma: float) -> np.ndarray:
        """``h_j = exp(-||pos(s) - pos(j)||^2 / (2 sigma^2))``, entries < 1e-30 set to 0."""
        sq = np.sum((self.pos - self.pos[s]) ** 2, axis=1)
        h = np.exp(-sq / (2.0 * sigma * sigma))
        h[h < FLUSH_BELOW] = 0.0
        return h

    def recognition_density(self, u: np.ndarray) -> np.ndarray:
        """Paper eq. 4: ``p_j(u) = h_j / sum_k h_k`` with the adaptive sigma; never learns."""
        d = self.distances(u)
        h = self.neighbourhood(int(np.argmin(d)), self.adaptive_sigma(d))
        return h / np.sum(h)

    def _som_step(self, u: np.ndarray, sigma: float | None, eta: float) -> dict[str, object]:
        """One SOM presentation: ``w_j += eta * h_j * (u - w_j)``.

        Winner, distances and (if ``sigma is None``) the adaptive sigma are computed
        from the codebook *before* the update. Returns what was computed: the density
        ``p`` (before learning), the winner, its distance and the sigma used.
        """
        u = np.asarray(u, dtype=np.float64)
        d = self.distances(u)
        s = int(np.argmin(d))
        sig = self.adaptive_sigma(d) if sigma is None else float(sigma)
        h = self.neighbourhood(s, sig)
        p = h / np.sum(h)
        self.codebook += eta * h[:, None] * (u - self.codebook)
        return {"h": h, "p": p, "winner": s, "qe": float(d[s]), "sigma": sig}

    def pretrain_episode(self, states: np.ndarray, sigma: float, eta: float) -> dict[str, float]:
        """SOM steps with a fixed ``sigma`` and ``eta`` (no floor) for each state in order.

        Returns ``{"states", "quantization_error", "sigma"}`` (means over the presentations,
        the quantization error measured before each step's learning).
        """
        states = np.asarray(states, dtype=np.float64)
        qes = [self._som_step(u, sigma, eta)["qe"] for u in states]
        return {"states": len(states), "quantization_error": float(np.mean(qes)), "sigma": sigma}

    # ---------------------------------------------------------- transitions

    def train_episode(
        self, states: np.ndarray, actions: np.ndarray, learn_transitions: bool = True
    ) -> dict[str, float]:
        """Joint SOM and transition learning on one episode (SPEC 1.2, paper eq. 5).

        ``states`` has shape (T+1, D), ``actions`` shape (T,). For t = 0..T the state
        ``u_t`` is presented once: its density ``p_t`` is computed from the codebook as it
        is before this presentation's learning step, then the SOM learning step (adaptive
        sigma, rate eta) is made. For t >= 1, after presenting ``u_t``::

            T[a_{t-1}] += gamma * (p_t - T[a_{t-1}] p_{t-1}) p_{t-1}^T

        The first state gets a SOM step but no transition update. With ``readouts``
        each transition also updates the readout statistics (:meth:`_learn_readouts`).

        Returns statistics (as ``sapsom_rs.EpisodeStats`` documents them): ``states``,
        ``transitions`` (updates made), ``quantization_error`` (mean ``||u_t - w_{s*}||``
        before learning), ``sigma`` (mean sigma used), ``transition_error`` (mean
        ``||p_t - T_a p_{t-1}||`` with T before its update) and ``next_unit_accuracy``
        (fraction of updates where ``next_a(s*(u_{t-1}))``, from T before the update,
        named ``s*(u_t)``; an unknown prediction counts as a miss).
        """
        states = np.asarray(states, dtype=np.float64)
        actions = np.asarray(actions, dtype=np.int64)
        if len(states) != len(actions) + 1:
            raise ValueError("need len(states) == len(actions) + 1")
        qes, sigmas, terrs, hits = [], [], [], []
        p_prev, s_prev, h_prev = None, None, None
        for t, u in enumerate(states):
            step = self._som_step(u, None, self.eta)
            qes.append(step["qe"])
            sigmas.append(step["sigma"])
            p, s = step["p"], step["winner"]
            if t >= 1 and learn_transitions:
                a = actions[t - 1]
                hits.append(self.next_unit(a, s_prev) == s)
                err = p - self.T[a] @ p_prev
                terrs.append(float(np.linalg.norm(err)))
                self.T[a] += self.gamma * np.outer(err, p_prev)
                if self.readout_stats is not None:
                    self._learn_readouts(a, states[t - 1], u, h_prev)
            p_prev, s_prev, h_prev = p, s, step["h"]
        return {
            "states": len(states),
            "transitions": len(terrs),
            "quantization_error": float(np.mean(qes)),
            "sigma": float(np.mean(sigmas)),
            "transition_error": float(np.mean(terrs)) if terrs else 0.0,
            "next_unit_accuracy": float(np.mean(hits)) if hits else 0.0,
        }

    def _learn_readouts(self, a: int, u: np.ndarray, u_next: np.ndarray, h: np.ndarray) -> None:
        """West's weighted update of every unit ``s`` with ``h_s >= READOUT_FLOOR``:
        ``W' = W + h``, ``f = h W / W'``, ``S += f (x - mu)(y - mu)^T`` with the old
        means, then ``mu += (h / W') (x - mu)``, for ``x = u`` and ``y = u, d``."""
        stats = self.readout_stats
        assert stats is not None
        units = np.flatnonzero(h >= READOUT_FLOOR)
        h = h[units]
        total = stats["weight"][a, units] + h
        f = h * stats["weight"][a, units] / total
        centred = u - stats["mean_state"][a, units]
        moved = (u_next - u) - stats["mean_displacement"][a, units]
        stats["state_scatter"][a, units] += (
            f[:, None, None] * centred[:, :, None] * centred[:, None, :]
        )
        stats["cross_scatter"][a, units] += (
            f[:, None, None] * moved[:, :, None] * centred[:, None, :]
        )
        stats["mean_state"][a, units] += (h / total)[:, None] * centred
        stats["mean_displacement"][a, units] += (h / total)[:, None] * moved
        stats["weight"][a, units] = total

    # ----------------------------------------------------------- prediction

    def unknown_threshold(self) -> float:
        """A column s of ``T[a]`` is untrained when ``max_j T[a, j, s] < 1 / (N - 1)``."""
        return 1.0 / (self.n_units - 1)

    def next_unit(self, a: int, s: int) -> int | None:
        """Prediction by mode: ``argmax_{s' != s} T[a, s', s]`` (ties to the lowest index).

        Returns None ("unknown") when ``max_j T[a, j, s] < 1 / (N - 1)`` (the max runs
        over all j, the current unit included).
        """
        column = self.T[a, :, s]
        if np.max(column) < self.unknown_threshold():
            return None
        masked = column.copy()
        masked[s] = -np.inf
        return int(np.argmax(masked))

    def next_units(self) -> np.ndarray:
        """The table ``next_a(s)``, shape (K, N), with -1 where unknown."""
        table = np.full((self.n_actions, self.n_units), -1, dtype=np.int64)
        for a in range(self.n_actions):
            for s in range(self.n_units):
                nxt = self.next_unit(a, s)
                if nxt is not None:
                    table[a, s] = nxt
        return table

    def rollout_units(self, s: int, actions) -> tuple[np.ndarray, np.ndarray]:
        """Mode walk on units from unit ``s``: ``s <- next_a(s)``; unknown steps stay at s.

        Returns (units after each action, known mask).
        """
        units, known = [], []
        for a in actions:
            nxt = self.next_unit(int(a), s)
            known.append(nxt is not None)
            if nxt is not None:
                s = nxt
            units.append(s)
        return np.array(units, dtype=np.int64), np.array(known, dtype=bool)

    def predict_units(self, state: np.ndarray, actions) -> tuple[np.ndarray, np.ndarray]:
        """Mode rollout from the winner of ``state``: (units, known mask)."""
        return self.rollout_units(self.winner(state), actions)

    def predict_mode(self, state: np.ndarray, actions) -> tuple[np.ndarray, np.ndarray]:
        """Predicted states ``w_{s_k}`` after each action (mode readout), and the known mask."""
        units, known = self.predict_units(state, actions)
        return self.codebook[units].reshape(len(units), self.dim), known

    def predict_expectation_step(self, u: np.ndarray, a: int) -> np.ndarray:
        """Prediction by expectation: ``u_hat = sum_j (T_a p(u))_j w_j``, p with adaptive sigma."""
        q = self.T[a] @ self.recognition_density(u)
        return q @ self.codebook

    def predict_expectation(self, state: np.ndarray, actions) -> np.ndarray:
        """Applies the one-step expectation prediction to each predicted state in turn."""
        u = np.asarray(state, dtype=np.float64)
        out = []
        for a in actions:
            u = self.predict_expectation_step(u, int(a))
            out.append(u)
        return np.array(out).reshape(len(out), self.dim)

    # ------------------------------------------------------------- planning

    def goal_target(self, target: np.ndarray, imprint: bool) -> np.ndarray:
        """Effective target: ``w_{s*(u_g)}`` when imprinting, else the raw ``u_g``."""
        target = np.asarray(target, dtype=np.float64)
        return self.codebook[self.winner(target)].copy() if imprint else target

    @staticmethod
    def goal_distance(u: np.ndarray, target: np.ndarray, precision: np.ndarray) -> float:
        """``d(u, u_g) = sum_i pi_i (u_i - u_g,i)^2``."""
        u = np.asarray(u, dtype=np.float64)
        diff = u - np.asarray(target, dtype=np.float64)
        return float(np.sum(np.asarray(precision, dtype=np.float64) * diff * diff))

    def plan(
        self,
        state: np.ndarray,
        target: np.ndarray,
        precision: np.ndarray,
        imprint: bool = True,
        horizon: int = 1,
    ) -> tuple[tuple[int, ...], float]:
        """Exhaustive tau-step search (tau = ``horizon``).

        All ``n_actions ** horizon`` sequences are enumerated in lexicographic order
        (``itertools.product``); each is rolled out by mode from ``s*(state)`` and scored by
        ``d(w_{s_final}, target)``. The first sequence with the strictly smallest cost wins
        (so ties go to the lexicographically first sequence). Returns (actions, cost).
        """
        goal = self.goal_target(target, imprint)
        start = self.winner(state)
        best_seq, best_cost = None, np.inf
        for seq in itertools.product(range(self.n_actions), repeat=horizon):
            units, _ = self.rollout_units(start, seq)
            cost = self.goal_distance(self.codebook[units[-1]], goal, precision)
            if cost < best_cost:
                best_seq, best_cost = seq, cost
        return best_seq, best_cost

    def act(
        self,
        state: np.ndarray,
        target: np.ndarray,
        precision: np.ndarray,
        imprint: bool = True,
        horizon: int = 1,
    ) -> int:
        """First action of the best sequence found by :meth:`plan`."""
        return self.plan(state, target, precision, imprint, horizon)[0][0]

    # ------------------------------------------------------ quality measures

    def quantization_error(self, states: np.ndarray) -> float:
        """Mean ``||u - w_{s*(u)}||`` over the states."""
        return float(np.mean([np.min(self.distances(u)) for u in np.asarray(states)]))

    def topographic_error(self, states: np.ndarray) -> float:
        """Fraction of states whose best and second-best units are not grid neighbours.

        Neighbours: Chebyshev lattice distance <= 1 (the 8-neighbourhood). Ranking by
        distance with ties to the lower index.
        """
        errors = 0
        for u in np.asarray(states):
            first, second = np.argsort(self.distances(u), kind="stable")[:2]
            if np.max(np.abs(self.pos[first] - self.pos[second])) > 1:
                errors += 1
        return errors / len(states)
