"""The planning settings an agent controls with (:class:`Planning`), and the
names of planners and readouts."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import cached_property
from typing import Any, Literal

from sapsom_rs._core import PlannerSpec, SapSomError
from sapsom_rs.environment import Environment, GymnasiumEnvironment

PlannerName = Literal["search", "path", "value", "lqr", "mpc", "ilqr"]
#: Every readout :meth:`sapsom_rs.SapSom.predict` knows.
ReadoutName = Literal[
    "mode",
    "expectation",
    "displacement",
    "local_linear",
    "displacement_density",
    "local_linear_density",
]
#: The readouts a planner plans on: the mode walk's tables, or a continuous
#: readout (rollouts for the search and path planners, the local linear model
#: for LQR and MPC).
PlanReadoutName = Literal[
    "mode", "displacement", "local_linear", "displacement_density", "local_linear_density"
]


@dataclass(frozen=True)
class Planning:
    """The planner an agent controls with (see :class:`sapsom_rs.Planner`).

    The default is the paper's one-step greedy search."""

    planner: PlannerName = "search"
    horizon: int | None = None
    discount: float | None = None
    #: ``rho`` of LQR's action cost ``R = rho I`` (``"lqr"`` and ``"mpc"``, a
    #: local LQR and the rest hold's LQR only).
    action_cost: float | None = None
    #: Sequences per round of the model-predictive search (``"mpc"`` only).
    samples: int | None = None
    #: What the state at the model-predictive horizon costs: ``"lqr"`` (the
    #: default) or ``"value"`` (the value planner's; ``"mpc"`` only).
    terminal: Literal["lqr", "value"] | None = None
    #: ``"mode"`` plans on the mode walk's tables (the paper's); a continuous
    #: readout makes the search or path planner search rollouts of it, and is
    #: what LQR and MPC linearise. None: ``"mode"`` for the table planners,
    #: ``"local_linear"`` for LQR and MPC.
    readout: PlanReadoutName | None = None
    #: Plan continuous actions (a model with action values): ``"lqr"`` as
    #: :class:`sapsom_rs.ContinuousPlanner`'s LQR, clipped to a ``Box``
    #: environment's action space (else to the actions' box); ``"ilqr"``
    #: always plans them. A ``Box`` action space then receives the action
    #: itself, a discrete one the action whose value is nearest.
    continuous: bool = False
    #: Most iterations of ``"ilqr"`` (default 10).
    iterations: int | None = None
    #: The value planner's chain: ``"counted"`` (the paper's ``T_a``, the
    #: default), ``"readout"`` (synthesised from the continuous readout) or
    #: ``"points"`` (the readout chain's points as its states;
    #: :class:`sapsom_rs.PlannerSpec`).
    chain: Literal["counted", "readout", "points"] | None = None
    #: A readout chain's least and longest hold, its blend with the counted
    #: chain and the seed of its draws (:class:`sapsom_rs.PlannerSpec`).
    hold: int | None = None
    max_hold: int | None = None
    blend: float | None = None
    seed: int | None = None
    #: ``"lqr"``: the value planner holds the goal with LQR where the model
    #: says LQR holds it.
    local: Literal["lqr"] | None = None
    #: The units a value planner's decision interpolates (default 1: the
    #: winner's own action; :class:`sapsom_rs.PlannerSpec`).
    neighbours: int | None = None
    #: ``kappa``: what every step before the episode's end costs a value
    #: planner on top of the goal distance (default 0, the paper's cost;
    #: :class:`sapsom_rs.PlannerSpec`).
    step_cost: float | None = None
    #: A readout or point chain stepped by the readout that takes the action
    #: as an input (a model with action values; :class:`sapsom_rs.PlannerSpec`).
    action_input: bool | None = None
    #: A value planner's goal held by continuous LQR (a model with action
    #: values): LQR on one fit pooled over the units nearest the goal that
    #: hold this share of the data, the goal taken as a rest point
    #: (:meth:`sapsom_rs.SapSom.continuous_planner`'s ``pool``), decides
    #: wherever its region on the model holds (:meth:`sapsom_rs.ContinuousPlanner.region`
    #: from the explored states), the chain elsewhere (:class:`sapsom_rs.hold.RestHold`).
    rest_pool: float | None = None

    def __post_init__(self) -> None:
        if self.rest_pool is not None and (self.is_continuous or not 0.0 < self.rest_pool <= 1.0):
            raise SapSomError(
                "rest_pool is the share in (0, 1] a table or model-based planning's rest "
                f"hold pools, got rest_pool={self.rest_pool!r} with planner={self.planner!r}"
            )
        # Checked once, by the core (a continuous planning is checked when
        # its planner is compiled).
        if not self.is_continuous:
            _ = self._checked_spec

    @property
    def is_continuous(self) -> bool:
        """Whether this plans continuous actions (``"ilqr"``, or ``continuous``)."""
        return self.continuous or self.planner == "ilqr"

    def as_dict(self) -> dict[str, Any]:
        """The keywords of :meth:`sapsom_rs.SapSom.planner` (table and
        model-based planners): those given, the others left to their
        defaults."""
        if self.is_continuous:
            raise SapSomError(
                f"planner={self.planner!r} plans continuous actions: use continuous_settings()"
            )
        settings = {k: v for k, v in asdict(self).items() if v is not None}
        del settings["continuous"]
        if settings.pop("rest_pool", None) is not None and self.local is None:
            # The rest hold's LQR takes it, not the chain.
            settings.pop("action_cost", None)
        return settings

    def spec(self) -> PlannerSpec:
        """The :class:`sapsom_rs.PlannerSpec` of a table or model-based
        planning, checked by the core."""
        return self._checked_spec

    @cached_property
    def _checked_spec(self) -> PlannerSpec:
        """:meth:`spec`, built once (kept in the instance's ``__dict__``, not
        a field: equality, hashing and ``asdict`` see the settings only)."""
        return PlannerSpec(**self.as_dict())

    def continuous_settings(self, env: Environment | None = None) -> dict[str, Any]:
        """The keywords of :meth:`sapsom_rs.SapSom.continuous_planner`; with
        ``env``, a gymnasium environment of a ``Box`` action space, actions
        are clamped to that space (else to the box the action values span)."""
        if self.planner not in ("lqr", "ilqr") or self.samples or self.terminal:
            raise SapSomError(
                f"continuous actions are planned by 'lqr' or 'ilqr' (no samples or terminal), "
                f"got planner={self.planner!r}"
            )
        settings: dict[str, Any] = {
            "planner": self.planner,
            "horizon": self.horizon,
            "iterations": self.iterations,
            "discount": self.discount,
            "action_cost": self.action_cost,
        }
        if self.readout is not None:
            settings["readout"] = self.readout
        if isinstance(env, GymnasiumEnvironment) and env.action_bounds is not None:
            settings["bounds"] = env.action_bounds
        return settings


#: The paper's planning, the default of agents and control loops.
PAPER_PLANNING = Planning()
