"""Tasks: what ``sapsom solve`` trains for and how it scores.

A :class:`Task` names a gymnasium environment, the goal shown to the agent
(a target and a precision in the environment's own units: the planner's cost
is ``c(s) = sum_i precision_i (w_s,i - target_i)^2``), the observation's
components as the environment names them (for the figures and reports), the
action discretization of a ``Box`` action space, the action repeat, the
evaluation step cap, the :class:`~sapsom_rs.recipes.Recipe` the agent learns
by (its exploration budget) and a success test. The success test and the
environment's reward only *score* evaluation episodes; nothing the agent
learns sees either.

>>> from sapsom_rs import tasks
>>> sorted(tasks.TASKS)  # doctest: +NORMALIZE_WHITESPACE
['Acrobot-v1', 'CartPole-v1', 'InvertedDoublePendulum-v5', 'InvertedPendulum-v5',
 'LunarLander-v3', 'MountainCar-v0', 'MountainCarContinuous-v0', 'Pendulum-v1',
 'Reacher-v5', 'dm_control/cartpole-swingup-v0']
>>> tasks.get("MountainCar-v0").max_steps
200

Users add their own with :func:`register` (an environment registered with
gymnasium, or one ``gymnasium.make`` finds by its entry point).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Goal, SapSomError
from sapsom_rs.env import Episode, GymnasiumEnvironment, Observation, Planning
from sapsom_rs.recipes import IMPROVED, MODEL_PREDICTIVE, Recipe
from sapsom_rs.tasks.states import (
    acrobot_state,
    cartpole_swingup_state,
    double_pendulum_state,
    lander_flight_state,
    observed_state,
    pendulum_state,
    reacher_goal,
    reacher_joints,
)

__all__ = [
    "BALANCING",
    "CAR_SWING_UP",
    "DOUBLE_BALANCING",
    "GENERIC",
    "LANDING",
    "POLE_SWING_UP",
    "REACHING",
    "SWING_UP",
    "SWING_UP_ACROBOT",
    "SWING_UP_MOUNTAIN_CAR",
    "SWING_UP_PENDULUM",
    "TASKS",
    "GoalOf",
    "Reference",
    "Task",
    "get",
    "lands",
    "pole_upright_at_end",
    "reaches",
    "register",
    "survives",
    "terminates",
    "upright_at_end",
]

#: Decides from an evaluation episode (observations, actions, the
#: environment's rewards, termination) whether the task was solved.
SuccessTest = Callable[[Episode], bool]
#: An episode's target from its first observation: as the environment gives it
#: and as the model sees it (its state).
GoalOf = Callable[[npt.NDArray[np.float32], npt.NDArray[np.float32]], Sequence[float]]


def survives(episode: Episode) -> bool:
    """Success for balancing tasks: the episode was not terminated (it ran
    to the time limit)."""
    return not episode.terminated


def terminates(episode: Episode) -> bool:
    """Success for reaching tasks: the environment ended the episode
    (MountainCar's flag, Acrobot's line)."""
    return episode.terminated


def upright_at_end(
    episode: Episode, *, share: float = 0.25, cos_theta: float = 0.9, component: int = 0
) -> bool:
    """Pendulum's success: over the last ``share`` of the episode every
    observation has ``cos(theta) >= cos_theta`` (swung up and held), where
    ``cos(theta)`` is the state's component ``component``."""
    k = max(1, round(share * (len(episode.states) - 1)))
    return bool(np.all(episode.states[-k:, component] >= cos_theta))


def pole_upright_at_end(episode: Episode) -> bool:
    """dm_control cartpole's success: :func:`upright_at_end` on the pole's
    ``cos(theta)``, the state's component 1."""
    return upright_at_end(episode, component=1)


def reaches(episode: Episode, *, within: float = 0.02) -> bool:
    """Reacher's success: the episode's last reward (minus the fingertip's
    distance to the target, minus the squared torques) is above ``-within``:
    the fingertip ends within ``within`` metres of the target, near rest."""
    return episode.rewards is not None and bool(episode.rewards[-1] > -within)


