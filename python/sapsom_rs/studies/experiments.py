"""What a study can run: a registry of experiments, one entry each.

An :class:`Experiment` names a per-seed function and the metrics read from
its results. :data:`EXPERIMENTS` holds

- ``reproduce``: the paper's experiments on one seed, as ``sapsom reproduce``
  runs them before its beyond-the-paper section (training with the paper's
  schedule, intuitive physics, virtual episodes, Table 1, balancing,
  controlled tilt and tilted balancing with imprinted and raw goals, the
  Q-learning baseline), without figures: the numbers of ``results.json``;
- ``reproduce-som``: ``reproduce`` without the Q-learning baseline, a named
  lighter experiment for grids over SapSom settings (the baseline depends on
  none of them, and takes about 40 % of a run on the native backend);
- ``solve``: ``sapsom solve`` of a registered task (``env_id``) on each seed
  (:func:`solve_config` reads its parameters);
- ``beyond``: the paper's agent trained as above, then
  :func:`sapsom_rs.paper.beyond.run` (the improved recipe on the control
  experiments, beside the faithful agent, and its ablation; set
  ``beyond.ablation = false`` to leave the eight ablation trainings out).

Both read a :class:`sapsom_rs.paper.reproduce.ReproduceConfig`; a setting's
parameters override its fields by dotted name (``rows``,
``balancing.episodes``, ``qlearning.episodes``, ``beyond.recipe.rows``,
``beyond.recipe.planning.planner``, ``beyond.recipe = "paper"``). Two names
are not fields: ``quick = true`` starts from
:meth:`ReproduceConfig.quick_config` (every budget shrunk) instead of the
paper's budgets, and ``seed`` is refused (the task's seed is the only one).

A new experiment is one :func:`register` call (a name, a ``run(params,
seed)`` returning JSON-able results, optionally with a ``timings`` key of
seconds per phase that the run file keeps apart, a ``metrics(results)``
returning flat ``name -> float``); it must be importable in the workers, so register it in
a module the workers import (this one, for the package's own).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sapsom_rs.studies.grid import StudyError, Value

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "MetricInfo",
    "apply_overrides",
    "metric_family",
    "register",
    "reproduce_config",
]

Better = Literal["higher", "lower"] | None


@dataclass(frozen=True)
class MetricInfo:
    """How to read one metric: which direction is better (None: neither, for
    a value that should match a goal) and the paper's number, if it has one."""

    better: Better = None
    paper: float | None = None
    paper_text: str = ""


@dataclass(frozen=True)
class Experiment:
    """One experiment a study can run.

    ``run(params, seed)`` trains and measures on one seed and returns the
    results (JSON-able); ``metrics(results)`` flattens them to ``name ->
    float`` (``family[x]`` names a point of a curve, e.g. ``rmse_theta.mode[1]``);
    ``describe(name)`` says how to read a metric; ``check(params)`` raises
    :class:`StudyError` for parameters the experiment cannot take, before any
    run starts; ``headline`` names the metrics of the per-seed table and the
    headline table of the report (default: the first eight)."""

    name: str
    description: str
    run: Callable[[Mapping[str, Value], int], dict[str, Any]]
    metrics: Callable[[dict[str, Any]], dict[str, float]]
    describe: Callable[[str], MetricInfo]
    check: Callable[[Mapping[str, Value]], None]
    headline: tuple[str, ...] = ()


#: Every experiment a study can run, by name.
EXPERIMENTS: dict[str, Experiment] = {}


def register(experiment: Experiment) -> Experiment:
    """Adds ``experiment`` to :data:`EXPERIMENTS` (a name may be taken once)."""
    if experiment.name in EXPERIMENTS:
        raise StudyError(f"an experiment named {experiment.name!r} is already registered")
    EXPERIMENTS[experiment.name] = experiment
    return experiment


# -- overrides ------------------------------------------------------------------------------


