"""The ``sapsom`` command: argument parsing and dispatch only.

sapsom reproduce --out DIR [--seed S] [--backend gymnasium|native] [--quick]
sapsom train --out MODEL [--seed S] [--backend ...] [--pretrain N] [--episodes N]
sapsom evaluate MODEL [--experiments ...] [--out DIR] [--seed S] [--backend ...]
sapsom plot RESULTS_JSON [--out DIR]
sapsom imitate ENV_ID --demo DEMO.npz --out DIR [--seed S] [--episodes N] [--model M]
sapsom study EXPERIMENT --seeds 0-19 [--grid FILE] [--backend ...] [--out DIR]
             [--scheduler ADDRESS] [--workers N]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from sapsom_rs import SapSomError, __version__
from sapsom_rs.env import BACKENDS

DESCRIPTION = """\
State-action-prediction self-organizing maps (Stetter & Lang) on CartPole.

  reproduce  train with the paper's schedule and run every experiment of the paper
             (intuitive physics, virtual episodes, Table 1, balancing, controlled tilt,
             tilted balancing, the Q-learning baseline), then the control experiments
             with the improved agent beside the faithful one and its ablation; writes
             results.json, report.md, one PNG per figure and the trained model into --out
  train      train a model with the paper's schedule and save it
  evaluate   run experiments on a saved model
  plot       redraw the figures and the report from an existing results.json
  solve      train for a task of any registered environment, evaluate it, compare it
  imitate    learn a model without reward, then track a demonstration shown once
  study      run an experiment over seeds (and a grid of settings) on a local process
             pool or a Dask cluster, resumably; writes runs/<id>.json per run,
             summary.json (mean, median, IQM, std, 95 % bootstrap intervals) and report.md
