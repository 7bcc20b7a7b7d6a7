"""Beyond the paper: the improved recipe on the paper's control experiments,
beside the faithful agent, with an ablation.

On the same seed and backend as the reproduction, :func:`run` trains an agent
by :data:`sapsom_rs.recipes.IMPROVED` and measures

- ``balancing``: the paper's balance goal at gymnasium's CartPole-v1 cap of
  500 steps, 100 episodes; ``balancing_long``: the same at 2000 steps, where
  the cart has to stay on the track (``cart_exits`` counts those that did not);
- ``controlled_tilt`` and ``tilted_balancing``: the paper's protocols, rows
  with the same keys as the faithful ones;
- ``faithful``: the paper's agent (the reproduction's) at 500 and 2000 steps;
- ``ablation``: the recipe with each ingredient taken out, or put in, in turn
  (see :func:`sapsom_rs.recipes.ablations`), each trained anew on the same
  seed and scored on balancing at 500 steps.

The result is the ``beyond`` key of ``results.json``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import Backend
from sapsom_rs.experiments import balancing, controlled_tilt, tilted_balancing
from sapsom_rs.experiments.balancing import BalancingConfig
from sapsom_rs.experiments.controlled_tilt import ControlledTiltConfig
from sapsom_rs.experiments.tilted_balancing import TiltedBalancingConfig
from sapsom_rs.recipes import IMPROVED, Recipe, ablations, train_agent


@dataclass(frozen=True)
class BeyondConfig:
    """The improved recipe and the protocols it is measured on."""

    recipe: Recipe = IMPROVED
    balancing: BalancingConfig = field(default_factory=lambda: BalancingConfig(max_steps=500))
    balancing_long: BalancingConfig = field(default_factory=lambda: BalancingConfig(max_steps=2000))
    controlled_tilt: ControlledTiltConfig = field(default_factory=ControlledTiltConfig)
    tilted_balancing: TiltedBalancingConfig = field(default_factory=TiltedBalancingConfig)
    ablation: bool = True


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
    paper's agent, already trained); see the module docstring."""
    recipe = config.recipe
    agent = train_agent(recipe, seed=seed, backend=backend, progress=progress)
    imprint = recipe.imprint
    out: dict[str, Any] = {"config": recipe.to_dict()}
    out["balancing"] = _balancing(agent, replace(config.balancing, imprint=imprint), seed)
    out["balancing_long"] = _balancing(agent, replace(config.balancing_long, imprint=imprint), seed)
    tilt = controlled_tilt.run(agent, replace(config.controlled_tilt, imprint=imprint), seed=seed)
    tilt_dict = tilt.to_dict()
    out["controlled_tilt"] = tilt_dict.pop("rows")
    out["controlled_tilt_details"] = tilt_dict
    tilted_config = replace(config.tilted_balancing, imprint=imprint)
    tilted = tilted_balancing.run(agent, tilted_config, seed=seed).to_dict()
    out["tilted_balancing"] = tilted.pop("rows")
    out["tilted_balancing_details"] = tilted
    # After the experiments: learning during control adds what it learned from.
    out["training"] = training_record(agent)
    out["faithful"] = {
        "balancing": _balancing(faithful, config.balancing, seed),
        "balancing_long": _balancing(faithful, config.balancing_long, seed),
    }
    out["ablation"] = []
    if config.ablation:
        for variant in ablations(recipe):
            log(f"beyond: ablation {variant.name!r} ...")
            trained = train_agent(variant, seed=seed, backend=backend, progress=progress)
            scored = _balancing(trained, replace(config.balancing, imprint=variant.imprint), seed)
            out["ablation"].append(
                {
                    "name": variant.name,
                    "balancing_success_rate": scored["success_rate"],
                    "balancing_mean_steps": scored["mean_steps"],
                    "cart_exits": scored["cart_exits"],
                    "env_steps": trained.env_steps,
                }
            )
    return out