def _convert(current: Any, value: Value, key: str) -> Any:
    """``value`` in the type of the field's ``current`` value."""
    from sapsom_rs.recipes import IMPROVED, MODEL_PREDICTIVE, PAPER, Recipe

    if isinstance(current, Recipe) and isinstance(value, str):
        recipes = {r.name: r for r in (PAPER, IMPROVED, MODEL_PREDICTIVE)}
        if value not in recipes:
            raise StudyError(f"{key}: unknown recipe {value!r}; choose from {sorted(recipes)}")
        return recipes[value]
    if current is None or value is None:
        return tuple(value) if isinstance(value, list) else value
    if isinstance(current, bool) or isinstance(value, bool):
        if isinstance(current, bool) and isinstance(value, bool):
            return value
    elif isinstance(current, int) and isinstance(value, int):
        return value
    elif isinstance(current, float) and isinstance(value, int | float):
        return float(value)
    elif isinstance(current, str) and isinstance(value, str):
        return value
    elif isinstance(current, tuple) and isinstance(value, list):
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    raise StudyError(f"{key} must be like {current!r} ({type(current).__name__}), got {value!r}")


def apply_overrides(config: Any, params: Mapping[str, Value]) -> Any:
    """``config`` (a frozen dataclass) with each dotted ``name = value`` of
    ``params`` replaced; unknown names and values of the wrong type raise
    :class:`StudyError` naming the field."""
    for key, value in params.items():
        config = _override(config, key.split("."), value, key)
    return config


def _override(obj: Any, path: list[str], value: Value, key: str) -> Any:
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise StudyError(f"{key}: {type(obj).__name__} has no fields to set")
    names = [f.name for f in dataclasses.fields(obj)]
    head = path[0]
    if head not in names:
        where = type(obj).__name__
        raise StudyError(f"{key}: {where} has no field {head!r}; its fields are {names}")
    current = getattr(obj, head)
    new = (
        _convert(current, value, key)
        if len(path) == 1
        else _override(current, path[1:], value, key)
    )
    return dataclasses.replace(obj, **{head: new})


def reproduce_config(params: Mapping[str, Value], seed: int) -> Any:
    """The :class:`ReproduceConfig` of a setting on ``seed`` (see the module
    docstring for ``quick`` and ``seed``)."""
    from sapsom_rs.paper.reproduce import ReproduceConfig

    params = dict(params)
    if "seed" in params:
        raise StudyError("seed is not a parameter: a study's seeds are given by --seeds")
    quick = params.pop("quick", False)
    if not isinstance(quick, bool):
        raise StudyError(f"quick must be true or false, got {quick!r}")
    backend = params.pop("backend", "gymnasium")
    from sapsom_rs.env import BACKENDS

    if backend not in BACKENDS:
        raise StudyError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    base = (
        ReproduceConfig.quick_config(seed=seed, backend=backend)
        if quick
        else ReproduceConfig(seed=seed, backend=backend)
    )
    return apply_overrides(base, params)


def _check_reproduce(params: Mapping[str, Value]) -> None:
    reproduce_config(params, 0)


def _quiet(_: str) -> None:
    pass


# -- reproduce ------------------------------------------------------------------------------


def run_reproduce(
    params: Mapping[str, Value], seed: int, *, qlearning: bool = True
) -> dict[str, Any]:
    """The paper's experiments on ``seed``: ``results.json``'s keys up to
    ``qlearning`` (its ``beyond`` section is the ``beyond`` experiment);
    without ``qlearning``, the SapSom agent's experiments only."""
    from sapsom_rs.baselines import run_qlearning
    from sapsom_rs.paper import reproduce

    config = reproduce_config(params, seed)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    agent, training = reproduce.train(config, progress=False)
    timings["training"] = time.perf_counter() - start
    measured, _ = reproduce.evaluate(agent, config, timings=timings, log=_quiet)
    results = {"training": training, **measured}
    if qlearning:
        start = time.perf_counter()
        baseline = run_qlearning(config.qlearning, seed=seed, backend=config.backend)
        timings["qlearning"] = time.perf_counter() - start
        results["qlearning"] = baseline.to_dict()
    return {**results, "timings": timings}


def run_reproduce_som(params: Mapping[str, Value], seed: int) -> dict[str, Any]:
    """:func:`run_reproduce` without the Q-learning baseline."""
    return run_reproduce(params, seed, qlearning=False)


def _finite(value: Any) -> float:
    return math.nan if value is None else float(value)


def _tilt_metrics(prefix: str, rows: list[dict[str, Any]]) -> dict[str, float]:
    return {
        f"{prefix}.final_theta_dot[{r['goal_theta_dot']:g}]": _finite(r["final_theta_dot_mean"])
        for r in rows
    }


