"""Beyond the paper: the improved recipe on the paper's control experiments,
beside the faithful agent, with an ablation.

On the same seed and backend as the reproduction, :func:`run` trains an agent
by :data:`sapsom_rs.recipes.MODEL_PREDICTIVE` (LQR on the local linear
readout, from about 500 environment steps) and measures

- ``balancing``: the recipe's balance goal at gymnasium's CartPole-v1 cap of
  500 steps, 100 episodes; ``balancing_long``: the same at 10,000 steps, where
  the cart has to stay on the track (``cart_exits`` counts those that did not);
- ``controlled_tilt`` (planned by the recipe's ``reach_planning``) and
  ``tilted_balancing``: the paper's protocols, rows with the same keys as the
  faithful ones;
- ``faithful``: the paper's agent (the reproduction's) at 500 and 10,000 steps
  on the paper's balance goal;
- ``value_planner``: for a model-based recipe, the recipe it replaces (the
  value planner on the chain, 89k environment steps), on every protocol
  above;
- ``ablation``: the recipe with each ingredient taken out, or put in, in turn
  (see :func:`sapsom_rs.recipes.ablations`), each trained anew on the same
  seed and scored on balancing at 500 steps with its own balance goal; for a
  model-based recipe, the value-planner and the faithful agents close it.

The result is the ``beyond`` key of ``results.json``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from sapsom_rs._core import SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import Backend
from sapsom_rs.paper.experiments import balancing, controlled_tilt, tilted_balancing
from sapsom_rs.paper.experiments.balancing import BalancingConfig
from sapsom_rs.paper.experiments.controlled_tilt import ControlledTiltConfig
from sapsom_rs.paper.experiments.tilted_balancing import TiltedBalancingConfig
from sapsom_rs.recipes import MODEL_PREDICTIVE, VALUE_PLANNER, Recipe, ablations, train_agent


@dataclass(frozen=True)
class BeyondConfig:
    """The improved recipe and the protocols it is measured on."""

    recipe: Recipe = MODEL_PREDICTIVE
    balancing: BalancingConfig = field(default_factory=lambda: BalancingConfig(max_steps=500))
    #: Two traces of the long runs are kept (10,000 steps each).
    balancing_long: BalancingConfig = field(
        default_factory=lambda: BalancingConfig(max_steps=10_000, traces=2)
    )
    controlled_tilt: ControlledTiltConfig = field(default_factory=ControlledTiltConfig)
    tilted_balancing: TiltedBalancingConfig = field(default_factory=TiltedBalancingConfig)
    ablation: bool = True
    #: The recipe a model-based one replaces, measured on every protocol
    #: beside it (None: not measured).
    value_planner: Recipe | None = VALUE_PLANNER


def training_record(agent: SapSomAgent) -> dict[str, int]:
    """Everything the agent learned from: environment steps, and episodes
    learned (mirrored ones included)."""
    model = agent.model
    return {
        "env_steps": agent.env_steps,
        "episodes": model.episodes_pretrained + model.episodes_trained,
    }


def _balancing(agent: SapSomAgent, config: BalancingConfig, seed: int) -> dict[str, Any]:
    return balancing.run(agent, config, seed=seed).to_dict()


def _for_recipe(config: BalancingConfig, recipe: Recipe) -> BalancingConfig:
    """``config`` with the recipe's way of giving goals and its balance goal."""
    return replace(config, imprint=recipe.imprint, precision=recipe.balance_precision)


def measure(agent: SapSomAgent, recipe: Recipe, config: BeyondConfig, seed: int) -> dict[str, Any]:
    """``agent`` (trained by ``recipe``) on the balancing, controlled tilt and
    tilted balancing protocols of ``config``, with what it learned from."""
    imprint = recipe.imprint
    out: dict[str, Any] = {"config": recipe.to_dict()}
    out["balancing"] = _balancing(agent, _for_recipe(config.balancing, recipe), seed)
    out["balancing_long"] = _balancing(agent, _for_recipe(config.balancing_long, recipe), seed)
    tilt_config = replace(config.controlled_tilt, imprint=imprint, planning=recipe.reach_planning)
    tilt = controlled_tilt.run(agent, tilt_config, seed=seed).to_dict()
    out["controlled_tilt"] = tilt.pop("rows")
    out["controlled_tilt_details"] = tilt
    tilted_config = replace(config.tilted_balancing, imprint=imprint)
    tilted = tilted_balancing.run(agent, tilted_config, seed=seed).to_dict()
    out["tilted_balancing"] = tilted.pop("rows")
    out["tilted_balancing_details"] = tilted
    # After the experiments: learning during control adds what it learned from.
    out["training"] = training_record(agent)
    return out


