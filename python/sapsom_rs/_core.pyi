"""Type stubs and user documentation of the Rust core, ``sapsom_rs._core``.

Everything numeric lives in Rust; this module is the thin binding. Arrays are
accepted as numpy arrays of any real dtype, lists, or other sequences; states
are stored and returned as float32 (the codebook precision), CartPole states
as float64 (gymnasium's precision).
"""

from os import PathLike
from typing import Any, Literal, TypedDict, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Unpack

__all__ = [
    "MAX_HORIZON",
    "CartPole",
    "ContinuousPlanner",
    "ControlResult",
    "EpisodeStats",
    "Explorer",
    "Goal",
    "ModelFileError",
    "Plan",
    "Planner",
    "PlannerSpec",
    "Policy",
    "PolicyFileError",
    "SapSom",
    "SapSomError",
    "Tracker",
    "Trajectory",
    "__version__",
    "exponential_schedule",
]

__version__: str

#: The planners a goal compiles for (see :class:`Planner`).
_PlannerName = Literal["search", "path", "value", "lqr", "mpc"]

#: How a prediction turns the learned model into a state (see :meth:`SapSom.predict`).
_ReadoutName = Literal[
    "mode",
    "expectation",
    "displacement",
    "local_linear",
    "displacement_density",
    "local_linear_density",
]

#: The readouts a planner plans on: the mode walk's tables or a continuous readout.
_PlanReadoutName = Literal[
    "mode", "displacement", "local_linear", "displacement_density", "local_linear_density"
]

#: Largest planning horizon ``act``/``plan`` accept.
MAX_HORIZON: int

class _PlannerOptions(TypedDict, total=False):
    """The keywords of :class:`PlannerSpec` besides the planner's name, which
    every planning verb of :class:`SapSom` also takes."""

    horizon: int | None
    discount: float | None
    action_cost: float | None
    samples: int | None
    terminal: Literal["lqr", "value"] | None
    readout: _PlanReadoutName | None
    chain: Literal["counted", "readout", "points"] | None
    hold: int | None
    max_hold: int | None
    blend: float | None
    seed: int | None
    local: Literal["lqr"] | None
    neighbours: int | None
    step_cost: float | None
    action_input: bool | None

@final
class PlannerSpec:
    """A planner, its parameters and the readout it plans on, checked once:
    what :meth:`SapSom.planner`, ``act``, ``act_batch``, ``plan``,
    ``control_cartpole`` and ``control_cartpole_online`` take (as a
    ``PlannerSpec``, or as these keywords). ``None`` takes the planner's
    default (see :class:`Planner` for the planners):

    - ``horizon``, ``discount``: steps looked ahead (the search, the path
      search, MPC; the value planner's finite horizon on the counted chain),
      and ``beta``;
    - ``action_cost``: ``rho`` of LQR and MPC, or of a value planner's local
      LQR;
    - ``samples``: sequences per round of MPC (default 32); points per unit of
      a readout chain (default 16);
    - ``terminal``: what MPC's horizon costs (``"lqr"`` or ``"value"``);
    - ``readout``: ``"mode"`` (the mode walk's tables) or a continuous
      readout; default ``"mode"``, or ``"local_linear"`` for LQR, MPC, a
      readout chain and a local LQR;
    - ``chain``: the value planner's ``T_a``: ``"counted"`` (the paper's,
      learned from visits; the default) or ``"readout"``, synthesised from the
      continuous readout (every unit's codebook vector and ``samples - 1``
      draws from its data stepped under each action for at least ``hold``
      steps, default 2, and on until it leaves its unit, at most ``max_hold``,
      default ``hold``; see the method page), blended with the counted chain
      by the support ``blend`` (``W / (W + blend)`` on the counted column of
      ``W`` learned transitions; None: not blended), the draws seeded by
      ``seed`` (default 0); or ``"points"``, the same points followed the
      same way but themselves the chain's states: each landing's value is
      Shepard's interpolation over its ``neighbours`` nearest points (default
      16), and a decision follows the state itself under each action and
      takes the least ``C_a(u) + m_a(u) V~(y_a(u))`` (values at the points'
      resolution, not the units'; no blend, no policy artifact;
      :attr:`Planner.point_chain`);
    - ``local``: ``"lqr"`` holds the goal with LQR where the model says it
      holds (:attr:`Planner.region`), the chain's plan elsewhere;
    - ``neighbours`` (value planner, default 1; on the point chain the
      points a landing's value is read from, default 16): a decision interpolates the
      action values of the ``k`` units nearest the state, weighted by inverse
      squared distance in the recognition metric,
      ``Q~(u, a) = sum_s w_s(u) Q(s, a)``, and takes ``argmin_a Q~``
      (``k = 1``: the winner's own action, the table's; at most 1024). With
      ``k > 1`` the policy artifact is of kind ``"interpolated"`` (at most 64
      neighbours);
    - ``step_cost`` (value planner, default 0): ``kappa``, what every step
      before the episode's end costs on top of the goal distance,
      ``c(u) = d(u, g) + kappa``. The paper's cost fades near the goal, so
      a plan towards a goal that ending reaches (``at_end="stop"``) hurries
      less the closer it gets; ``kappa > 0`` counts the time to the end too
      (a large ``kappa``: the shortest way to it). With ``at_end="stay"``
      every step pays it, so the plans do not change;
    - ``action_input`` (a readout or point chain, default False): step the
      chain's points (and a point chain's decisions and plans) by the readout
      that takes the action as an input (one fit per unit pooled over the
      actions, ``u' = u + D(u, v_a)`` with ``v_a`` the action's value)
      instead of each action's own fit, which sees a third of the data with
      three actions; needs a model with action values.
    """

    def __new__(
        cls,
        planner: _PlannerName = "search",
        *,
        horizon: int | None = None,
        discount: float | None = None,
        action_cost: float | None = None,
        samples: int | None = None,
        terminal: Literal["lqr", "value"] | None = None,
        readout: _PlanReadoutName | None = None,
        chain: Literal["counted", "readout", "points"] | None = None,
        hold: int | None = None,
        max_hold: int | None = None,
        blend: float | None = None,
        seed: int | None = None,
        local: Literal["lqr"] | None = None,
        neighbours: int | None = None,
        step_cost: float | None = None,
        action_input: bool | None = None,
    ) -> PlannerSpec: ...
    @property
    def planner(self) -> _PlannerName: ...
    @property
    def readout(self) -> _PlanReadoutName: ...
    @property
    def horizon(self) -> int | None: ...
    @property
    def discount(self) -> float | None: ...
    @property
    def action_cost(self) -> float | None: ...
    @property
    def samples(self) -> int | None: ...
    @property
    def terminal(self) -> Literal["lqr", "value"] | None: ...
    @property
    def chain(self) -> Literal["counted", "readout", "points"] | None: ...
    @property
    def hold(self) -> int | None: ...
    @property
    def max_hold(self) -> int | None: ...
    @property
    def blend(self) -> float | None: ...
    @property
    def seed(self) -> int | None: ...
    @property
    def local(self) -> Literal["lqr"] | None: ...
    @property
    def neighbours(self) -> int | None: ...
    @property
    def step_cost(self) -> float | None: ...
    @property
    def action_input(self) -> bool | None: ...
    def to_dict(self) -> dict[str, Any]:
        """The keywords that build this spec again (those that apply to it)."""

    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __ne__(self, value: object, /) -> bool: ...