"""

STUDY_EPILOG = """\
Experiments: reproduce (the paper's experiments per seed, without figures), reproduce-som
(the same without the Q-learning baseline), beyond (the improved agent beside the
faithful one, with its ablation), solve (a registered task, --env) and imitate (a
registered task and a demonstration, --env and --demo). Each (setting, seed) is one
run, written to OUT/runs/<id>.json as soon as it ends; rerunning the same command skips the
finished runs and retries the failed ones. A grid file (TOML) names settings:

  seeds = "0-9"
  [base]
  quick = true                    # every budget shrunk (ReproduceConfig.quick_config)
  [grid]                          # the cartesian product of these values
  rows = [8, 12]
  "balancing.episodes" = [20, 50]
  [[settings]]                    # and/or named settings
  name = "value planner"
  "beyond.recipe.planning.planner" = "value"

Parameters are dotted fields of sapsom_rs.paper.reproduce.ReproduceConfig.
--scheduler sends the runs to a Dask cluster (pip install 'sapsom_rs[cluster]'); the run files
are the same bits as the local pool's. The command exits 1 when a run failed (the report
lists the failures; rerun to retry them).
"""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="one seed fixes the whole run (default 0)")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="gymnasium",
        help="gymnasium's CartPole or the native Rust one (same dynamics; default gymnasium)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def parser() -> argparse.ArgumentParser:
    from sapsom_rs.paper.reproduce import EXPERIMENTS

    top = argparse.ArgumentParser(
        prog="sapsom", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    top.add_argument("--version", action="version", version=f"sapsom_rs {__version__}")
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("reproduce", help="reproduce the paper's experiments")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--quick", action="store_true", help="shrink every budget (tests, demos)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes for the parts that train their own agents (the Q-learning baseline, "
        "the beyond section); 1 runs everything in this one (default: one per CPU; the "
        "results are the same)",
    )
    _common(p)

    p = sub.add_parser("train", help="train a model and save it")
    p.add_argument("--out", type=Path, required=True, help="model file (.safetensors)")
    p.add_argument("--pretrain", type=int, default=1000, help="pretraining episodes (1000)")
    p.add_argument("--episodes", type=int, default=3000, help="joint training episodes (3000)")
    p.add_argument("--rows", type=int, default=16)
    p.add_argument("--cols", type=int, default=16)
    _common(p)

    p = sub.add_parser("evaluate", help="run experiments on a saved model")
    p.add_argument("model", type=Path, help="model file written by `sapsom train` or `reproduce`")
    p.add_argument(
        "--experiments",
        nargs="+",
        choices=EXPERIMENTS,
        default=list(EXPERIMENTS),
        help="which experiments (default all)",
    )
    p.add_argument("--out", type=Path, help="write results.json, figures and report.md here")
    p.add_argument("--quick", action="store_true", help="shrink every budget")
    _common(p)

    p = sub.add_parser("plot", help="figures and report from an existing results.json")
    p.add_argument("results", type=Path, help="a results.json")
    p.add_argument("--out", type=Path, help="output folder (default: beside results.json)")

    from sapsom_rs.tasks import TASKS

    p = sub.add_parser(
        "solve",
        help="train for a task of any gymnasium environment, evaluate, compare",
        description="Trains a SapSom agent by the task's recipe (no reward), evaluates it "
        "on the task's goal and writes results.json, report.md, figures and episode.gif. "
        f"Registered tasks: {', '.join(sorted(TASKS))}.",
    )
    p.add_argument("env_id", help="a registered task's environment id, e.g. MountainCar-v0")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole run (0)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="evaluation episodes (default the task's: 100, 10 on dm_control's cartpole)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="gymnasium",
        help="exploration backend (native: CartPole's Rust simulator); evaluation is on gymnasium",
    )
    p.add_argument("--quick", action="store_true", help="the task's quick budgets (tests, demos)")
    p.add_argument("--no-figures", action="store_true", help="no PNGs or GIF")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")

    p = sub.add_parser(
        "imitate",
        help="learn a model without reward, then track a demonstration shown once",
        description="Learns a model by the task's recipe (no reward, no demonstrator's "
        "actions) or loads one (--model), then tracks the demonstration's observations from "
        "--episodes resets, each for the demonstration's length, and writes results.json "
        "(tracking RMSE per component, time-aligned, and survival), episodes.npz, report.md, "
        "components.png and imitation.gif. DEMO.npz holds 'observations', shape (T + 1, "
        "observation dim), in the environment's own observation space (examples/demos/ has "
        "some).",
    )
    p.add_argument("env_id", help="a registered task's environment id, e.g. CartPole-v1")
    p.add_argument("--demo", type=Path, required=True, help="the demonstration (.npz)")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole run (0)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--episodes", type=int, default=20, help="imitation episodes (20)")
    p.add_argument("--model", type=Path, help="a saved model (model.safetensors of sapsom solve)")
    p.add_argument(
        "--planner",
        choices=("lqr", "mpc"),
        help="time-varying LQR (continuous actions on a Box action space), or the search over "
        "the moving window of targets (discrete actions) (default: the task's, else lqr)",
    )
    p.add_argument(
        "--alignment",
        choices=("time", "phase"),
        default="time",
        help="time: decision k aims at target k; phase: at the nearest target ahead, "
        "advancing with progress along the path (default time)",
    )
    p.add_argument(
        "--precision",
        help="'spread' (each component by its spread around the smoothed path), 'task' (the "
        "task's goal precision) or comma-separated numbers, one per state component "
        "(default: the task's, else spread)",
    )
    p.add_argument(
        "--lead",
        choices=("track", "goal"),
        help="the unscored lead-in (before the demonstration's score_from): tracked, or made "
        "by the task's own planner towards the first scored target (default: the task's, "
        "else track)",
    )
    p.add_argument(
        "--babble",
        type=int,
        help="environment steps of goal babbling toward the demonstration's states before "
        "imitating (default: the task's, else 0)",
    )
    p.add_argument("--horizon", type=int, help="the search's horizon (mpc; default 10)")
    p.add_argument(
        "--tail",
        type=int,
        help="steps time-varying LQR carries each of the search's rollouts past its horizon "
        "(mpc; default: the task's, else 0)",
    )
    p.add_argument(
        "--guard",
        type=float,
        help="margin of the guard by the task's planner for its goal: it takes a decision over "
        "where the tracker's costs it more than that (discrete trackers; 0: none; default: the "
        "task's, else 0)",
    )
    p.add_argument(
        "--action-cost",
        type=float,
        help="the tracker's action cost rho (default: the task's search's, else 0.1)",
    )
    p.add_argument("--quick", action="store_true", help="the task's quick budgets (tests, demos)")
    p.add_argument("--no-figures", action="store_true", help="no PNG or GIF")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")

    from sapsom_rs.studies import EXPERIMENTS as STUDY_EXPERIMENTS

    p = sub.add_parser(
        "study",
        help="an experiment over seeds and settings, with statistics",
        epilog=STUDY_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("experiment", choices=sorted(STUDY_EXPERIMENTS), help="what each run runs")
    p.add_argument("--seeds", help="seeds, e.g. 0-19 or 0-4,10 (default: the grid file's)")
    p.add_argument("--grid", type=Path, help="a TOML grid file of settings")
    p.add_argument("--env", metavar="ENV_ID", help="the task of the solve or imitate experiment")
    p.add_argument("--demo", type=Path, help="the demonstration of the imitate experiment (.npz)")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        help="CartPole backend of every run (default: the grid file's, else gymnasium)",
    )
    p.add_argument("--out", type=Path, default=Path("study"), help="output folder (./study)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, tcp://host:8786")
    p.add_argument(
        "--workers", type=int, help="local processes (default: one per CPU; 0: in this process)"
    )
    p.add_argument("--no-figures", action="store_true", help="no PNGs (faster)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or lines")
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command; bad values and unreadable files end it with a
    one-line message and exit code 1, not a traceback."""
    args = parser().parse_args(argv)
    try:
        return _dispatch(args)
    except (SapSomError, OSError) as e:
        print(f"sapsom: error: {e}", file=sys.stderr)
        return 1