def _ablation_row(name: str, balancing: dict[str, Any], env_steps: int) -> dict[str, Any]:
    return {
        "name": name,
        "balancing_success_rate": balancing["success_rate"],
        "balancing_mean_steps": balancing["mean_steps"],
        "cart_exits": balancing["cart_exits"],
        "env_steps": env_steps,
    }


#: The parts of the beyond section that depend on the seed and the
#: configuration only (each trains its own agents), in the order they run.
PARTS = ("improved", "value_planner", "ablation")


def parts(config: BeyondConfig) -> tuple[str, ...]:
    """The parts ``config`` runs (see :data:`PARTS`)."""
    out = ["improved"]
    if config.recipe.model_based and config.value_planner is not None:
        out.append("value_planner")
    if config.ablation:
        out.append("ablation")
    return tuple(out)


def run_part(
    part: str,
    config: BeyondConfig,
    *,
    seed: int,
    backend: Backend,
    progress: bool | None = None,
    log: Callable[[str], None] = print,
) -> Any:
    """One of :func:`parts`: the improved agent measured, the value-planner
    agent measured, or the ablation's rows. Depends on ``config`` and
    ``seed`` only, so that the parts can run in any order or process."""
    recipe = config.recipe
    if part == "improved":
        agent = train_agent(recipe, seed=seed, backend=backend, progress=progress)
        return measure(agent, recipe, config, seed)
    if part == "value_planner":
        baseline = config.value_planner
        if baseline is None:
            raise SapSomError("this configuration measures no value planner (value_planner=None)")
        log(f"beyond: {baseline.name!r} ...")
        trained = train_agent(baseline, seed=seed, backend=backend, progress=progress)
        return measure(trained, baseline, config, seed)
    if part == "ablation":
        rows = []
        for variant in ablations(recipe):
            log(f"beyond: ablation {variant.name!r} ...")
            trained = train_agent(variant, seed=seed, backend=backend, progress=progress)
            scored = _balancing(trained, _for_recipe(config.balancing, variant), seed)
            rows.append(_ablation_row(variant.name, scored, trained.env_steps))
        return rows
    raise SapSomError(f"unknown part {part!r}; choose from {PARTS}")


def assemble(
    done: dict[str, Any], faithful: SapSomAgent, config: BeyondConfig, *, seed: int
) -> dict[str, Any]:
    """The ``beyond`` result from the parts ``done`` and ``faithful`` (the
    paper's agent, measured here)."""
    out = dict(done["improved"])
    out["faithful"] = {
        "balancing": _balancing(faithful, config.balancing, seed),
        "balancing_long": _balancing(faithful, config.balancing_long, seed),
    }
    if "value_planner" in done:
        out["value_planner"] = done["value_planner"]
    out["ablation"] = list(done.get("ablation", []))
    if "ablation" in done and "value_planner" in done:
        value = done["value_planner"]
        name = value["config"]["name"]
        out["ablation"].append(
            _ablation_row(name, value["balancing"], value["training"]["env_steps"])
        )
        out["ablation"].append(
            _ablation_row(
                "the paper's recipe (the faithful agent)",
                out["faithful"]["balancing"],
                faithful.env_steps,
            )
        )
    return out


def run(
    faithful: SapSomAgent,
    config: BeyondConfig,
    *,
    seed: int,
    backend: Backend,
    progress: bool | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Trains the improved agent and measures it beside ``faithful`` (the
    paper's agent, already trained) and, for a model-based recipe, beside
    the value-planner recipe it replaces; see the module docstring. The
    parts run one after the other here (``sapsom reproduce`` runs them in
    worker processes)."""
    done = {
        part: run_part(part, config, seed=seed, backend=backend, progress=progress, log=log)
        for part in parts(config)
    }
    return assemble(done, faithful, config, seed=seed)
