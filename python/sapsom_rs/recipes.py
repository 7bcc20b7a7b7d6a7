"""Named agent configurations ("recipes"): the paper's, and the improved ones.

A recipe fixes everything an agent learns and plans with: the map, its
recognition metric, the exploration (the paper's random pushes, optionally
followed by goal babbling), the planner, how goals are given to it (imprinted
or raw) and whether learning stays on during control. :data:`PAPER` is the
paper's protocol, what ``sapsom reproduce`` measures first;
:data:`MODEL_PREDICTIVE` is this project's best configuration (LQR on the local
linear readout, from about 450 environment steps: README, "Results beyond the
paper"); :data:`IMPROVED` (also :data:`VALUE_PLANNER`) is the value planner on
the learned chain that it replaced; :func:`ablations` removes (or adds) one
ingredient at a time so a reader sees what each buys.

Why :data:`MODEL_PREDICTIVE` looks as it does (measured on seeds 20..29,
201..204 and 301..304, BENCHMARKS.md section 3 and TUNING.md section 2): LQR holds every goal it is
given from a local linear model learned on 5 + 15 episodes; the readout's ridge
of 1e-6 keeps the cart's terms of that model unbiased (with the default 1e-3 a
held tilt was given up on two of three seeds); the balance goal includes the
cart, or long runs drift off the track; a goal the episode ends at (the
controlled tilt) is best reached by the paper's one-step search on the same
readout, since LQR's cost-to-go prefers a pole that stays up.

Why :data:`IMPROVED` looks as it does (measured, BENCHMARKS.md section 3):

- **Recognition weights** ``(1e-4, 1e-4, 100, 1)`` on ``(x, x_dot, theta,
  theta_dot)``: CartPole's angular acceleration does not depend on the cart,
  so ``(theta, theta_dot)`` is Markov on its own; weighting theta 100 (its
  range is ten times smaller) puts both on one scale, and the near-zero cart
  weights keep the cart's drift from deciding which unit is recognised. With
  the paper's Euclidean metric the pole falls; with this one it does not.
- **Value planner** (expected discounted cost on the learned chain, discount
  0.95), **raw goals**: the one-step search and the path search barely use
  what the matrices know; imprinting replaces a goal by the codebook vector
  of its winner.
- **The mirror symmetry**: CartPole's dynamics are unchanged when every state
  component changes sign and the pushes swap, so each exploration episode is
  learned a second time, mirrored (no extra environment steps). A map and
  matrices learned from one-sided random episodes carry a small left/right
  bias; under balancing that bias is a steady mean tilt that pushes the cart
  off the track, and the mirror removes most of it.
- **Goal precision in the metric**: a goal's precision is read in the units
  the map recognises in (``Goal.in_metric``), so (0, 0, 1, 1) weighs theta
  100 times as the metric does. In raw units a theta error of 0.15 costs less
  than the theta_dot the pole needs to get there, so the planner prefers a
  still pole to the goal. The price: balancing for 2000 steps held in about a
  quarter of the episodes instead of about 60 % (the cart drifts off); the
  ablation's "goal precision in raw units" is that variant (BENCHMARKS.md,
  section 3, has both figures).
- Curious exploration, goal babbling and learning during control were
  measured and are *not* in the recipe: none helped on both sets of tuning
  seeds, or they made results more seed-dependent (the ablation shows them as
  additions).

The recipes' seeds are the run's seed: one seed fixes everything.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np

from sapsom_rs._core import Goal
from sapsom_rs.agent import Callback, SapSomAgent
from sapsom_rs.env import CARTPOLE_MIRROR, Backend, Planning, Symmetry

#: CartPole's balance goal (paper 4.3.1).
BALANCE_TARGET = (0.0, 0.0, 0.0, 0.0)
BALANCE_PRECISION = (0.0, 0.0, 1.0, 1.0)
#: Model-based planners that plan on the local linear readout.
MODEL_BASED_PLANNERS = ("lqr", "mpc")


@dataclass(frozen=True)
class Babbling:
    """Goal babbling after the random-push schedule (see
    :meth:`SapSomAgent.babble`): ``env_steps`` steps of control episodes,
    each towards the balance goal with probability ``balance_share`` and
    otherwise towards a raw goal ``(0, 0, theta, theta_dot)`` drawn uniformly
    from ``theta_range`` x ``theta_dot_range`` with precision (0, 0, 1, 1);
    ``epsilon`` of the actions random, episodes capped at ``max_steps``."""

    env_steps: int = 100_000
    epsilon: float = 0.1
    max_steps: int = 1000
    balance_share: float = 0.5
    theta_range: float = 0.2
    theta_dot_range: float = 2.0

    def goals(self, rng: np.random.Generator) -> Goal:
        """One episode's goal."""
        if rng.random() < self.balance_share:
            return Goal(BALANCE_TARGET, BALANCE_PRECISION, imprint=False)
        theta = rng.uniform(-self.theta_range, self.theta_range)
        theta_dot = rng.uniform(-self.theta_dot_range, self.theta_dot_range)
        return Goal((0.0, 0.0, theta, theta_dot), BALANCE_PRECISION, imprint=False)