def lands(episode: Episode) -> bool:
    """LunarLander's success: the episode ended with the lander at rest, the
    last reward holding the landing's +100 (a crash's holds -100)."""
    return episode.terminated and episode.rewards is not None and bool(episode.rewards[-1] > 50.0)


@dataclass(frozen=True)
class Reference:
    """A reward-trained agent's published figure beside ours (mean episode
    return, its spread, and the environment steps it was trained for)."""

    agent: str
    mean_return: float
    std_return: float | None
    env_steps: int
    source: str = "rl-baselines3-zoo benchmark.md"


@dataclass(frozen=True)
class Task:
    """One environment and goal ``sapsom solve`` trains for (see the module)."""

    env_id: str
    target: tuple[float, ...]
    precision: tuple[float, ...]
    #: Evaluation episodes end here (environment steps: gymnasium's TimeLimit).
    max_steps: int
    success: SuccessTest
    recipe: Recipe
    description: str = ""
    #: The observation's components as the environment names them (the axes of
    #: ``sapsom solve``'s figures, the goal in its report); empty: ``u[0]``, ``u[1]``, ...
    observation_names: tuple[str, ...] = ()
    #: The environment action of each model action (``Box`` action spaces:
    #: one number each, or one vector each for a space of several components).
    actions: tuple[float, ...] | tuple[tuple[float, ...], ...] | None = None
    #: What each action of a ``Discrete`` action space stands for, one number
    #: each (MountainCar's push and Acrobot's torque: -1, 0, 1): the model
    #: learns them as its action values, and with them the readout that takes
    #: the action as an input (:class:`sapsom_rs.PlannerSpec`'s
    #: ``action_input``). None: the actions are labels (a ``Box`` space's
    #: actions are their own values).
    action_values: tuple[float, ...] | None = None
    #: Environment steps each model action is held for.
    action_repeat: int = 1
    #: The model's state for an environment observation (a feature map; the
    #: target, precision and observation names are in its components); None:
    #: the observation as it is.
    observation: Observation | None = None
    #: The target of an episode whose goal the environment draws at its reset
    #: (Reacher's): from the first observation as the environment gives it
    #: and the state the model sees. None: ``target`` for every episode.
    goal_of: GoalOf | None = None
    #: What an episode's end costs the goal (:class:`sapsom_rs.Goal`'s
    #: ``at_end``): ``"stop"`` for goals that ending reaches.
    at_end: Literal["stay", "stop"] = "stay"
    #: ``(pretrain episodes, train episodes)`` of the quick run (CI, ``--quick``).
    quick: tuple[int, int] = (20, 40)
    #: Evaluation episodes of ``sapsom solve`` when none are given (fewer for
    #: an environment slow to step).
    evaluation_episodes: int = 100
    #: The environment's state for an observation (to render imagined
    #: observations: ``env.unwrapped.state = state_of(u)``); None: not renderable.
    state_of: Callable[[npt.NDArray[np.float32]], npt.NDArray[np.float64]] | None = None
    #: Published figures of reward-trained agents, for the report.
    references: tuple[Reference, ...] = field(default_factory=tuple)
    #: The mean return and success rate the task is judged against (reported, not learned).
    target_return: float | None = None
    target_success: float | None = None

    def goal(
        self,
        given: npt.NDArray[np.float32] | None = None,
        state: npt.NDArray[np.float32] | None = None,
    ) -> Goal:
        """The goal shown to the agent (raw: not imprinted); for a task with
        :attr:`goal_of`, the goal of the episode whose first observation is
        ``given`` (the environment's) and ``state`` (the model's), which a
        task of one goal ignores."""
        target = list(self.target)
        if self.goal_of is not None:
            if given is None or state is None:
                raise SapSomError(
                    f"{self.env_id} draws its goal each episode: give its first observation"
                )
            target = [float(t) for t in self.goal_of(given, state)]
            if len(target) != len(self.target):
                raise SapSomError(
                    f"{self.env_id}: goal_of gave {len(target)} components, not {len(self.target)}"
                )
        return Goal(target, list(self.precision), imprint=False, at_end=self.at_end)

    def environment(
        self, *, max_steps: int | None = None, render: bool = False
    ) -> GymnasiumEnvironment:
        """The task's environment behind the loops' verbs (with the time
        limit ``max_steps`` when given)."""
        return GymnasiumEnvironment(
            self.env_id,
            actions=self.actions,
            action_repeat=self.action_repeat,
            max_steps=max_steps,
            render=render,
            observation=self.observation,
        )

    def component_names(self) -> tuple[str, ...]:
        """The name of each observation component (``u[i]`` where the task gives none)."""
        return self.observation_names or tuple(f"u[{i}]" for i in range(len(self.target)))

    def quick_recipe(self) -> Recipe:
        """The recipe with the quick budgets."""
        return self.recipe.scaled(pretrain_episodes=self.quick[0], train_episodes=self.quick[1])

    def __post_init__(self) -> None:
        if len(self.target) != len(self.precision):
            raise SapSomError(
                f"{self.env_id}: the target has {len(self.target)} components, the precision "
                f"{len(self.precision)}"
            )
        if self.observation_names and len(self.observation_names) != len(self.target):
            raise SapSomError(
                f"{self.env_id}: {len(self.observation_names)} observation names for "
                f"{len(self.target)} components"
            )
        if self.max_steps < 1 or self.action_repeat < 1 or self.evaluation_episodes < 1:
            raise SapSomError(
                f"{self.env_id}: max_steps, action_repeat and evaluation_episodes must be >= 1"
            )
        if self.action_values is not None and self.actions is not None:
            raise SapSomError(
                f"{self.env_id}: action_values name what a Discrete space's actions stand for; "
                "a Box space's actions are their own values"
            )

    def model_options(self) -> dict[str, Any]:
        """The model's keywords the task fixes: its action values, where it
        names them."""
        if self.action_values is None:
            return {}
        return {"action_values": [[v] for v in self.action_values]}