#: What a planning verb takes as its planner: a name, or a checked spec.
_Planning = _PlannerName | PlannerSpec

class SapSomError(ValueError):
    """A value handed to sapsom_rs is invalid (shape, range, NaN, ...)."""

class ModelFileError(OSError):
    """A model file (or byte string) is not a valid sapsom_rs model."""

class PolicyFileError(OSError):
    """A policy artifact (file or byte string) is damaged, not a policy artifact, or of a
    newer version."""

@final
class EpisodeStats:
    """What one training episode did, as users watch it.

    ``states`` states were presented to the SOM and ``transitions``
    transitions seen (``transitions == states - 1`` for a full episode); each
    was learned from unless ``learn_transitions=False``.
    ``quantization_error`` is the mean distance of each presented state to its
    winner's codebook vector (before that step's learning), ``sigma`` the mean
    neighbourhood width used, ``transition_error`` the mean
    ``||p_next - T_a p||`` over the transitions, ``next_unit_accuracy`` the
    fraction of transitions whose mode prediction ``next_a(s*(u_t))`` named
    the winner of ``u_{t+1}``. Means over zero items are NaN.
    """

    @property
    def states(self) -> int: ...
    @property
    def transitions(self) -> int: ...
    @property
    def quantization_error(self) -> float: ...
    @property
    def sigma(self) -> float: ...
    @property
    def transition_error(self) -> float: ...
    @property
    def next_unit_accuracy(self) -> float: ...
    def as_dict(self) -> dict[str, float]: ...

@final
class Goal:
    """A goal: a target state ``u_g`` and a precision vector ``pi_g``.

    Planning minimises ``d(u, u_g) = sum_i pi_i (u_i - u_g,i)^2``. With
    ``imprint=True`` (the paper's default) the target is replaced, when a model
    plans for it, by the codebook vector of its winning unit ``w_{s*(u_g)}``;
    with ``imprint=False`` the raw target is used. ``at_end`` says what an
    episode's end costs the value planner on a model that learned where
    episodes end (``SapSom.ends``): ``"stay"`` (the default) keeps the agent
    where it ended, paying that unit's cost at every step left (a fallen pole
    stays fallen); ``"stop"`` ends the cost there (a goal that ending reaches:
    the mountain car's flag, the acrobot's line).
    """

    def __new__(
        cls,
        target: npt.ArrayLike,
        precision: npt.ArrayLike,
        *,
        imprint: bool = True,
        at_end: Literal["stay", "stop"] = "stay",
    ) -> Goal: ...
    @staticmethod
    def from_demonstration(
        states: npt.ArrayLike,
        *,
        imprint: bool = True,
        max_precision: float = 1.0,
        min_precision: float = 0.1,
    ) -> Goal:
        """One-shot goal from one demonstration ``states`` of shape (T, dim).

        ``u_g`` is the mean state, ``pi_g`` the inverse variance capped at
        ``max_precision``; precisions below ``min_precision`` are set to 0.
        """

    @property
    def target(self) -> npt.NDArray[np.float32]: ...
    @property
    def precision(self) -> npt.NDArray[np.float32]: ...
    @property
    def imprint(self) -> bool: ...
    @property
    def at_end(self) -> Literal["stay", "stop"]: ...
    @property
    def dim(self) -> int: ...
    def in_metric(self, weights: npt.ArrayLike) -> Goal:
        """The same goal with precision ``pi_i * weights_i``: its distance then
        weighs each component as a map with these recognition weights does."""

    def distance(self, state: npt.ArrayLike) -> float:
        """``sum_i pi_i (u_i - u_g,i)^2`` against the raw target."""

    def __getnewargs_ex__(
        self,
    ) -> tuple[tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]], dict[str, bool | str]]: ...

@final
class Plan:
    """A planner's action sequence from one state and what it predicts."""

    @property
    def actions(self) -> npt.NDArray[np.int64]: ...
    @property
    def units(self) -> npt.NDArray[np.int64]:
        """Predicted map unit after each action."""

    @property
    def states(self) -> npt.NDArray[np.float32]:
        """Predicted states, shape (horizon, dim): the codebook vectors of
        ``units`` for the table planners, the rolled-out states of a rollout
        planner (a continuous readout)."""

    @property
    def start_unit(self) -> int: ...
    @property
    def cost(self) -> float:
        """The planner's value of the start unit: for the search, the distance
        of the final predicted state to the (imprinted) goal; for the path
        search, the cost summed along the walk; for the value planner, the
        expected discounted cost."""

    @property
    def target(self) -> npt.NDArray[np.float32]:
        """The target actually planned for (imprinted or raw)."""

