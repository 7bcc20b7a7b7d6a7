"""The policy artifact of a solved task: ``sapsom solve ... --out DIR`` writes
``DIR/policy.bin`` whenever the task's controller has an artifact form (the
table planners, LQR and the one-step lookahead on the local linear readout,
continuous LQR; see ``Planner.save_policy``), for the goal it was evaluated
on, and says which kind it wrote, or why it wrote none.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from sapsom_rs._core import Policy, SapSomError

if TYPE_CHECKING:
    from sapsom_rs.agent import SapSomAgent
    from sapsom_rs.tasks.registry import Task

__all__ = ["export_policy"]

#: The artifact's file name inside the output folder.
POLICY_FILE = "policy.bin"


def export_policy(task: Task, agent: SapSomAgent, out: Path) -> dict[str, Any]:
    """Writes ``out / "policy.bin"`` for ``task``'s goal as ``agent`` controls
    it and returns ``{"file", "kind", "bytes"}``, or ``{"file": None,
    "reason"}`` where the controller has no artifact form (and nothing is
    written)."""
    if task.goal_of is not None:
        return {
            "file": None,
            "reason": "the task draws its goal each episode; an artifact holds one",
        }
    model, planning = agent.model, agent.planning
    if planning.rest_pool is not None:
        return {
            "file": None,
            "reason": "the chain switched to continuous LQR at its region has no artifact kind",
        }
    goal = agent.planned(task.goal())
    out.mkdir(parents=True, exist_ok=True)
    path = out / POLICY_FILE
    try:
        if planning.is_continuous:
            if model.action_values is None or task.actions is None:
                return {
                    "file": None,
                    "reason": "the controller picks the discrete action nearest continuous "
                    "LQR's; a continuous_lqr artifact decides the continuous action",
                }
            settings = planning.continuous_settings(agent.env)
            model.continuous_planner(goal, **settings).save_policy(path)
        else:
            model.planner(goal, **planning.as_dict()).save_policy(path)
    except SapSomError as e:
        return {"file": None, "reason": str(e)}
    return {"file": POLICY_FILE, "kind": Policy.load(path).kind, "bytes": path.stat().st_size}


def describe(policy: dict[str, Any]) -> str:
    """One sentence for the report."""
    if policy["file"] is None:
        return f"No policy artifact: {policy['reason']}."
    return (
        f"Policy artifact: `{policy['file']}`, kind `{policy['kind']}`, {policy['bytes']} bytes "
        "(decide from it with `sapsom_rs.Policy.load`, the no_std crate or the C ABI)."
    )