#: The registered tasks by environment id.
TASKS: dict[str, Task] = {}


def register(task: Task, *, overwrite: bool = False) -> Task:
    """Adds ``task`` under its environment id (an existing entry only with
    ``overwrite``)."""
    if task.env_id in TASKS and not overwrite:
        raise SapSomError(f"a task for {task.env_id!r} is registered (overwrite=True replaces it)")
    TASKS[task.env_id] = task
    return task


def get(env_id: str) -> Task:
    """The task registered for ``env_id``."""
    try:
        return TASKS[env_id]
    except KeyError:
        known = ", ".join(sorted(TASKS))
        raise SapSomError(f"no task is registered for {env_id!r}; known: {known}") from None


#: The recipe of the tasks beyond CartPole (tuned on seeds 100..109 and
#: 200..209 only; BENCHMARKS.md section 5): observations scaled to unit spread,
#: random exploration with actions held for a mean of 4 decisions, a sharp
#: neighbourhood (``sigma0 = 1``, ``sigma_min = 0.3``: the paper's floor of 1
#: blurs the density over neighbours, and the learned chain then diffuses
#: instead of carrying momentum), a faster transition rate (0.2) and two
#: replays of the explored episodes (the uniform start of ``T_a`` would
#: otherwise leave every column a share of jumps to any unit), learned ends,
#: and the value planner with raw goals read in the metric. Budgets, map size
#: and action repeat are per task.
GENERIC = replace(
    IMPROVED,
    name="generic",
    recognition_weights=None,
    symmetry=None,
    scale="auto",
    hold=4.0,
    sigma0=1.0,
    sigma_min=0.3,
    transition_learning_rate=0.2,
    replays=2,
    learn_termination=True,
    planning=Planning("value", discount=0.99),
)

#: The swing-up recipes: :data:`GENERIC`'s exploration, the raw goal (not
#: read in the metric), and the value planner on a chain synthesised from the
#: local linear readouts (:class:`sapsom_rs.PlannerSpec`'s ``chain="readout"``):
#: every unit's codebook vector and draws from its data stepped by the readout
#: under each action, held ``hold`` steps and on until the state leaves its
#: unit (at most ``max_hold``). The counted chain needs every column visited
#: many times; the readouts pool each unit's data, so the chain is known from a
#: fifth to a seventh of the steps. Tuned on seeds 100..109 only
#: (BENCHMARKS.md section 5, TUNING.md section 3: the swing-ups).
SWING_UP = replace(
    GENERIC,
    goals_in_metric=False,
    planning=Planning("value", discount=0.99, chain="readout", hold=1, max_hold=4, samples=32),
)