@final
class Explorer:
    """Exploration planned on a model's readout chain (:meth:`SapSom.explorer`):
    every option ``(a, s)`` (action ``a`` held from unit ``s``, as the chain
    holds it) earns the novelty bonus ``b_a(s) = W_0 / (W(a, s) + W_0)``
    (``W`` the readouts' count of transitions, ``readout_stats["weight"]``;
    ``W_0`` the ``support``), and the explorer maximises the discounted
    novelty it expects, ``U(s) = max_a Q(s, a)``,
    ``Q(s, a) = b_a(s) + sum_s' M_a(s', s) U(s')`` on the chain's landings
    ``M_a`` (``Planner.readout_chain``). A copy: the model learning on does
    not change it."""

    @property
    def support(self) -> float:
        """``W_0``: the count of transitions at which an option is half known."""
    @property
    def bonus(self) -> npt.NDArray[np.float64]:
        """``b_a(s)``, shape (n_actions, n_units)."""
    @property
    def q_values(self) -> npt.NDArray[np.float64]:
        """``Q(s, a)``, shape (n_actions, n_units)."""
    @property
    def values(self) -> npt.NDArray[np.float64]:
        """``U(s)``, shape (n_units,)."""
    @property
    def policy(self) -> npt.NDArray[np.int64]:
        """The greedy action of every unit (the lowest on ties)."""
    @property
    def iterations(self) -> int:
        """Sweeps of value iteration it took."""
    def act(self, state: npt.ArrayLike) -> int:
        """The greedy action of the unit that recognises ``state``."""
    def act_batch(self, states: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """:meth:`act` for each row of ``states``."""

@final
class Planner:
    """A goal compiled once for one planner: a decision is then a winner search
    and a table look-up.

    Every planner scores a unit ``s`` by the goal distance of its codebook
    vector, ``c(s) = sum_i pi_i (w_s,i - g_i)^2`` (``g`` the target, imprinted
    onto ``w_{s*(u_g)}`` when the goal asks for it), and compiles action
    values ``Q(s, a)``, values ``V(s) = min_a Q(s, a)`` and the policy
    ``argmin_a Q(s, a)`` (ties to the lowest action):

    - ``"search"`` (the paper's, the default): the best ``horizon``-step
      sequence on the mode walk ``s -> next_a(s)`` scored by its final state,
      ``Q_k(s, a) = V_{k-1}(next_a(s))`` from ``V_0 = c``; no discount;
    - ``"path"``: the same walk scored by every state along it,
      ``Q_k(s, a) = c(next_a(s)) + beta V_{k-1}(next_a(s))`` from ``V_0 = 0``;
      needs a ``horizon``, ``discount`` defaults to 1;
    - ``"value"``: expected discounted cost on the learned Markov chain
      ``P_a(s' | s)`` (``T_a`` with its columns clipped at zero and
      renormalised; an untrained column stays at ``s``),
      ``Q(s, a) = sum_s' P_a(s' | s) (c(s') + beta V(s'))``; value iteration to
      convergence without a ``horizon`` (``discount`` in (0, 1), default
      0.95), ``horizon`` backups from ``V = 0`` with one.

    With a continuous ``readout`` (``"local_linear"`` and the others of
    :meth:`SapSom.predict`) the search and path planners search rollouts
    instead: every action sequence of length ``horizon`` is rolled out from
    the state itself, each predicted state fed back through recognition, and
    scored by the goal distance of its final state (``"search"``) or
    ``sum_k beta^(k-1) d(u_k, g)`` (``"path"``); the lexicographically first
    best sequence wins. A decision then costs ``n_actions^horizon`` sequences
    (at most 65536); the tables stay those of the mode walk.

    Two planners plan on the local linear model (:meth:`SapSom.linearise`;
    ``readout`` defaults to ``"local_linear"`` for them) and treat the goal
    as a quadratic cost ``c(u) = (u - g)^T Q (u - g)``, ``Q = diag(pi)``:

    - ``"lqr"``: the model linearised at the goal, the actions relaxed to a
      continuous input along their effects there (``R = action_cost * I``,
      default 0.1), the discounted Riccati equation solved on ``z = (u - g, 1)``
      (``discount`` in (0, 1], default 0.99) for the cost-to-go
      ``V(u) = z^T P z`` (:attr:`cost_to_go`); a decision predicts each action
      one step ahead by the local map of the state's unit and takes
      ``argmin_a V(u'_a)``. No horizon;
    - ``"mpc"``: a receding horizon (default 10) on rollouts of the readout,
      searched by the cross-entropy method (3 rounds of ``samples`` sequences,
      default 32, ``horizon x samples`` at most 1,048,576; the first round
      seeded with LQR's own rollout), scored by
      ``sum_k beta^(k-1) c(u_k)`` with, at the horizon, LQR's ``V``
      (``terminal="lqr"``, the default) or ``c(u_H) + beta V(s*(u_H))`` with
      the value planner's ``V`` on the learned chain (``terminal="value"``,
      a discount below 1); where the model learned ends
      (``learn_termination``), each step is weighted by the
      chance the episode is still on and an end costs its unit's cost once
      (``at_end="stop"``) or for every step left (``"stay"``). Draws are
      seeded by the state, so a decision is repeatable.

    Their tables are the LQR decision at each unit's codebook vector.

    The planner keeps a copy of the map (and of the readouts) it was
    compiled on: a model that goes on learning does not change it.
    """

    @property
    def name(self) -> _PlannerName: ...
    @property
    def horizon(self) -> int | None: ...
    @property
    def discount(self) -> float | None: ...
    @property
    def action_cost(self) -> float | None:
        """``rho`` of LQR's ``R = rho I`` (``"lqr"`` and ``"mpc"``)."""

    @property
    def samples(self) -> int | None:
        """Sequences per round of the model-predictive search (``"mpc"``)."""

    @property
    def terminal(self) -> Literal["lqr", "value"] | None:
        """What the state at the model-predictive horizon costs (``"mpc"``)."""

    @property
    def cost_to_go(self) -> dict[str, npt.NDArray[np.float64] | npt.NDArray[np.bool_]] | None:
        """LQR's cost-to-go ``V(u) = z^T P z`` on ``z = (u - g, 1)``: ``p``
        (dim + 1, dim + 1), and the linearisation at the goal it was solved
        on (``a``, ``c``, ``known``, as :meth:`SapSom.linearise`); None for the
        other planners."""

    @property
    def readout(self) -> _PlanReadoutName:
        """``"mode"`` for the table planners, the continuous readout a rollout,
        LQR or model-predictive planner plans on, or a readout chain was
        synthesised from."""

    @property
    def spec(self) -> PlannerSpec:
        """The planner, its parameters and its readout."""

    @property
    def readout_chain(self) -> dict[str, npt.NDArray[Any]] | None:
        """A value planner on the readout chain: ``cost`` ``C_a(s)``
        (n_actions, n_units), ``landing`` ``M_a(s', s)`` (n_actions, n_units,
        n_units, indexed [action, next, current] as the transition matrices;
        probability times discount, each column summing to at most
        ``discount``), the ``points`` (P, dim) it was synthesised from and the
        unit of each (``point_units``, (P,)); None for the other planners."""

    @property
    def point_chain(self) -> dict[str, npt.NDArray[Any]] | None:
        """A value planner on the point chain: its ``points`` (P, dim), every
        unit's points in unit order, and their values ``V(x_i)``
        (``values``, (P,)); None for the other planners."""

    @property
    def region(self) -> float | None:
        """A value planner with a local LQR: the level ``l`` of LQR's
        cost-to-go below which it decides (the region where it holds the goal,
        estimated on the model); None for the other planners."""

    @property
    def goal(self) -> Goal: ...
    @property
    def target(self) -> npt.NDArray[np.float32]:
        """The target planned for (imprinted or raw)."""

    @property
    def costs(self) -> npt.NDArray[np.float64]:
        """``c(s)`` for every unit, shape (n_units,) (with a value planner's
        ``step_cost``, ``d(w_s, g) + kappa``)."""

    @property
    def values(self) -> npt.NDArray[np.float64]:
        """``V(s)`` for every unit (the full horizon to go), shape (n_units,)."""

    @property
    def q_values(self) -> npt.NDArray[np.float64]:
        """``Q(s, a)``, shape (n_actions, n_units) (the full horizon to go)."""

    @property
    def policy(self) -> npt.NDArray[np.int64]:
        """The first action from every unit, shape (n_units,)."""

    @property
    def iterations(self) -> int:
        """Backups made: the horizon, or the value iterations to convergence."""

    def act(self, state: npt.ArrayLike) -> int:
        """The first action from ``state``: ``policy[s*(state)]``, or the
        first action of the best rollout."""

    def action_values(self, state: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``Q(state, a)`` for every action, shape (n_actions,): the values a
        decision minimises on the point chain (from ``state`` itself; a local
        LQR's region aside), or the table's ``Q(s*(state), a)`` of a table
        planner that decides by the winner. Refused (:class:`SapSomError`) for
        the planners that search rollouts or interpolate between units."""

    def act_batch(self, states: npt.ArrayLike) -> npt.NDArray[np.int64]: ...
    def save_policy(self, path: str | PathLike[str]) -> None:
        """Writes the policy artifact (the layout is ``sapsom_infer::format``)
        that the no_std crate, the C ABI and :class:`Policy` decide from,
        atomically: its decisions are ``act``'s, bit for bit. The table
        planners write the kind ``"table"`` (codebook, recognition weights,
        the first action at every unit); ``"lqr"`` on the ``local_linear``
        readout writes ``"lqr"`` (the readout's maps, the goal's
        linearisation and the cost-to-go ``P``); ``"search"`` with horizon 1
        on it writes ``"lookahead"`` (the maps and the goal's cost). The
        other planners have no fixed, allocation-free decision and are
        refused with the reason (:class:`SapSomError`)."""

    def plan(self, state: npt.ArrayLike, *, steps: int | None = None) -> Plan:
        """The planner's actions from ``state`` walked on the mode table for
        ``steps`` steps (default and at most the horizon; the value planner
        without a horizon takes any ``steps``, which it then needs); a rollout
        planner's or the model-predictive planner's best sequence (exactly its
        horizon) and its predicted states; the LQR planner's decisions rolled
        out on its readout for ``steps`` steps (which it needs), with
        ``cost`` the cost-to-go ``V`` of ``state``."""

    def control_cartpole(
        self,
        seeds: npt.ArrayLike,
        *,
        max_steps: int = 200,
        initial_states: npt.ArrayLike | None = None,
    ) -> ControlResult:
        """Control episodes on the native CartPole, one per reset seed (see
        :meth:`SapSom.control_cartpole`)."""

@final
class ContinuousPlanner:
    """A goal compiled for continuous actions on the readout that takes the
    action as an input, ``u' = A u + B v + c`` per unit.

    The goal's quadratic cost ``e^T Q e`` (``e = u - g``, ``Q = diag(pi)``)
    and an action cost ``rho |v - v_bar|^2`` (``v_bar`` the mean of the
    action values) give:

    - ``"lqr"``: the model linearised at the goal (the nearest unit whose
      readout moves the state with the action, ``B != 0``, where the goal's
      own does not: a unit whose transitions all took one action has no
      ``B``), the goal's drift
      ``r = A g + B v_bar + c - g`` in the affine state ``z = (e, 1)``, the
      discounted Riccati equation's ``P`` and gain ``K``, and
      ``v = clip(v_bar - K z)``;
    - ``"ilqr"``: iterative LQR over ``horizon`` steps on the readout itself,
      linearised along the rollout as it crosses units, minimising
      ``sum_t beta^t (e_t^T Q e_t + rho |w_t|^2) + beta^H z_H^T P z_H`` from
      LQR's rollout, with a backtracking line search; the first action is
      returned (a receding horizon).

    Actions are clamped to the box the action values span (:attr:`bounds`).
    The planner holds a copy of the map and the readout, so it decides
    without the model and from any thread.
    """

    @property
    def name(self) -> Literal["lqr", "ilqr"]: ...
    @property
    def horizon(self) -> int | None: ...
    @property
    def iterations(self) -> int | None: ...
    @property
    def discount(self) -> float: ...
    @property
    def action_cost(self) -> float: ...
    @property
    def bounds(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The box actions are clamped to: the per-component minimum and
        maximum of the action values, or the ``bounds`` it was compiled with."""

    @property
    def cost_to_go(self) -> npt.NDArray[np.float64]:
        """``P`` of ``V(u) = z^T P z``, ``z = (u - g, 1)``, (dim + 1, dim + 1)."""

    @property
    def gain(self) -> npt.NDArray[np.float64]:
        """``K`` of ``v = clip(v_bar - K z)``, (M, dim + 1)."""

    def linearisation(self) -> dict[str, Any]:
        """``a``, ``b``, ``c``, ``known`` at the goal (see :meth:`SapSom.linearise_input`)."""

    def act(self, state: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """The continuous action for ``state``, shape (M,)."""

    def excess(self, state: npt.ArrayLike) -> float:
        """``E(u) = V(u) - V(g)``: LQR's cost-to-go above the goal's."""
    def region(
        self, starts: npt.ArrayLike, *, horizon: int | None = None, share: float | None = None
    ) -> float:
        """The level ``l`` of the region ``{u : E(u) <= l}`` where LQR holds
        the goal on its own model at the goal, the actions clamped to the
        box: each start (rows of ``starts``, shape (n, dim)) runs ``horizon``
        (default 100) steps of ``u' = A u + B clip(v_bar - K z) + c`` and
        converges where it enters the ellipsoid about the unclamped loop's
        rest point on which no action is clamped (``(e - e*)^T L (e - e*) <=
        gamma``, ``L`` the Lyapunov matrix of ``F = A - B K_e``: from there it
        converges however slowly) or where ``E`` falls below a tenth of where
        it began; ``l`` is
        the largest ``E`` of a converging start such that at least ``share``
        (default 0.8) of the starts at or below it converge, ``-inf`` where
        none does. The estimate knows the actuator's limits, not the
        dynamics' curvature away from the goal: give it states the system
        visits."""
    def act_discrete(self, state: npt.ArrayLike) -> int:
        """The discrete action whose value is nearest (Euclidean) to :meth:`act`'s."""

    def plan(
        self, state: npt.ArrayLike, *, steps: int | None = None
    ) -> tuple[npt.NDArray[np.float64], float]:
        """The action sequence a decision plans from ``state`` (``steps``,
        default the horizon, or 10 for LQR, whose sequence is its policy's
        rollout), shape (steps, M), and its cost ``J``."""

    def save_policy(self, path: str | PathLike[str]) -> None:
        """Writes the ``"continuous_lqr"`` policy artifact (the goal, the
        nominal action ``v_bar``, the box and the gain ``K``) that the no_std
        crate, the C ABI and :class:`Policy` decide from, atomically: its
        decisions are ``act``'s to float32 rounding. ``"ilqr"`` optimises a
        whole horizon at each decision and is refused (:class:`SapSomError`)."""

@final
class Trajectory:
    """A trajectory goal: a target ``g_t`` and precisions ``pi_t`` for each
    step ``t = 0..T``, scored at step ``t`` by
    ``d_t(u) = sum_i pi_t,i (u_i - g_t,i)^2``; a component a demonstration
    does not constrain has precision 0.

    ``targets`` has shape (T + 1, dim) (T >= 1); ``precisions`` is one row
    (dim,) for every step or (T + 1, dim). Pickles with its arrays.
    """

    def __new__(cls, targets: npt.ArrayLike, precisions: npt.ArrayLike) -> Trajectory: ...
    @staticmethod
    def from_demonstration(
        states: npt.ArrayLike,
        *,
        half_width: int = 5,
        max_precision: float = 1.0,
        min_precision: float = 0.0,
    ) -> Trajectory:
        """The trajectory of a demonstration ``states`` (T + 1, dim): its
        states are the targets; component ``i``'s precision, the same at every
        step, is the inverse of its spread around the path smoothed by a
        moving mean of ``2 half_width + 1`` steps, capped at
        ``max_precision``, and 0 below ``min_precision``."""

    @property
    def targets(self) -> npt.NDArray[np.float32]: ...
    @property
    def precisions(self) -> npt.NDArray[np.float32]: ...
    @property
    def dim(self) -> int: ...
    @property
    def steps(self) -> int:
        """``T``: the steps from the first target to the last."""

    def distance(self, t: int, state: npt.ArrayLike) -> float:
        """``d_t(state)`` (``t`` past ``T`` reads the last target)."""

    def locate(self, state: npt.ArrayLike, start: int, window: int) -> int:
        """The phase of ``state``: the step in ``start..=start + window``
        (clipped at ``T``) whose target is nearest by ``d_t`` (ties to the
        earliest); it never runs backwards."""

    def __len__(self) -> int: ...
    def __getnewargs__(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...

@final
class Tracker:
    """A :class:`Trajectory` compiled for tracking on a model
    (:meth:`SapSom.tracker`).

    - ``"lqr"``: time-varying LQR along the targets on the readout's
      linearisation at each target (discrete actions relaxed as the LQR
      planner does, continuous ones on the readout on ``(u, v)``), the error
      dynamics ``e_{t+1} = A_t e_t + r_t + B_t w_t`` with the path's motion
      ``r_t = A_t g_t + c_t - g_{t+1}``, solved by the backward Riccati
      recursion from ``P_T = diag(pi_T, 0)``. Continuous decisions are
      ``clip(v_bar - K_t z_t)``; discrete ones predict each action one step
      ahead and take the lowest ``V_{t+1}``. From ``T`` on, the path's end is
      held by the infinite-horizon LQR at ``g_T``.
    - ``"mpc"`` (discrete actions): the cross-entropy search over ``horizon``
      steps scored by ``d_{t+k}`` along the moving window of targets, with
      ``V_{t+H}`` at its end and time-varying LQR's rollout as its first
      sequence; draws seeded by the state. With a ``tail`` of ``L`` steps,
      time-varying LQR carries every rollout on to ``t + H + L`` and
      ``V_{t+H+L}`` is taken there: the horizon's end is then scored by
      decisions among the model's actions, which may be too weak to hold
      what the quadratic ``V`` would.

    It holds a copy of the map and the readout, so it decides without the model.
    """

    @property
    def name(self) -> Literal["lqr", "mpc"]: ...
    @property
    def horizon(self) -> int | None: ...
    @property
    def samples(self) -> int | None: ...
    @property
    def tail(self) -> int | None: ...
    @property
    def continuous(self) -> bool:
        """Whether it decides continuous actions (arrays) or model actions (ints)."""

    @property
    def discount(self) -> float: ...
    @property
    def action_cost(self) -> float: ...
    @property
    def trajectory(self) -> Trajectory: ...
    @property
    def bounds(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None:
        """The box continuous actions are clamped to (None for discrete ones)."""

    def cost_to_go(self, t: int) -> npt.NDArray[np.float64]:
        """``P_t`` of ``V_t(u) = z^T P_t z``, ``z = (u - g_t, 1)``, (dim + 1, dim + 1);
        past ``T``, the hold's."""

    def gain(self, t: int) -> npt.NDArray[np.float64]:
        """``K_t`` of continuous tracking, (M, dim + 1); from ``T`` on, the hold's."""

    def value(self, t: int, state: npt.ArrayLike) -> float:
        """``V_t(state)``."""

    def act(self, state: npt.ArrayLike, t: int) -> Any:
        """The decision at step ``t``: a model action (int), or for a
        continuous tracker the action vector, shape (M,)."""

@final
class Policy:
    """A policy artifact (written by ``save_policy``), checked once and
    decided by the no_std crate's own code, as a microcontroller or the C
    ABI would: test an artifact here before you flash it.

    ``kind`` is what it decides with: ``"table"`` (``pi(s*(u))``),
    ``"lqr"`` (``argmin_a V(A_a u + c_a)`` on the winner's local linear
    maps), ``"lookahead"`` (``argmin_a d(u'_a, g)``), ``"continuous_lqr"``
    (``clip(v_bar - K z)``) or ``"interpolated"`` (``argmin_a sum_s w_s(u)
    Q(s, a)`` over the nearest units). A damaged file, or one of a
    newer format version, raises :class:`PolicyFileError`.
    """

    @staticmethod
    def load(path: str | PathLike[str]) -> Policy:
        """Reads and checks the artifact at ``path``."""

    @staticmethod
    def from_bytes(data: bytes) -> Policy:
        """Checks the artifact ``data``."""

    @property
    def kind(self) -> Literal["table", "lqr", "lookahead", "continuous_lqr", "interpolated"]: ...
    @property
    def planner(self) -> str:
        """The planner that wrote it (``"value"``, ``"lqr"``, ...)."""

    @property
    def dim(self) -> int:
        """Entries of a state (D)."""

    @property
    def n_units(self) -> int:
        """Units of the map (0 for ``"continuous_lqr"``, which has none)."""

    @property
    def n_actions(self) -> int:
        """Actions a discrete kind chooses from, or the components of a
        continuous action."""

    def decide(self, state: npt.ArrayLike) -> int | npt.NDArray[np.float32]:
        """The action for ``state``: an ``int`` for the discrete kinds, a
        float32 array of shape (M,) for ``"continuous_lqr"``."""

@final
class ControlResult:
    """Greedy-control episodes run natively on the Rust CartPole.

    Episode ``i`` lasted ``steps[i]`` steps; ``states[i, :steps[i] + 1]`` are
    its float64 states (the rest NaN) and ``actions[i, :steps[i]]`` its
    actions (the rest -1). ``terminated[i]`` is False when the step cap ended
    the episode.
    """

    @property
    def steps(self) -> npt.NDArray[np.int64]: ...
    @property
    def terminated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def states(self) -> npt.NDArray[np.float64]: ...
    @property
    def actions(self) -> npt.NDArray[np.int64]: ...
    def __len__(self) -> int: ...

@final
class SapSom:
    """A state-action-prediction self-organizing map (Stetter & Lang).

    A ``rows x cols`` Kohonen map with a codebook ``w_j`` of dimension
    ``dim`` represents states; one transition matrix ``T_a`` (N x N, indexed
    [next, current]) per action learns ``p(s' | s, do(a))``.
    """

    def __new__(
        cls,
        *,
        rows: int = 16,
        cols: int = 16,
        dim: int = 4,
        n_actions: int = 2,
        seed: int = 0,
        sigma0: float | None = None,
        sigma_min: float = 1.0,
        som_learning_rate: float = 0.05,
        transition_learning_rate: float = 0.05,
        support_threshold: float = 1e-6,
        recognition_weights: npt.ArrayLike | None = None,
        readout_ridge: float = 0.001,
        learn_readouts: bool = True,
        learn_termination: bool = False,
        action_values: npt.ArrayLike | None = None,
    ) -> SapSom:
        """``recognition_weights`` (``dim`` numbers >= 0, not all 0) replace
        the paper's Euclidean distance by ``sum_i lambda_i (u_i - w_j,i)^2`` in
        every distance the map computes (winner, adaptive width, quality
        measures); every component still learns, so a component of weight 0
        is carried along but not recognised. ``None`` (or all ones) is the
        paper's distance. ``readout_ridge`` (``rho >= 0``) regularises the
        local linear readout (see :meth:`predict`); ``learn_readouts=False``
        leaves the continuous readouts out (the paper's model alone: they take
        ``8 n_actions n_units (1 + 2 dim + 2 dim^2)`` bytes, at most 1 GiB).
        ``learn_termination=True`` learns where episodes end (:attr:`ends`),
        which the value planner then treats as absorbing; off (the default),
        the model and its planners are as before. ``action_values``
        (``n_actions`` scalars, or an ``(n_actions, M)`` array) are the
        continuous actions the discrete ones stand for (a ``Box`` action
        space's discretization): given, joint training also learns the
        readout that takes the action as an input,
        ``d = mu_d + J_u (u - mu_u) + J_v (v - mu_v)`` per unit pooled over
        the actions (:meth:`linearise_input`, :meth:`predict_inputs`,
        :meth:`continuous_planner`); it needs ``learn_readouts``."""

    # -- hyperparameters and counters ------------------------------------
    @property
    def rows(self) -> int: ...
    @property
    def cols(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def n_units(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def sigma0(self) -> float: ...
    @property
    def sigma_min(self) -> float: ...
    @property
    def som_learning_rate(self) -> float: ...
    @property
    def transition_learning_rate(self) -> float: ...
    @property
    def support_threshold(self) -> float: ...
    @property
    def recognition_weights(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def readout_ridge(self) -> float: ...
    @property
    def learn_readouts(self) -> bool: ...
    @property
    def learn_termination(self) -> bool: ...
    @property
    def action_values(self) -> npt.NDArray[np.float64] | None:
        """The continuous action of each discrete action, (n_actions, M), or None."""

    @property
    def ends(self) -> npt.NDArray[np.float32] | None:
        """``tau_s``, how often a state recognised at unit ``s`` was the last
        of a *terminated* episode (``terminated=True``: the environment ended
        it, not a time limit), learned by the delta rule of eq. 5 on every
        state of joint learning, ``tau += gamma p (e - tau)`` (``e`` = 1 for a
        terminated episode's last state, else 0); None unless
        ``learn_termination``. The value planner treats an end as absorbing:
        the agent stays where it ended and pays that unit's cost at every
        step left. No reward is involved."""
    @property
    def readout_stats(self) -> dict[str, npt.NDArray[np.float64]]:
        """What the continuous readouts learned, per action ``a`` and unit
        ``s``, from every transition of joint training weighted by the
        neighbourhood ``h_s(u_t)`` (winner 1; below 1e-3 skipped), with
        ``d_t = u_{t+1} - u_t``: ``weight`` ``W = sum h`` (n_actions, n_units);
        ``mean_state`` ``mu_u`` and ``mean_displacement`` ``mu_d`` (n_actions,
        n_units, dim); ``state_scatter`` ``S_uu = sum h (u - mu_u)(u - mu_u)^T``
        and ``cross_scatter`` ``S_du = sum h (d - mu_d)(u - mu_u)^T``
        (n_actions, n_units, dim, dim). Float64 copies; empty for a model that
        does not learn them."""

    @property
    def action_readout_stats(self) -> dict[str, npt.NDArray[np.float64]]:
        """The statistics of the readout on ``(u, v)`` (a model with action
        values), as :attr:`readout_stats` with one pooled action and the
        inputs ``x = (u, v)``: ``weight`` (1, n_units), ``mean_state``
        ``mu_x`` (1, n_units, dim + M), ``mean_displacement`` (1, n_units,
        dim), ``state_scatter`` ``S_xx`` (1, n_units, dim + M, dim + M) and
        ``cross_scatter`` ``S_dx`` (1, n_units, dim, dim + M). Empty without
        action values."""

    def linearise(
        self, state: npt.ArrayLike, *, readout: _ReadoutName = "local_linear"
    ) -> dict[str, npt.NDArray[np.float64] | npt.NDArray[np.bool_]]:
        """The local linear model at ``state``: per action ``u' = A_a u + c_a``
        with ``A_a = I + J`` and ``c_a = mu_d - J mu_u`` of the unit that
        recognises ``state`` (``"local_linear"``) or averaged under its
        recognition density (``"local_linear_density"``); exactly the
        readout's one-step prediction. ``a`` (n_actions, dim, dim), ``c``
        (n_actions, dim), ``known`` (n_actions,): whether the readout had data
        (otherwise ``A = I``, ``c = 0``)."""

    def linearise_input(
        self, state: npt.ArrayLike, *, readout: _ReadoutName = "local_linear"
    ) -> dict[str, Any]:
        """The local linear model at ``state`` of the readout that takes the
        action as an input (a model with :attr:`action_values`):
        ``u' = A u + B v + c`` with ``A = I + J_u``, ``B = J_v`` and
        ``c = mu_d - J_u mu_u - J_v mu_v``. ``a`` (dim, dim), ``b`` (dim, M),
        ``c`` (dim,), ``known`` (bool)."""

    def local_maps(self) -> dict[str, npt.NDArray[np.float32] | npt.NDArray[np.bool_]]:
        """The compiled continuous readouts: ``known`` (W > 0, shape
        (n_actions, n_units)), ``anchor`` ``mu_u``, ``offset`` ``mu_d``
        (n_actions, n_units, dim) and ``jacobian``
        ``J = S_du (S_uu + rho diag(S_uu))^-1`` (n_actions, n_units, dim, dim;
        a component without spread gets no entries)."""
    @property
    def episodes_pretrained(self) -> int: ...
    @property
    def episodes_trained(self) -> int: ...
    @property
    def steps_trained(self) -> int:
        """SOM presentations so far (pretraining and training)."""

    @property
    def transitions_trained(self) -> int: ...

    # -- state --------------------------------------------------------------
    @property
    def codebook(self) -> npt.NDArray[np.float32]:
        """A copy of the codebook, shape (n_units, dim)."""

    @codebook.setter
    def codebook(self, value: npt.ArrayLike) -> None: ...
    @property
    def transitions(self) -> npt.NDArray[np.float32]:
        """A copy of the transition matrices, shape (n_actions, N, N), [a, next, current]."""

    @transitions.setter
    def transitions(self, value: npt.ArrayLike) -> None: ...

    # -- learning -----------------------------------------------------------
    def pretrain_episode(self, states: npt.ArrayLike, *, sigma: float, eta: float) -> EpisodeStats:
        """SOM steps with a fixed neighbourhood width ``sigma`` and rate ``eta``."""

    def train_episode(
        self,
        states: npt.ArrayLike,
        actions: npt.ArrayLike,
        *,
        learn_transitions: bool = True,
        terminated: bool = False,
    ) -> EpisodeStats:
        """One episode of joint learning: ``states`` (T+1, dim), ``actions``
        (T,); ``terminated`` says the environment ended it (learned into
        :attr:`ends` when the model learns them)."""

    def begin_episode(self, state: npt.ArrayLike, *, learn_transitions: bool = True) -> None:
        """Streaming form of ``train_episode``: present the first state."""

    def observe(
        self, action: int, next_state: npt.ArrayLike, *, action_input: npt.ArrayLike | None = None
    ) -> None:
        """Streaming form: action ``a_t`` was taken and ``u_{t+1}`` observed.
        ``action_input`` (M numbers; models with :attr:`action_values` only)
        is the continuous action actually taken, which the readout on
        ``(u, v)`` learns instead of ``action_values[action]`` (``T_a`` learns
        under ``action``)."""

    def end_episode(self, *, terminated: bool = False) -> EpisodeStats:
        """Close the streamed episode (``terminated`` as for
        :meth:`train_episode`) and return its statistics."""

    @property
    def episode_open(self) -> bool: ...

    # -- inspection ---------------------------------------------------------
    def winner(self, state: npt.ArrayLike) -> int: ...
    def winners(self, states: npt.ArrayLike) -> npt.NDArray[np.int64]: ...
    def novelty(self, state: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """How little the transitions know of each action's outcome from the
        unit of ``state``: ``1 - (max_j T_a[j, s] - 1/N) / (1 - 1/N)``, clipped to
        [0, 1] (1 untrained, 0 certain), shape (n_actions,)."""

    def curious_action(self, state: npt.ArrayLike) -> int:
        """The most novel action from ``state`` (the lowest on ties)."""

    def explorer(self, spec: PlannerSpec, *, support: float = 10.0) -> Explorer:
        """Exploration planned on this model (:class:`Explorer`), on the
        readout chain of ``spec``: a value planner with ``chain="readout"``
        and no local controller (its hold, points and discount are the
        explorer's). ``support`` is ``W_0 > 0``. Compiled anew on each call,
        for a goal without precision, so every option's cost is its bonus
        alone; the planner kept for a goal is left as it is. Raises
        SapSomError for another spec, a bad support or a model without
        readouts."""

    def recognition_density(self, state: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """``p(s | u)`` with the adaptive sigma (paper eq. 4), shape (n_units,)."""

    def quantization_error(self, states: npt.ArrayLike) -> float: ...
    def topographic_error(self, states: npt.ArrayLike) -> float: ...
    def distance_map(self) -> npt.NDArray[np.float32]:
        """U-matrix: mean codebook distance of each unit to its grid neighbours, (rows, cols)."""

    def next_units(self) -> npt.NDArray[np.int64]:
        """The next-unit table ``next_a(s)``, shape (n_actions, n_units); -1 where untrained."""

    # -- prediction (never learns) -----------------------------------------
    def predict(
        self,
        state: npt.ArrayLike,
        actions: npt.ArrayLike,
        *,
        readout: _ReadoutName = "mode",
    ) -> npt.NDArray[np.float32]:
        """Predicted states after each action, shape (len(actions), dim).

        - ``"mode"`` (the paper's): ``w_{next_a(s)}``, walked on units;
        - ``"expectation"``: ``sum_j (T_a p)_j w_j``;
        - ``"displacement"``: ``u + mu_d(a, s*(u))``;
        - ``"local_linear"``: ``u + mu_d + J (u - mu_u)`` of the winner (a
          local linear map, Ritter, Martinetz & Schulten);
        - ``"displacement_density"``, ``"local_linear_density"``: the same
          averaged under the recognition density ``p`` of ``u`` (over the
          units that have data).

        The continuous readouts feed each predicted state back through
        recognition; a unit without data for the action predicts no motion.
        """

    def predict_units(
        self, state: npt.ArrayLike, actions: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        """Mode rollout as units, and whether each step's prediction was known."""

    def predict_inputs(
        self,
        state: npt.ArrayLike,
        inputs: npt.ArrayLike,
        *,
        readout: _ReadoutName = "local_linear",
    ) -> npt.NDArray[np.float32]:
        """Predicted states after each continuous action (``inputs``: (T, M),
        or (T,) for M = 1) by the readout on ``(u, v)``, each step fed back
        through recognition; shape (T, dim)."""

    def tracker(
        self,
        trajectory: Trajectory,
        *,
        planner: Literal["lqr", "mpc"] = "lqr",
        continuous: bool = False,
        horizon: int | None = None,
        samples: int | None = None,
        tail: int | None = None,
        discount: float | None = None,
        action_cost: float | None = None,
        readout: _ReadoutName = "local_linear",
        bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    ) -> Tracker:
        """``trajectory`` compiled for tracking (see :class:`Tracker`), with
        the model's discrete actions or, with ``continuous=True``, continuous
        ones on the readout on ``(u, v)`` (a model with action values;
        ``bounds`` as for :meth:`continuous_planner`). ``discount`` defaults
        to 0.99, ``action_cost`` to 0.1, the search's ``horizon`` to 10,
        ``samples`` to 32 and ``tail`` to 0."""

    def continuous_planner(
        self,
        goal: Goal,
        *,
        planner: Literal["lqr", "ilqr"] = "lqr",
        horizon: int | None = None,
        iterations: int | None = None,
        discount: float | None = None,
        action_cost: float | None = None,
        readout: _ReadoutName = "local_linear",
        bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
        pool: float | None = None,
    ) -> ContinuousPlanner:
        """``goal`` compiled for continuous actions on the readout on
        ``(u, v)`` (see :class:`ContinuousPlanner`; ``"local_linear"`` or
        ``"local_linear_density"``: the displacement readouts have no input
        matrix and are refused, as is a readout that never saw the action
        vary in any unit): ``discount`` defaults to
        0.99, ``action_cost`` to 0.1, iLQR's ``horizon`` to 10 and its
        ``iterations`` to 10. The goal's target is used as it is (no
        imprint). ``bounds`` ``(low, high)`` (M numbers each) is the box
        actions are clamped to; default: the box the action values span
        (an environment's whole action space when the model explored with
        smaller pushes).

        ``pool`` (a share ``q`` in (0, 1]) replaces the linearisation at the
        goal by one fit on the statistics of the units nearest the goal
        (by the goal distance of their codebook vectors) that hold ``q`` of
        the data, with a ridge of 0.02 times each input's variance over all
        the data, and takes the goal as a rest point of the nominal action
        ``v_bar``: ``A = I + J_u``, ``B = J_v``, ``c = g - A g - B v_bar``.
        Where exploration seldom reached the goal, its own unit is fitted on
        a handful of transitions and LQR's gain on it changes from seed to
        seed; the pooled fit does not."""

    # -- planning -----------------------------------------------------------
    def planner(
        self,
        goal: Goal,
        planner: _Planning = "search",
        **options: Unpack[_PlannerOptions],
    ) -> Planner:
        """``goal`` compiled for ``planner`` (see :class:`Planner` for the
        planners and their defaults). The model keeps the last one, so that
        ``act`` with the same arguments compiles once; after the model learned,
        the same request refreshes it (value iteration restarts from its
        values). ``readout`` other than ``"mode"`` makes the search or path
        planner search rollouts of that continuous readout; None is
        ``"mode"``, or ``"local_linear"`` for ``"lqr"`` and ``"mpc"``.
        ``action_cost`` is for LQR and MPC only, ``samples`` and ``terminal``
        for MPC only."""

    def act(
        self,
        state: npt.ArrayLike,
        goal: Goal,
        planner: _Planning = "search",
        **options: Unpack[_PlannerOptions],
    ) -> int:
        """The first action of the plan towards ``goal`` from ``state``; the
        defaults are the paper's one-step greedy search."""

    def act_batch(
        self,
        states: npt.ArrayLike,
        goal: Goal,
        planner: _Planning = "search",
        **options: Unpack[_PlannerOptions],
    ) -> npt.NDArray[np.int64]: ...
    def plan(
        self,
        state: npt.ArrayLike,
        goal: Goal,
        planner: _Planning = "search",
        *,
        steps: int | None = None,
        **options: Unpack[_PlannerOptions],
    ) -> Plan:
        """``self.planner(goal, ...).plan(state, steps=steps)``."""

    def control_cartpole(
        self,
        goal: Goal,
        seeds: npt.ArrayLike,
        planner: _Planning = "search",
        *,
        max_steps: int = 200,
        initial_states: npt.ArrayLike | None = None,
        **options: Unpack[_PlannerOptions],
    ) -> ControlResult:
        """Control episodes on the native CartPole towards ``goal`` (compiled
        once for ``planner``), one per reset seed or start state, each capped
        at ``max_steps``; runs in Rust, in parallel across cores."""

    def control_cartpole_online(
        self,
        goal: Goal,
        seeds: npt.ArrayLike,
        planner: _Planning = "search",
        *,
        max_steps: int = 200,
        initial_states: npt.ArrayLike | None = None,
        **options: Unpack[_PlannerOptions],
    ) -> ControlResult:
        """Control with learning on: the episodes of ``control_cartpole`` one
        after the other, each learned as it happens (the streaming form:
        ``begin_episode``, one ``observe`` per step, ``end_episode``), every
        decision taken by the planner refreshed on the model as it is at that
        step. The next-unit table and the chain are kept current column by
        column and value iteration restarts from the last values, so a step
        costs a few sweeps, not a compilation (a rollout planner's local maps
        are compiled anew after each step)."""

    # -- files --------------------------------------------------------------
    def save(self, path: str | PathLike[str]) -> None: ...
    @staticmethod
    def load(path: str | PathLike[str]) -> SapSom: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes | bytearray | memoryview) -> SapSom: ...
    def __reduce__(self) -> tuple[object, tuple[bytes]]: ...

@final
class CartPole:
    """Gymnasium-exact CartPole (``CartPole-v1`` dynamics, no time limit)."""

    def __new__(cls, *, seed: int = 0) -> CartPole: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]: ...
    def step(self, action: int) -> tuple[npt.NDArray[np.float32], bool]: ...
    @property
    def state(self) -> npt.NDArray[np.float64]: ...
    @state.setter
    def state(self, value: npt.ArrayLike) -> None: ...
    @property
    def observation(self) -> npt.NDArray[np.float32]: ...

def exponential_schedule(start: float, end: float, episodes: int) -> npt.NDArray[np.float64]:
    """``start * (end / start) ** (k / episodes)`` for k = 0 .. episodes - 1."""