def _tilted_metrics(prefix: str, rows: list[dict[str, Any]]) -> dict[str, float]:
    out = {f"{prefix}.mean_tilt[{r['goal_theta']:g}]": _finite(r["mean_tilt_mean"]) for r in rows}
    out[f"{prefix}.steps_mean"] = float(np.mean([r["steps_mean"] for r in rows]))
    return out


def reproduce_metrics(results: dict[str, Any]) -> dict[str, float]:
    """The headline numbers of one seed's paper reproduction, flat."""
    out: dict[str, float] = {}
    t = results["training"]
    out["training.quantization_error"] = t["quantization_error"]
    out["training.topographic_error"] = t["topographic_error"]
    ip = results["intuitive_physics"]
    for key in ("theta_dot_sign_agreement", "delta_theta_rmse", "delta_theta_dot_rmse"):
        out[f"intuitive_physics.{key}"] = _finite(ip[key])
    for predictor in ("mode", "expectation", "persistence"):
        for h, value in enumerate(results["rmse_theta"][predictor], start=1):
            out[f"rmse_theta.{predictor}[{h}]"] = _finite(value)
    b = results["balancing"]
    out["balancing.success_rate"] = b["success_rate"]
    out["balancing.mean_steps"] = b["mean_steps"]
    for suffix in ("", "_raw_goal"):
        out.update(_tilt_metrics("controlled_tilt" + suffix, results["controlled_tilt" + suffix]))
        fast = results[f"controlled_tilt{suffix}_details"]["fast"]
        out[f"controlled_tilt{suffix}.fast_final_theta_dot"] = _finite(fast["final_theta_dot_mean"])
        out.update(
            _tilted_metrics("tilted_balancing" + suffix, results["tilted_balancing" + suffix])
        )
    if "qlearning" in results:
        q = results["qlearning"]
        out["qlearning.success_rate"] = q["last1000_success_rate"]
        out["qlearning.mean_steps"] = q["last1000_mean_steps"]
    return out


def metric_family(name: str) -> tuple[str, float | None]:
    """``"a.b[0.5]"`` -> ``("a.b", 0.5)``; ``"a.b"`` -> ``("a.b", None)``."""
    if name.endswith("]") and "[" in name:
        family, _, x = name[:-1].partition("[")
        try:
            return family, float(x)
        except ValueError:
            return family, None
    return name, None


_LOWER = ("error", "rmse", "cart_exits")
_HIGHER = ("success_rate", "mean_steps", "steps_mean", "sign_agreement", "within_0.1")


def _direction(name: str) -> Better:
    family, _ = metric_family(name)
    leaf = family.rsplit(".", 1)[-1]
    if any(word in leaf for word in _LOWER) or family.startswith("rmse_theta"):
        return "lower"
    if any(leaf.endswith(word) for word in _HIGHER):
        return "higher"
    return None


def describe_reproduce(name: str) -> MetricInfo:
    """Direction and the paper's number (``sapsom_rs.paper.report.ANCHORS``) of a
    reproduction metric."""
    from sapsom_rs.paper.report import ANCHORS as A

    family, x = metric_family(name)
    better = _direction(name)
    if family == "rmse_theta.mode" and x is not None and 1 <= x <= len(A.rmse_paper):
        return MetricInfo(better, A.rmse_paper[int(x) - 1])
    paper = {
        "balancing.success_rate": A.balancing_paper_success,
        "balancing.mean_steps": A.balancing_paper_steps,
        "qlearning.success_rate": A.q_paper_success,
        "qlearning.mean_steps": A.q_paper_steps,
        "controlled_tilt.fast_final_theta_dot": float(np.mean(A.fast_paper)),
    }
    if family in paper:
        return MetricInfo(better, paper[family])
    if family == "controlled_tilt.final_theta_dot" and x is not None:
        if math.isclose(x, A.tilt_paper_moderate_goal):
            return MetricInfo(better, float(np.mean(A.tilt_paper_moderate)))
        return MetricInfo(better, None, A.tilt_paper(x))
    if family == "tilted_balancing.mean_tilt" and x is not None:
        goal, value = A.tilted_paper
        if math.isclose(x, goal):
            return MetricInfo(better, value)
    if family == "tilted_balancing.steps_mean":
        return MetricInfo(better, None, "> 100")
    return MetricInfo(better)