#: MountainCar-v0: 40 exploration episodes of at most 250 decisions on a
#: 24 x 24 map (about 22,000 environment steps; the flag ends an episode early),
#: planned on the point chain (``chain="points"``, 64 points per unit, each
#: landing valued from its 32 nearest points): a chain of units has one value
#: and one action per cell, and the point chain reads the car's time to the
#: flag at the points' resolution instead. Every step before the flag costs 20 on top of
#: the goal distance (``step_cost=20``): the distance alone fades near the
#: flag, where the plan then hurries less, and with the points' resolution
#: the time to the flag is what is left to minimise. The chain steps by the
#: readout that takes the push as an input (``action_input``: one fit per unit
#: on all its data, where each push's own fit sees a third of it; the task
#: names the pushes -1, 0, 1).
SWING_UP_MOUNTAIN_CAR = replace(
    SWING_UP,
    name="mountain car",
    rows=24,
    cols=24,
    pretrain_episodes=10,
    train_episodes=30,
    exploration_steps=250,
    planning=replace(
        SWING_UP.planning,
        chain="points",
        samples=64,
        neighbours=32,
        step_cost=20.0,
        action_input=True,
    ),
)

#: Acrobot-v1: 60 exploration episodes on a 16 x 16 map, discount 0.998, and
#: the chain from 256 points per unit: a unit's cell spans much of the 4-d
#: state, and its action is the better chosen the more of its states it
#: steps (with 32 points, 20 x 20 did best: larger cells were chosen worse);
#: each decision from the action values of the 64 units nearest the state;
#: the chain steps by the readout that takes the torque as an input
#: (``action_input``, as MountainCar's), in its density form (each step the
#: units' predictions averaged under the state's recognition density).
#: Every step before the tip crosses the line costs 1,000 on top of the goal
#: distance (at most 8; ``step_cost=1000``): the plan is the shortest way to
#: the end on the model, what the task's reward counts.
SWING_UP_ACROBOT = replace(
    SWING_UP,
    name="acrobot",
    rows=16,
    cols=16,
    pretrain_episodes=10,
    train_episodes=50,
    exploration_steps=250,
    transition_learning_rate=0.1,
    planning=replace(
        SWING_UP.planning,
        discount=0.998,
        samples=256,
        neighbours=64,
        step_cost=1000.0,
        action_input=True,
        readout="local_linear_density",
    ),
)

#: Pendulum-v1: 100 exploration episodes of 100 environment steps (the
#: task acts on every step) on a 22 x 22 map, two replays, and the value
#: planner on the point chain (``chain="points"``): 64 points per unit, each
#: followed 2 steps under each torque, the values at the points themselves
#: (a unit's cell is too coarse to time a swing or to balance on).
SWING_UP_PENDULUM = replace(
    SWING_UP,
    name="pendulum",
    rows=22,
    cols=22,
    pretrain_episodes=20,
    train_episodes=80,
    exploration_steps=100,
    replays=2,
    planning=Planning("value", discount=0.99, chain="points", samples=64),
)