@dataclass(frozen=True)
class Directed:
    """Exploration directed by the model after the random pushes (see
    :meth:`SapSomAgent.explore`): ``episodes`` exploration episodes on an
    explorer compiled anew for each (``SapSom.explorer`` with ``W_0 =
    support``), ``epsilon`` of the actions random. Measured on the swing-ups
    at equal environment steps (BENCHMARKS.md section 5): no task's recipe
    gains from it, so none has it."""

    episodes: int = 10
    support: float = 10.0
    epsilon: float = 0.2


@dataclass(frozen=True)
class Recipe:
    """Everything an agent learns and plans with (the paper's by default)."""

    name: str = "paper"
    rows: int = 16
    cols: int = 16
    #: ``lambda`` of the recognition metric; None is the paper's Euclidean one.
    recognition_weights: tuple[float, ...] | None = None
    pretrain_episodes: int = 1000
    train_episodes: int = 3000
    #: Probability that an action of joint learning is the curious one
    #: (``SapSom.curious_action``) instead of a random push; 0 is the paper's.
    curiosity: float = 0.0
    #: A reflection under which every exploration episode is learned twice.
    symmetry: Symmetry | None = None
    babbling: Babbling | None = None
    #: Episodes of directed exploration after the random pushes (before babbling).
    directed: Directed | None = None
    planning: Planning = field(default_factory=Planning)
    #: Whether goals are imprinted onto their winner's codebook vector (the paper's).
    imprint: bool = True
    #: Whether a goal's precision is read in the recognition metric
    #: (``Goal.in_metric``); the paper's raw units otherwise.
    goals_in_metric: bool = False
    #: Whether learning stays on while the agent controls.
    learn_during_control: bool = False
    #: Observation scaling (:class:`sapsom_rs.agent.SapSomAgent`'s ``scale``);
    #: None uses ``recognition_weights`` as they are.
    scale: Literal["auto"] | tuple[float, ...] | None = None
    #: The step cap of an exploration episode (None: until termination, the paper's).
    exploration_steps: int | None = None
    #: Mean number of steps a random exploration action is held (1: the paper's).
    hold: float = 1.0
    #: The adaptive neighbourhood width's scale ``sigma0`` (None: the paper's
    #: ``max(rows, cols) / 4``) and floor (the paper's 1.0).
    sigma0: float | None = None
    sigma_min: float = 1.0
    #: ``gamma`` of eq. 5 (the paper's 0.05).
    transition_learning_rate: float = 0.05
    #: Extra passes of joint learning over the explored episodes
    #: (:meth:`SapSomAgent.replay`: no environment steps; 0 is the paper's).
    replays: int = 0
    #: Whether the model learns where episodes end (``SapSom.ends``), which the
    #: value planner treats as absorbing.
    learn_termination: bool = False
    #: ``rho`` of the local linear readout's ridge (the model's default 1e-3).
    readout_ridge: float = 1e-3
    #: ``pi_g`` of the balance goal (the paper's (0, 0, 1, 1): the pole only;
    #: read in the metric where ``goals_in_metric`` is set).
    balance_precision: tuple[float, ...] = BALANCE_PRECISION
    #: The planner of goals the episode ends at (controlled tilt: the pole
    #: falls through the goal); None plans them with ``planning``.
    reach_planning: Planning | None = None
    #: Control episodes towards the task's goal that the model learns from
    #: after exploration (``SapSomAgent.control(..., learn=True)``), each of at
    #: most ``practice_steps`` decisions: the model refines itself where its
    #: own control takes it (no reward). 0: none (the paper's).
    practice_episodes: int = 0
    practice_steps: int = 200

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if self.recognition_weights is not None:
            d["recognition_weights"] = list(self.recognition_weights)
        d["balance_precision"] = list(self.balance_precision)
        return d

    @property
    def model_based(self) -> bool:
        """Whether the recipe plans on the local linear model (LQR or MPC)."""
        return self.planning.planner in MODEL_BASED_PLANNERS

    def scaled(self, *, pretrain_episodes: int, train_episodes: int) -> Recipe:
        """The same recipe with smaller budgets (quick runs), directed
        exploration, babbling and practice shrunk in proportion."""
        factor = train_episodes / self.train_episodes
        babbling = self.babbling
        if babbling is not None:
            babbling = replace(babbling, env_steps=max(1, round(babbling.env_steps * factor)))
        directed = self.directed
        if directed is not None:
            directed = replace(directed, episodes=max(1, round(directed.episodes * factor)))
        practice = self.practice_episodes and max(1, round(self.practice_episodes * factor))
        return replace(
            self,
            pretrain_episodes=pretrain_episodes,
            train_episodes=train_episodes,
            babbling=babbling,
            directed=directed,
            practice_episodes=practice,
        )