# -- beyond ---------------------------------------------------------------------------------


def run_beyond(params: Mapping[str, Value], seed: int) -> dict[str, Any]:
    """The paper's agent trained on ``seed`` (its map quality kept), then
    :func:`sapsom_rs.paper.beyond.run`: ``results.json``'s ``training`` and
    ``beyond`` keys."""
    from sapsom_rs.paper import beyond, reproduce

    config = reproduce_config(params, seed)
    start = time.perf_counter()
    agent, training = reproduce.train(config, progress=False)
    trained = time.perf_counter()
    out = beyond.run(
        agent, config.beyond, seed=seed, backend=config.backend, progress=False, log=_quiet
    )
    timings = {"training": trained - start, "beyond": time.perf_counter() - trained}
    return {"training": training, "beyond": out, "timings": timings}


#: Controlled-tilt goals whose tracking within 0.1 rad/s the README counts.
TRACKED_GOALS = (0.25, 2.0)
TRACK_TOLERANCE = 0.1


def _slope(rows: list[dict[str, Any]]) -> float:
    """Least-squares slope of achieved mean tilt on goal (NaN rows left out)."""
    goals = np.array([r["goal_theta"] for r in rows], dtype=np.float64)
    tilts = np.array([_finite(r["mean_tilt_mean"]) for r in rows], dtype=np.float64)
    ok = ~np.isnan(tilts)
    return float(np.polyfit(goals[ok], tilts[ok], 1)[0]) if ok.sum() >= 2 else math.nan


def _agent_metrics(prefix: str, b: dict[str, Any]) -> dict[str, float]:
    """One agent's balancing, controlled tilt and tilted balancing, flat."""
    out: dict[str, float] = {}
    for key in ("balancing", "balancing_long"):
        steps = b[key]["max_steps"]
        out[f"{prefix}.balancing[{steps}].success_rate"] = b[key]["success_rate"]
        out[f"{prefix}.balancing[{steps}].cart_exits"] = float(b[key]["cart_exits"])
    tilt = b["controlled_tilt"]
    out.update(_tilt_metrics(f"{prefix}.controlled_tilt", tilt))
    low, high = TRACKED_GOALS
    tracked = [
        abs(_finite(r["final_theta_dot_mean"]) - r["goal_theta_dot"]) <= TRACK_TOLERANCE
        for r in tilt
        if low - 1e-9 <= r["goal_theta_dot"] <= high + 1e-9
    ]
    out[f"{prefix}.controlled_tilt.within_0.1"] = float(sum(tracked))
    out.update(_tilted_metrics(f"{prefix}.tilted_balancing", b["tilted_balancing"]))
    out[f"{prefix}.tilted_balancing.slope"] = _slope(b["tilted_balancing"])
    out[f"{prefix}.training.env_steps"] = float(b["training"]["env_steps"])
    return out


def beyond_metrics(results: dict[str, Any]) -> dict[str, float]:
    """The improved agent's headline numbers on one seed (and the value
    planner's, where it was measured), flat."""
    b = results["beyond"]
    out = _agent_metrics("improved", b)
    if "value_planner" in b:
        out.update(_agent_metrics("value_planner", b["value_planner"]))
    for key in ("balancing", "balancing_long"):
        steps = b[key]["max_steps"]
        out[f"faithful.balancing[{steps}].success_rate"] = b["faithful"][key]["success_rate"]
    for variant in b["ablation"]:
        out[f"ablation.{variant['name']}.success_rate"] = variant["balancing_success_rate"]
    out["training.quantization_error"] = results["training"]["quantization_error"]
    return out


def describe_beyond(name: str) -> MetricInfo:
    """Direction of a beyond-the-paper metric (the paper has no numbers for
    them: its balancing ran 200 steps, not 500 or 2000)."""
    if name.endswith(".slope"):
        return MetricInfo(None, None, "1 is a perfect tilt")
    return MetricInfo(_direction(name))