register(
    Task(
        env_id="CartPole-v1",
        target=(0.0, 0.0, 0.0, 0.0),
        precision=MODEL_PREDICTIVE.balance_precision,
        max_steps=500,
        success=survives,
        recipe=MODEL_PREDICTIVE,
        description="balance the pole for 500 steps, the cart centred (model-predictive recipe)",
        observation_names=("x", "x_dot", "theta", "theta_dot"),
        state_of=observed_state,
        references=(Reference("every zoo algorithm", 500.0, 0.0, 50_000),),
        target_return=475.0,
    )
)
register(
    Task(
        env_id="MountainCar-v0",
        target=(0.5, 0.0),
        precision=(1.0, 0.0),
        max_steps=200,
        success=terminates,
        recipe=SWING_UP_MOUNTAIN_CAR,
        action_values=(-1.0, 0.0, 1.0),
        action_repeat=4,
        at_end="stop",
        description="reach the flag (position 0.5) within 200 steps",
        observation_names=("position", "velocity"),
        state_of=observed_state,
        quick=(4, 8),
        references=(
            Reference("DQN", -100.8, 9.9, 120_000),
            Reference("PPO", -110.4, 19.5, 1_000_000),
        ),
        target_return=-120.0,
        target_success=0.9,
    )
)
register(
    Task(
        env_id="Acrobot-v1",
        target=(-1.0, 0.0, 1.0, 0.0, 0.0, 0.0),
        precision=(1.0, 0.0, 1.0, 0.0, 0.0, 0.0),
        max_steps=500,
        success=terminates,
        recipe=SWING_UP_ACROBOT,
        action_values=(-1.0, 0.0, 1.0),
        action_repeat=2,
        at_end="stop",
        description="swing the tip above the line within 500 steps",
        observation_names=(
            "cos(theta1)",
            "sin(theta1)",
            "cos(theta2)",
            "sin(theta2)",
            "theta1_dot",
            "theta2_dot",
        ),
        state_of=acrobot_state,
        quick=(4, 8),
        references=(
            Reference("DQN", -76.6, 11.8, 100_000),
            Reference("PPO", -73.5, 18.2, 1_000_000),
        ),
        target_return=-100.0,
        target_success=0.9,
    )
)
#: The recipe of the MuJoCo balancing tasks: :data:`GENERIC`'s map and
#: exploration on a 10 x 10 map, controlled by LQR on the readout that takes the
#: action as an input (the planned force itself, clipped to the action space).
#: Tuned on seeds 0..9 and 100..109 only (BENCHMARKS.md section 5, TUNING.md section 3): 60 training
#: episodes left the goal's unit too few samples on 2 of 20 seeds, 120 none.
BALANCING = replace(
    GENERIC,
    name="balancing",
    rows=10,
    cols=10,
    pretrain_episodes=20,
    train_episodes=120,
    exploration_steps=1000,
    replays=1,
    planning=Planning("lqr", continuous=True),
)

register(
    Task(
        env_id="InvertedPendulum-v5",
        target=(0.0, 0.0, 0.0, 0.0),
        precision=(0.1, 1.0, 0.01, 0.01),
        max_steps=1000,
        success=survives,
        recipe=BALANCING,
        description="balance the pole for 1000 steps, forces -3, 0, 3 as action values "
        "(MuJoCo; the tasks extra)",
        observation_names=("x", "theta", "x_dot", "theta_dot"),
        actions=(-3.0, 0.0, 3.0),
        quick=(4, 8),
        target_return=950.0,
        target_success=0.95,
    )
)


#: The recipe of InvertedDoublePendulum-v5: :data:`BALANCING`'s on a 16 x 16
#: map, 1,050 exploration episodes of pushes of +-0.3 (a full push tips both
#: links over within about 5 steps, leaving too few samples near upright),
#: then 20 practice episodes of its own control learned from; LQR on the
#: readout on ``(u, v)`` clamped to the whole action space, action cost 10
#: (the task weighs the velocities 0.1). Tuned on seeds 100..109 only
#: (BENCHMARKS.md section 5, TUNING.md section 3).
DOUBLE_BALANCING = replace(
    BALANCING,
    name="double balancing",
    rows=16,
    cols=16,
    pretrain_episodes=50,
    train_episodes=1000,
    hold=1.0,
    practice_episodes=20,
    planning=Planning("lqr", continuous=True, action_cost=10.0),
)

register(
    Task(
        env_id="InvertedDoublePendulum-v5",
        target=(0.0,) * 6,
        precision=(0.1, 1.0, 1.0, 0.1, 0.1, 0.1),
        max_steps=1000,
        success=survives,
        recipe=DOUBLE_BALANCING,
        description="balance both links for 1000 steps, pushes -0.3, 0, 0.3 as action values "
        "(MuJoCo; the tasks extra)",
        observation_names=("x", "theta1", "theta2", "x_dot", "theta1_dot", "theta2_dot"),
        actions=(-0.3, 0.0, 0.3),
        observation=double_pendulum_state,
        quick=(4, 8),
        target_return=9000.0,
        target_success=0.95,
    )
)