PAPER = Recipe()

#: The share of curious actions the ablation tries.
CURIOSITY = 0.25

IMPROVED = Recipe(
    name="improved",
    recognition_weights=(1e-4, 1e-4, 100.0, 1.0),
    symmetry=CARTPOLE_MIRROR,
    planning=Planning("value", discount=0.95),
    imprint=False,
    goals_in_metric=True,
)


MODEL_PREDICTIVE = Recipe(
    name="model-predictive",
    recognition_weights=(1e-4, 1e-4, 100.0, 1.0),
    pretrain_episodes=5,
    train_episodes=15,
    symmetry=CARTPOLE_MIRROR,
    planning=Planning("lqr"),
    reach_planning=Planning("search", horizon=1, readout="local_linear"),
    imprint=False,
    goals_in_metric=True,
    readout_ridge=1e-6,
    balance_precision=(1e4, 1e4, 1.0, 1.0),
)


#: The recipe the model-predictive one replaces (the value planner on the
#: chain, at its own budget of about 89k environment steps).
VALUE_PLANNER = replace(IMPROVED, name="value-planner recipe")


def ablations(recipe: Recipe = IMPROVED) -> list[Recipe]:
    """``recipe`` with each ingredient taken out (or, for those it does not
    use, put in) in turn: the planner, the recognition metric, the mirror
    symmetry, the units of goal precision, the two exploration remedies
    (curiosity, goal babbling), learning during control. A model-based
    recipe's ablation has, instead of the exploration remedies and learning
    during control, the model-predictive planner or LQR, the readout's default
    ridge and the paper's balance goal (the recipe it replaces,
    :data:`VALUE_PLANNER`, is measured beside it)."""
    if recipe.model_based:
        return _model_based_ablations(recipe)
    out = [
        replace(recipe, name="paper's search planner", planning=Planning()),
        replace(recipe, name="paper's Euclidean metric", recognition_weights=None),
        replace(
            recipe,
            name="without the mirror symmetry" if recipe.symmetry else "plus the mirror symmetry",
            symmetry=None if recipe.symmetry else CARTPOLE_MIRROR,
        ),
        replace(
            recipe,
            name="goal precision in raw units"
            if recipe.goals_in_metric
            else "plus goal precision in the metric",
            goals_in_metric=not recipe.goals_in_metric,
        ),
    ]
    if recipe.curiosity == 0.0:
        out.append(replace(recipe, name="plus curious exploration", curiosity=CURIOSITY))
    else:
        out.append(replace(recipe, name="random pushes only", curiosity=0.0))
    if recipe.babbling is None:
        out.append(replace(recipe, name="plus goal babbling", babbling=Babbling()))
    else:
        out.append(replace(recipe, name="without goal babbling", babbling=None))
    out.append(
        replace(
            recipe,
            name=("without" if recipe.learn_during_control else "plus")
            + " learning during control",
            learn_during_control=not recipe.learn_during_control,
        )
    )
    return out