#: The reproduction's headline metrics (the report's per-seed table).
REPRODUCE_HEADLINE = (
    "rmse_theta.mode[1]",
    "rmse_theta.mode[4]",
    "rmse_theta.mode[7]",
    "balancing.success_rate",
    "balancing.mean_steps",
    "controlled_tilt.final_theta_dot[0.25]",
    "controlled_tilt.final_theta_dot[0.5]",
    "controlled_tilt.final_theta_dot[1]",
    "controlled_tilt.final_theta_dot[1.5]",
    "controlled_tilt.fast_final_theta_dot",
    "tilted_balancing.mean_tilt[0.15]",
    "tilted_balancing.steps_mean",
    "qlearning.success_rate",
    "qlearning.mean_steps",
)


register(
    Experiment(
        "reproduce",
        "the paper's experiments on each seed (training, Table 1, balancing, controlled "
        "tilt, tilted balancing, Q-learning), the numbers of results.json without figures",
        run_reproduce,
        reproduce_metrics,
        describe_reproduce,
        _check_reproduce,
        headline=REPRODUCE_HEADLINE,
    )
)
register(
    Experiment(
        "reproduce-som",
        "reproduce without the Q-learning baseline (which depends on no SapSom setting, and "
        "takes about 40 % of a run): the SapSom agent's experiments of the paper",
        run_reproduce_som,
        reproduce_metrics,
        describe_reproduce,
        _check_reproduce,
        headline=REPRODUCE_HEADLINE[:-2],
    )
)

register(
    Experiment(
        "beyond",
        "the paper's agent, then the improved recipe on the control experiments beside it, "
        "with its ablation (beyond.ablation = false leaves the ablation out)",
        run_beyond,
        beyond_metrics,
        describe_beyond,
        _check_reproduce,
        headline=(
            "improved.training.env_steps",
            "improved.balancing[500].success_rate",
            "improved.balancing[10000].success_rate",
            "improved.balancing[10000].cart_exits",
            "value_planner.balancing[10000].success_rate",
            "faithful.balancing[500].success_rate",
            "faithful.balancing[10000].success_rate",
            "improved.controlled_tilt.within_0.1",
            "value_planner.controlled_tilt.within_0.1",
            "improved.tilted_balancing.slope",
            "improved.tilted_balancing.steps_mean",
        ),
    )
)


# -- solve ----------------------------------------------------------------------------------


def solve_config(params: Mapping[str, Value], seed: int) -> tuple[Any, Any]:
    """The task and :class:`sapsom_rs.tasks.solve.SolveConfig` of a ``solve``
    setting: ``env_id`` (required) names the registered task, ``quick``,
    ``episodes`` and ``backend`` are the command's options, and every other
    dotted name overrides a field of the task (``recipe.rows``,
    ``recipe.planning.discount``, ``action_repeat``, ``precision``)."""
    from sapsom_rs import tasks
    from sapsom_rs._core import SapSomError
    from sapsom_rs.tasks import solve

    params = dict(params)
    if "seed" in params:
        raise StudyError("seed is not a parameter: a study's seeds are given by --seeds")
    env_id = params.pop("env_id", None)
    if not isinstance(env_id, str):
        raise StudyError("solve needs env_id (sapsom study solve --env ENV_ID, or in the grid)")
    options = {k: params.pop(k) for k in ("quick", "episodes", "backend") if k in params}
    try:
        task = apply_overrides(tasks.get(env_id), params)
        config = solve.SolveConfig(env_id, seed=seed, **options)  # type: ignore[arg-type]
    except (SapSomError, TypeError) as e:
        raise StudyError(str(e)) from None
    return task, config


def _check_solve(params: Mapping[str, Value]) -> None:
    solve_config(params, 0)


def run_solve(params: Mapping[str, Value], seed: int) -> dict[str, Any]:
    """``sapsom solve`` on ``seed`` without files: its ``results.json``, with
    the wall times kept apart as the run's ``timings`` (the results depend on
    the seed only)."""
    from sapsom_rs.tasks import solve

    task, config = solve_config(params, seed)
    results, _ = solve.run(config, task=task)
    timings = {"training": results["training"].pop("wall_s"), "total": results.pop("wall_s")}
    return {**results, "timings": timings}