#: The recipe of Reacher-v5: :data:`GENERIC`'s map and exploration on a
#: 4 x 4 map (the arm's joint dynamics are nearly linear: a few units
#: suffice), 40 episodes of held torques of +-0.1 per joint (larger pushes
#: spin the arm into its elbow's limits), and LQR on the readout on
#: ``(u, v)`` clamped to the whole action space, its action cost weighed as
#: the reward's squared torques. Tuned on seeds 100..104 only (BENCHMARKS.md
#: section 5, TUNING.md section 3).
REACHING = replace(
    GENERIC,
    name="reaching",
    rows=4,
    cols=4,
    pretrain_episodes=10,
    train_episodes=30,
    exploration_steps=50,
    replays=1,
    learn_termination=False,
    planning=Planning("lqr", continuous=True, discount=0.99, action_cost=10.0),
)

register(
    Task(
        env_id="Reacher-v5",
        target=(0.0, 0.0, 0.0, 0.0),
        precision=(1.0, 1.0, 0.003, 0.003),
        max_steps=50,
        success=reaches,
        recipe=REACHING,
        description="bring the fingertip to the target the environment draws each episode "
        "(its joint angles by the arm's inverse kinematics), torques +-0.1 per joint as "
        "action values (MuJoCo; the tasks extra)",
        observation_names=("q1", "q2", "q1_dot", "q2_dot"),
        actions=tuple((a, b) for a in (-0.1, 0.0, 0.1) for b in (-0.1, 0.0, 0.1)),
        observation=reacher_joints,
        goal_of=reacher_goal,
        quick=(4, 8),
        target_return=-5.0,
        target_success=0.9,
    )
)
register(
    Task(
        env_id="Pendulum-v1",
        target=(1.0, 0.0, 0.0),
        precision=(1.0, 1.0, 0.1),
        max_steps=200,
        success=upright_at_end,
        recipe=SWING_UP_PENDULUM,
        description="swing up and hold upright, torques -2, 0, 2",
        observation_names=("cos(theta)", "sin(theta)", "theta_dot"),
        state_of=pendulum_state,
        actions=(-2.0, 0.0, 2.0),
        quick=(4, 8),
        references=(Reference("SAC (continuous torques)", -157.0, 89.0, 20_000),),
        target_return=-250.0,
    )
)


#: The recipe of LunarLander-v3: a 4 x 4 map recognising the angle alone (in
#: flight the engines' effect depends on the angle only, so units cut along
#: position or velocity leave each local fit fewer samples for nothing), 800
#: exploration episodes of held random engines capped at 50 steps (before
#: the first touchdown: impacts would enter the flight fits), and the
#: discrete LQR of the model-predictive recipe, discount 0.95, on the local
#: linear readouts, the goal's precision in raw units (the metric weighs
#: four components 0). Tuned on seeds 100..109 only (BENCHMARKS.md section 5).
LANDING = replace(
    GENERIC,
    name="landing",
    rows=4,
    cols=4,
    pretrain_episodes=100,
    train_episodes=700,
    exploration_steps=50,
    scale=(0.0, 0.0, 0.0, 0.0, 0.9, 0.0),
    goals_in_metric=False,
    planning=Planning("lqr", discount=0.95),
)

register(
    Task(
        env_id="LunarLander-v3",
        # The pad, with the height's target half a unit below it: the model
        # learned no contact (exploration stops before touchdown), and with a
        # target at the pad's height it hovers just above it.
        target=(0.0, -0.5, 0.0, 0.0, 0.0, 0.0),
        precision=(3.0, 1.0, 1.0, 1.0, 1.0, 1.0),
        max_steps=1000,
        success=lands,
        recipe=LANDING,
        description="land on the pad and come to rest, legs down (Box2D; the tasks extra)",
        observation_names=("x", "y", "vx", "vy", "angle", "angular_velocity"),
        observation=lander_flight_state,
        at_end="stop",
        quick=(4, 8),
        references=(Reference("DQN (LunarLander-v2)", 154.4, 79.2, 100_000),),
        target_return=200.0,
        target_success=0.9,
    )
)


