"""Global and local together with continuous actions: the value planner's
plan on the chain far from the goal, continuous LQR near it.

The chain's discrete pushes swing a pole up but chatter about the top, and
the goal's own unit, where exploration seldom rests, is fitted on a handful
of transitions. :class:`RestHold` compiles the goal for continuous LQR on one
fit pooled over the units nearest the goal, the goal a rest point
(:meth:`sapsom_rs.SapSom.continuous_planner` with ``pool``), estimates on
that model the level ``l`` of the cost-to-go above the goal's,
``E(u) = V(u) - V(g)``, below which its closed loop converges
(:meth:`sapsom_rs.ContinuousPlanner.region`, from the states the agent
explored), and decides

```text
LQR's clip(v_bar - K z)   where E(u) <= l,     the chain's action   elsewhere.
```
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import ContinuousPlanner, Goal, Planner, SapSom


class RestHold:
    """The chain's ``planner`` and the goal's pooled LQR, switched at its
    region (see the module). ``starts`` are the states the region is
    estimated from (the explored ones); ``pool`` the share of the data
    LQR's model pools; ``action_cost`` LQR's ``rho`` (default 0.1);
    ``bounds`` the box its actions are clamped to (default the action
    values')."""

    def __init__(
        self,
        model: SapSom,
        goal: Goal,
        planner: Planner,
        starts: npt.ArrayLike,
        pool: float,
        *,
        action_cost: float | None = None,
        bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    ) -> None:
        self.planner = planner
        self.lqr: ContinuousPlanner = model.continuous_planner(
            goal, pool=pool, action_cost=action_cost, bounds=bounds
        )
        #: ``l``: LQR decides where ``E(u) <= l`` (``-inf``: never).
        self.level = self.lqr.region(starts)

    def holds(self, state: npt.ArrayLike) -> bool:
        """Whether ``state`` is inside LQR's region."""
        return self.lqr.excess(state) <= self.level

    def act(self, state: npt.ArrayLike) -> int | npt.NDArray[np.float64]:
        """LQR's continuous action inside the region, the chain's action
        index outside."""
        if self.holds(state):
            return self.lqr.act(state)
        return self.planner.act(state)