def _dispatch(args: argparse.Namespace) -> int:
    from sapsom_rs.paper import reproduce

    def log(message: str) -> None:
        print(message, file=sys.stderr)

    progress = False if getattr(args, "no_progress", False) else None
    if args.command == "study":
        return _study(args, progress, log)
    if args.command == "solve":
        return _solve(args, progress, log)
    if args.command == "imitate":
        return _imitate(args, progress, log)
    if args.command in ("reproduce", "evaluate", "train"):
        make = reproduce.ReproduceConfig.quick_config if getattr(args, "quick", False) else None
        config = (
            make(seed=args.seed, backend=args.backend)
            if make
            else reproduce.ReproduceConfig(seed=args.seed, backend=args.backend)
        )
    if args.command == "reproduce":
        results, extras = reproduce.run_all(
            config, log=log, progress=progress, workers=args.workers
        )
        for path in reproduce.write_outputs(results, extras, args.out, log=log):
            print(path)
        print(reproduce.summary(results))
    elif args.command == "train":
        config = replace(
            config,
            rows=args.rows,
            cols=args.cols,
            pretrain_episodes=args.pretrain,
            train_episodes=args.episodes,
        )
        agent, training = reproduce.train(config, progress)
        agent.save(args.out)
        print(args.out)
        print(reproduce.training_summary(training))
    elif args.command == "evaluate":
        from sapsom_rs.agent import SapSomAgent

        agent = SapSomAgent.load(args.model, backend=args.backend, progress=progress)
        results, extras = reproduce.evaluate(agent, config, tasks=tuple(args.experiments), log=log)
        results = {"seed": args.seed, "backend": args.backend, "model": str(args.model), **results}
        if args.out is not None:
            for path in reproduce.write_outputs(results, extras, args.out, log=log):
                print(path)
        print(reproduce.summary(results))
    else:
        results, extras = reproduce.load_results(args.results)
        out = args.out if args.out is not None else args.results.parent
        for path in reproduce.write_figures_and_report(results, extras.get("frames"), out, log=log):
            print(path)
    return 0