#: The recipe of MountainCarContinuous-v0: :data:`GENERIC`'s map and
#: exploration on a 16 x 16 map, 50 episodes of at most 100 held pushes
#: (about 13,000 environment steps), and the value planner on the chain synthesised from the local
#: linear readout (each unit's points held 2 to 8 readout steps), the flag's
#: units absorbing (learned ends). The counted chain on the same model never
#: reaches the flag (return -59 on seed 100). Tuned on seeds 100..109 only.
CAR_SWING_UP = replace(
    GENERIC,
    name="continuous mountain car",
    rows=16,
    cols=16,
    pretrain_episodes=10,
    train_episodes=40,
    exploration_steps=100,
    planning=Planning("value", discount=0.99, chain="readout", hold=2, max_hold=8, samples=16),
)

register(
    Task(
        env_id="MountainCarContinuous-v0",
        target=(0.45, 0.0),
        precision=(1.0, 0.0),
        max_steps=999,
        success=terminates,
        recipe=CAR_SWING_UP,
        action_repeat=4,
        at_end="stop",
        description="reach the flag (position 0.45) within 999 steps, forces -1, 0, 1 "
        "(the reward: +100 at the flag, minus 0.1 per step of the squared force)",
        observation_names=("position", "velocity"),
        actions=(-1.0, 0.0, 1.0),
        state_of=observed_state,
        quick=(2, 4),
        references=(Reference("SAC", 94.7, None, 50_000),),
        target_return=90.0,
        target_success=0.95,
    )
)

#: The recipe of dm_control's cartpole swing-up: :data:`GENERIC`'s map and
#: exploration on a 24 x 24 map, 30 episodes of 250 held pushes (the 30,000
#: environment steps of the budget), and the value planner on the point chain
#: (``chain="points"``, 64 points per unit held 2 to 8 readout steps, each
#: landing valued from its 16 nearest points), and the goal held by
#: continuous LQR where its region on the model holds (``rest_pool=0.1``:
#: :class:`sapsom_rs.hold.RestHold`, LQR on one fit pooled over the units
#: nearest upright that hold a tenth of the data; its action cost 0.3). Tuned on seeds 100..109
#: only: random pushes rarely bring the pole to rest upright, so the map has
#: few upright units, and the goal's own unit alone gives LQR a gain that
#: changes from seed to seed.
POLE_SWING_UP = replace(
    GENERIC,
    name="cartpole swing-up",
    rows=24,
    cols=24,
    pretrain_episodes=6,
    train_episodes=24,
    exploration_steps=250,
    learn_termination=False,
    planning=Planning(
        "value",
        discount=0.99,
        chain="points",
        hold=2,
        max_hold=8,
        samples=64,
        rest_pool=0.1,
        action_cost=0.3,
    ),
)

register(
    Task(
        env_id="dm_control/cartpole-swingup-v0",
        target=(0.0, 1.0, 0.0, 0.0, 0.0),
        # Upright and at rest: the pole's angular velocity counts as much as
        # its angle, so that the chain brings the pole up slowly enough for
        # LQR to catch it (with 0.01 there, tuning seeds 100..109: 510.8).
        precision=(0.1, 1.0, 1.0, 0.01, 1.0),
        max_steps=1000,
        success=pole_upright_at_end,
        recipe=POLE_SWING_UP,
        action_repeat=4,
        description="swing the pole up and hold it upright, the cart centred, for 1000 "
        "steps, forces -1, 0, 1 and, where LQR holds the pole, any force in [-1, 1] "
        "(dm_control through shimmy; the tasks extra)",
        observation_names=("x", "cos(theta)", "sin(theta)", "x_dot", "theta_dot"),
        actions=(-1.0, 0.0, 1.0),
        observation=cartpole_swingup_state,
        quick=(1, 2),
        # A step of dm_control's physics costs 0.5 to 2.4 ms here: with ten
        # episodes of 1000 steps `sapsom solve` took 33 s (seed 10), with
        # 100 up to 115 s.
        evaluation_episodes=10,
        target_return=800.0,
    )
)