def solve_metrics(results: dict[str, Any]) -> dict[str, float]:
    """One seed's evaluation of SapSom and of both baselines, flat."""
    out: dict[str, float] = {}
    for key in ("success_rate", "mean_return", "mean_steps"):
        out[f"sapsom.{key}"] = results["evaluation"][key]
        for name, scores in results["baselines"].items():
            out[f"{name}.{key}"] = scores[key]
    out["training.env_steps"] = float(results["training"]["env_steps"])
    return out


def describe_solve(name: str) -> MetricInfo:
    """Success and return are better higher; steps depend on the task."""
    if name.endswith(("success_rate", "mean_return")):
        return MetricInfo("higher")
    return MetricInfo(None)


register(
    Experiment(
        "solve",
        "sapsom solve on each seed: a registered task (env_id) trained without reward and "
        "evaluated, beside a random policy and tabular Q-learning on the same steps",
        run_solve,
        solve_metrics,
        describe_solve,
        _check_solve,
        headline=(
            "sapsom.success_rate",
            "sapsom.mean_return",
            "sapsom.mean_steps",
            "random.mean_return",
            "q_learning.mean_return",
            "q_learning.success_rate",
            "training.env_steps",
        ),
    )
)


# -- imitate --------------------------------------------------------------------------------


def imitate_config(params: Mapping[str, Value], seed: int) -> Any:
    """The :class:`sapsom_rs.imitation.run.ImitateConfig` of an ``imitate``
    setting: ``env_id`` and ``demo`` (a demonstration file) are required,
    every other name is a field of the config (``planner``, ``alignment``,
    ``episodes``, ``action_cost``, ``quick``; ``precision`` a name or a list)."""
    from pathlib import Path

    from sapsom_rs._core import SapSomError
    from sapsom_rs.imitation.run import ImitateConfig

    params = dict(params)
    if "seed" in params:
        raise StudyError("seed is not a parameter: a study's seeds are given by --seeds")
    env_id, demo = params.pop("env_id", None), params.pop("demo", None)
    if not isinstance(env_id, str) or not isinstance(demo, str):
        raise StudyError(
            "imitate needs env_id and demo (sapsom study imitate --env ENV_ID --demo DEMO.npz)"
        )
    if params.pop("backend", "gymnasium") != "gymnasium":
        raise StudyError("imitate runs on gymnasium's environments only (backend gymnasium)")
    options: dict[str, Any] = dict(params)
    if isinstance(options.get("precision"), list):
        options["precision"] = tuple(options["precision"])
    try:
        return ImitateConfig(env_id, Path(demo), seed=seed, **options)
    except (SapSomError, TypeError) as e:
        raise StudyError(str(e)) from None


def _check_imitate(params: Mapping[str, Value]) -> None:
    imitate_config(params, 0)


def run_imitate(params: Mapping[str, Value], seed: int) -> dict[str, Any]:
    """``sapsom imitate`` on ``seed`` without files: its ``results.json``,
    the wall times kept apart as the run's ``timings``."""
    from sapsom_rs.imitation import run

    results, _ = run.run(imitate_config(params, seed))
    timings = {
        "training": results["training"].pop("wall_s"),
        "compile_ms": results.pop("compile_ms"),
        "decision_us": results.pop("decision_us"),
        "total": results.pop("wall_s"),
    }
    return {**results, "timings": timings}


def imitate_metrics(results: dict[str, Any]) -> dict[str, float]:
    """One seed's tracking RMSE (the task's quantity), survival and steps, flat."""
    tracking = results["tracking"]
    steps = results["training"]["env_steps"]
    return {
        "tracking.rmse": _finite(tracking["rmse"]),
        "tracking.survival": float(tracking["survival"]),
        "training.env_steps": _finite(steps),
    }


def describe_imitate(name: str) -> MetricInfo:
    """RMSE is better lower, survival higher."""
    if name.endswith("rmse"):
        return MetricInfo("lower")
    if name.endswith("survival"):
        return MetricInfo("higher")
    return MetricInfo(None)


register(
    Experiment(
        "imitate",
        "sapsom imitate on each seed: a model learned without reward by the task's recipe "
        "(env_id), then the demonstration (demo) tracked and scored",
        run_imitate,
        imitate_metrics,
        describe_imitate,
        _check_imitate,
        headline=("tracking.rmse", "tracking.survival", "training.env_steps"),
    )
)