def _figures_wanted(args: argparse.Namespace, log: Callable[[str], None]) -> bool:
    """Whether to draw the figures: asked for, and matplotlib installed (else said)."""
    if args.no_figures:
        return False
    if importlib.util.find_spec("matplotlib") is None:
        log("matplotlib is not installed (pip install 'sapsom_rs[plots]'): no figures")
        return False
    return True


def _solve(args: argparse.Namespace, progress: bool | None, log: Callable[[str], None]) -> int:
    from sapsom_rs.tasks import solve

    config = solve.SolveConfig(
        args.env_id, seed=args.seed, episodes=args.episodes, backend=args.backend, quick=args.quick
    )
    results, solved = solve.run(config, log=log, progress=progress)
    written = solve.write_outputs(results, solved, args.out)
    if _figures_wanted(args, log):
        from sapsom_rs.tasks import figures

        written += figures.save_all(solved, args.out, log=log)
    for path in written:
        print(path)
    print(solve.summary(results))
    return 0


def _imitate(args: argparse.Namespace, progress: bool | None, log: Callable[[str], None]) -> int:
    from sapsom_rs.imitation import run

    precision: str | tuple[float, ...] | None = args.precision
    if args.precision is not None and args.precision not in run.PRECISIONS:
        try:
            precision = tuple(float(v) for v in args.precision.split(","))
        except ValueError:
            raise SapSomError(
                f"--precision must be one of {run.PRECISIONS} or comma-separated numbers, "
                f"got {args.precision!r}"
            ) from None
    config = run.ImitateConfig(
        args.env_id,
        args.demo,
        seed=args.seed,
        episodes=args.episodes,
        model=args.model,
        planner=args.planner,
        alignment=args.alignment,
        precision=precision,
        lead=args.lead,
        babble=args.babble,
        horizon=args.horizon,
        tail=args.tail,
        guard=args.guard,
        action_cost=args.action_cost,
        quick=args.quick,
    )
    results, imitated = run.run(config, progress=progress)
    written = run.write_outputs(results, imitated, args.out)
    if _figures_wanted(args, log):
        from sapsom_rs.imitation import figures

        written += figures.save_all(imitated, args.out, log=log)
    for path in written:
        print(path)
    print(run.summary(results))
    return 0


def _study(args: argparse.Namespace, progress: bool | None, log: Callable[[str], None]) -> int:
    from sapsom_rs import studies
    from sapsom_rs.studies.report import headline_table

    seeds = studies.parse_seeds(args.seeds) if args.seeds is not None else None
    if args.grid is not None and (args.env is not None or args.demo is not None):
        raise studies.StudyError(
            "with a --grid file, give env_id and demo in the grid, not --env or --demo"
        )
    if args.grid is not None:
        grid = studies.read_grid(
            args.grid, experiment=args.experiment, seeds=seeds, backend=args.backend
        )
    elif seeds is None:
        raise studies.StudyError("give --seeds (e.g. --seeds 0-19) or a --grid file with seeds")
    else:
        backend = args.backend or "gymnasium"
        params: dict[str, str] = {"backend": backend}
        if args.env is not None:
            params["env_id"] = args.env
        if args.demo is not None:
            params["demo"] = str(args.demo)
        grid = studies.Grid.single(args.experiment, seeds, params, name=args.env or backend)
    if args.scheduler is not None and args.workers is not None:
        raise studies.StudyError("--workers is for the local pool; a Dask cluster sizes itself")
    engine: studies.DaskEngine | studies.InlineEngine | studies.LocalEngine
    if args.scheduler is not None:
        engine = studies.DaskEngine(args.scheduler)
    elif args.workers == 0:
        engine = studies.InlineEngine()
    else:
        engine = studies.LocalEngine(args.workers)
    outcome = studies.run_study(
        grid, args.out, engine=engine, progress=progress, log=log, figures=not args.no_figures
    )
    for path in outcome.written:
        print(path)
    summary = json.loads((args.out / "summary.json").read_text())
    print(headline_table(summary))
    print(
        f"{outcome.tasks} runs: {outcome.skipped} already done, {outcome.ran} run now "
        f"({outcome.failed} failed) in {outcome.wall_s:.1f} s"
    )
    return 1 if outcome.failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