def _model_based_ablations(recipe: Recipe) -> list[Recipe]:
    other = Planning("mpc") if recipe.planning.planner == "lqr" else Planning("lqr")
    return [
        replace(recipe, name=f"{other.planner} planner", planning=other),
        replace(recipe, name="value planner on the same data", planning=IMPROVED.planning),
        replace(recipe, name="paper's Euclidean metric", recognition_weights=None),
        replace(
            recipe,
            name="without the mirror symmetry",
            symmetry=None if recipe.symmetry else CARTPOLE_MIRROR,
        ),
        replace(recipe, name="readout ridge 1e-3", readout_ridge=1e-3),
        replace(
            recipe,
            name="paper's balance goal (the pole only)",
            balance_precision=BALANCE_PRECISION,
        ),
    ]


def train_agent(
    recipe: Recipe,
    *,
    seed: int,
    backend: Backend = "gymnasium",
    progress: bool | None = None,
    callback: Callback | None = None,
    **environment: Any,
) -> SapSomAgent:
    """An agent trained by ``recipe``: the paper's pretraining and joint
    learning on exploration episodes (random or curious actions, each also
    learned mirrored when the recipe has a symmetry), then goal babbling and
    replays if the recipe has them. ``environment`` takes the agent's ``env_id``, ``env``,
    ``actions`` and ``action_repeat`` (default: CartPole-v1)."""
    hyperparameters: dict[str, Any] = {"readout_ridge": recipe.readout_ridge}
    if recipe.recognition_weights is not None:
        hyperparameters["recognition_weights"] = list(recipe.recognition_weights)
    agent = SapSomAgent(
        rows=recipe.rows,
        cols=recipe.cols,
        seed=seed,
        backend=backend,
        progress=progress,
        planning=recipe.planning,
        learn_during_control=recipe.learn_during_control,
        symmetry=recipe.symmetry,
        goals_in_metric=recipe.goals_in_metric,
        scale=recipe.scale,
        exploration_steps=recipe.exploration_steps,
        hold=recipe.hold,
        sigma0=recipe.sigma0,
        sigma_min=recipe.sigma_min,
        transition_learning_rate=recipe.transition_learning_rate,
        learn_termination=recipe.learn_termination,
        **environment,
        **hyperparameters,
    )
    agent.pretrain(recipe.pretrain_episodes, callback=callback)
    agent.learn(recipe.train_episodes, curiosity=recipe.curiosity, callback=callback)
    if recipe.directed is not None:
        d = recipe.directed
        agent.explore(d.episodes, support=d.support, epsilon=d.epsilon, callback=callback)
    if recipe.babbling is not None:
        b = recipe.babbling
        agent.babble(b.env_steps, b.goals, epsilon=b.epsilon, max_steps=b.max_steps)
    if recipe.replays:
        agent.replay(recipe.replays, callback=callback)
    return agent
