"""One-shot imitation beside two peers, on the demonstrations in examples/demos/.

SapSom (``sapsom imitate ENV_ID --demo DEMO.npz --seed S --out DIR``) learns a model by
exploration alone (no reward, never the demonstrator's actions) and then tracks the
demonstrated observations, shown once. The peers, from the ``imitation`` library 1.0.1
with stable-baselines3 2.2.1 and torch, learn from the same single demonstration:

- ``bc``: behaviour cloning, given the demonstrator's actions (which SapSom never sees):
  imitation's ``bc.BC`` with its default policy (an MLP of two 32-unit layers),
  ``--bc-epochs`` passes over the demonstration's transitions, no environment steps;
- ``gail``: GAIL, given the demonstration's observations and actions: imitation's
  ``GAIL`` with a ``BasicRewardNet`` (``RunningNorm`` inputs) and a PPO generator with
  the hyperparameters of imitation's GAIL example (batch 64, learning rate 4e-4,
  gamma 0.95, 5 epochs, no entropy bonus), 4 environments of 512 steps a round, 8
  discriminator updates a round, demonstration batches of 128, for 10x and 100x the
  environment steps SapSom learned from on that task (``gail-10x``, ``gail-100x``).
  GAIL trains whole rounds of 2048 steps, so its steps are the budget rounded down to
  rounds (at least one); the steps it took are reported. The training episodes are
  capped at the demonstration's length T, and episodes that end early are allowed
  (``allow_variable_horizon``: CartPole and InvertedPendulum terminate on a fall).

Both peers' policies act on the observation alone (no time index), deterministically.

The imitation library pins gymnasium 0.29, beside this project's gymnasium 1.4, so the
peers run in their own virtual environment (``make imitation-peers-venv``, .venv-peers)
on gymnasium 0.29's tasks, which stand in for ours as follows:

- CartPole-v1 and Pendulum-v1: the same ids, the same dynamics, resets and observations;
- InvertedPendulum-v4 for InvertedPendulum-v5: the same model file, observations
  (cart x, hinge angle, their rates), reset (uniform noise of 0.01 on positions and
  velocities) and termination (|angle| > 0.2 rad); v4 gives its reward of 1 on the
  terminating step too (unused here); MuJoCo 2.3.7 there, the project's MuJoCo here;
- Reacher-v4 for Reacher-v5: the same model and reset, but v4's observation has 11
  components, the fingertip-minus-target z (always 0) last, which v5 dropped. The
  demonstration is given to the peers with that 0 appended, and their episodes are
  written without it, in v5's layout; v4's distance reward is computed before the
  physics step (unused here).

Every run also replays the demonstration's actions from its reset seed on the peers'
task and records the largest difference from the demonstrated observations
(``replay`` in meta.json, printed with the table).

Rollouts: one episode per reset seed (20 by default), each for the
demonstration's T steps under its ``max_episode_steps``; observations (N, T + 1,
obs_dim) with NaN after an episode that ended early. The reset seeds are SapSom's
(``reset_seeds`` in its results.json) where a SapSom run is given, else
``--reset-seeds``, so both sides start from the same states.

Two stages, one metric:

- stage A, ``peers`` (in .venv-peers): trains one method at one budget on one
  demonstration, rolls it out, writes ``episodes.npz`` (``observations``) and
  ``meta.json`` (environment steps, training and rollout wall seconds, method, budget,
  library versions, reset seeds) to OUT/DEMO/METHOD/;
- stage B, ``table`` (in the project's environment): scores every run and SapSom's with
  ``sapsom_rs.imitation.metrics.score`` (the RMSE of the task's tracked quantity
  against the demonstration from its ``score_from`` on, and the share of episodes that
  last the demonstration) and writes OUT/table.md and OUT/table.json;
- ``run`` drives both: for each demonstration BC, GAIL 10x, then GAIL 100x unless the
  10x run's training throughput predicts it past ``--max-minutes`` (30) on this
  machine, in which case it is recorded as not run with that reason; each stage A run
  is its own process under ``nice -n 10``, one at a time, and runs already written from
  the same reset seeds are kept (``--force`` redoes them).

SapSom's environment steps per task come from a ``sapsom imitate`` results.json
(``training.env_steps``) where one is given, else ``--sapsom-steps ENV=N``, else a
``sapsom solve ENV --seed 10`` results.json under ``--solve-dir``. SapSom's side of the
table comes from ``sapsom imitate`` output folders, SAPSOM/DEMO/ (``results.json`` with
``training.env_steps``, ``wall_s`` and ``reset_seeds``; ``episodes.npz`` with
``observations`` (N, T + 1, obs_dim)); ``--run-sapsom`` makes the missing ones, and
``--solve-dir`` runs ``sapsom solve`` for the tasks that have no results.json there::

    make imitation-peers-venv
    python benches/imitation_peers.py run --out /tmp/peers --peers-python .venv-peers/bin/python \\
        --sapsom /tmp/peers/sapsom --solve-dir /tmp/peers/solve
    python benches/imitation_peers.py table --out /tmp/peers --sapsom /tmp/peers/sapsom
    .venv-peers/bin/python benches/imitation_peers.py peers --out /tmp/peers \\
        --demo examples/demos/cartpole_sway.npz --method gail --budget 4750 --label gail-10x \\
        --reset-seeds 1000-1019

BLAS and torch run on one thread.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEMOS = ROOT / "examples" / "demos"
# Our task -> the peers' task in gymnasium 0.29.
PEER_ENV = {
    "CartPole-v1": "CartPole-v1",
    "Pendulum-v1": "Pendulum-v1",
    "InvertedPendulum-v5": "InvertedPendulum-v4",
    "Reacher-v5": "Reacher-v4",
}
GAIL_FACTORS = {"gail-10x": 10, "gail-100x": 100}
GAIL_ROUND = 4 * 512  # environments x PPO steps per environment


def seeds_arg(text: str) -> list[int]:
    """'1000-1019' or '1,5,9' (or both, comma-separated) as a list of ints."""
    seeds: list[int] = []
    for part in text.split(","):
        if "-" in part.strip()[1:]:
            low, high = part.split("-", 1)
            seeds.extend(range(int(low), int(high) + 1))
        else:
            seeds.append(int(part))
    return seeds


def load_demo(path: Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as data:
        demo = {key: data[key] for key in data.files}
    for key in ("env_id", "description"):
        demo[key] = str(demo[key])
    for key in ("reset_seed", "score_from", "max_episode_steps"):
        demo[key] = int(demo[key])
    return demo


# Stage A: in .venv-peers --------------------------------------------------------------------


def to_peer_obs(env_id: str, observations: np.ndarray) -> np.ndarray:
    """Our observations in the peers' task's layout (Reacher-v4: z = 0 appended)."""
    if env_id == "Reacher-v5":
        return np.concatenate([observations, np.zeros((*observations.shape[:-1], 1))], axis=-1)
    return observations


def from_peer_obs(env_id: str, observations: np.ndarray) -> np.ndarray:
    """The peers' task's observations in ours (Reacher-v4: its z, the last, dropped)."""
    if env_id == "Reacher-v5":
        return observations[..., :10]
    return observations


def versions() -> dict[str, str]:
    import gymnasium
    import imitation
    import stable_baselines3
    import torch

    found = {
        "python": platform.python_version(),
        "imitation": imitation.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
    }
    try:
        import mujoco

        found["mujoco"] = mujoco.__version__
    except ImportError:
        pass
    return found


def replay_difference(demo: dict[str, Any]) -> dict[str, Any]:
    """The demonstration's actions replayed open-loop on the peers' task from its reset
    seed, against its observations (in our layout): the largest difference over the
    first 100 steps, the first step where it passes 1e-5 (None if never), and the step
    where the replay ended (None if it lasted). An unstable task (a balanced pole)
    amplifies a difference in the last digits by about 100x a second here."""
    import gymnasium as gym

    env_id = demo["env_id"]
    env = gym.make(PEER_ENV[env_id], max_episode_steps=demo["max_episode_steps"])
    obs, _ = env.reset(seed=demo["reset_seed"])
    diffs = [float(np.max(np.abs(from_peer_obs(env_id, obs) - demo["observations"][0])))]
    discrete = isinstance(env.action_space, gym.spaces.Discrete)
    steps, ended = len(demo["actions"]), None
    for t, action in enumerate(demo["actions"]):
        obs, _, terminated, truncated, _ = env.step(int(action) if discrete else action)
        diffs.append(
            float(np.max(np.abs(from_peer_obs(env_id, obs) - demo["observations"][t + 1])))
        )
        if terminated or (truncated and t + 1 < steps):
            ended = t + 1
            break
    env.close()
    past = [t for t, diff in enumerate(diffs) if diff > 1e-5]
    return {
        "max_abs_diff_100_steps": max(diffs[:101]),
        "first_step_past_1e-5": past[0] if past else None,
        "ended_at": ended,
    }


def trajectory(demo: dict[str, Any]) -> Any:
    from imitation.data import types

    obs = to_peer_obs(demo["env_id"], demo["observations"]).astype(np.float32)
    acts = demo["actions"]
    return types.Trajectory(obs=obs, acts=acts, infos=None, terminal=True)


def train_bc(demo: dict[str, Any], seed: int, epochs: int) -> tuple[Any, int]:
    import gymnasium as gym
    from imitation.algorithms import bc
    from imitation.data import rollout

    env = gym.make(PEER_ENV[demo["env_id"]])
    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        demonstrations=rollout.flatten_trajectories([trajectory(demo)]),
        rng=np.random.default_rng(seed),
        device="cpu",
    )
    trainer.train(n_epochs=epochs, progress_bar=False, log_interval=10**9)
    env.close()
    return trainer.policy, 0


def train_gail(demo: dict[str, Any], seed: int, budget: int) -> tuple[Any, int]:
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.rewards.reward_nets import BasicRewardNet
    from imitation.util.networks import RunningNorm
    from imitation.util.util import make_vec_env
    from stable_baselines3 import PPO
    from stable_baselines3.ppo import MlpPolicy

    steps = len(demo["actions"])
    venv = make_vec_env(
        PEER_ENV[demo["env_id"]],
        rng=np.random.default_rng(seed),
        n_envs=4,
        max_episode_steps=steps,
    )
    learner = PPO(
        env=venv,
        policy=MlpPolicy,
        n_steps=GAIL_ROUND // 4,
        batch_size=64,
        ent_coef=0.0,
        learning_rate=4e-4,
        gamma=0.95,
        n_epochs=5,
        seed=seed,
        device="cpu",
    )
    reward_net = BasicRewardNet(
        observation_space=venv.observation_space,
        action_space=venv.action_space,
        normalize_input_layer=RunningNorm,
    )
    trainer = GAIL(
        demonstrations=[trajectory(demo)],
        demo_batch_size=128,
        gen_replay_buffer_capacity=GAIL_ROUND,
        n_disc_updates_per_round=8,
        venv=venv,
        gen_algo=learner,
        reward_net=reward_net,
        allow_variable_horizon=True,
    )
    trainer.train(max(budget, GAIL_ROUND))
    venv.close()
    return learner.policy, int(learner.num_timesteps)


def roll_out(demo: dict[str, Any], policy: Any, reset_seeds: Sequence[int]) -> np.ndarray:
    """(N, T + 1, obs_dim) observations in our layout, NaN after an early end."""
    import gymnasium as gym

    env_id, steps = demo["env_id"], len(demo["actions"])
    env = gym.make(PEER_ENV[env_id], max_episode_steps=demo["max_episode_steps"])
    out = np.full((len(reset_seeds), steps + 1, demo["observations"].shape[1]), np.nan)
    for i, seed in enumerate(reset_seeds):
        obs, _ = env.reset(seed=int(seed))
        out[i, 0] = from_peer_obs(env_id, obs)
        for t in range(steps):
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            out[i, t + 1] = from_peer_obs(env_id, obs)
            if terminated or truncated:
                break
    env.close()
    return out


def stage_a(args: argparse.Namespace) -> None:
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    demo = load_demo(args.demo)
    name = args.demo.stem
    run_dir = args.out / name / args.label
    run_dir.mkdir(parents=True, exist_ok=True)
    reset_seeds = seeds_arg(args.reset_seeds)

    started = time.perf_counter()
    if args.method == "bc":
        policy, env_steps = train_bc(demo, args.seed, args.bc_epochs)
    else:
        policy, env_steps = train_gail(demo, args.seed, args.budget)
    trained = time.perf_counter()
    observations = roll_out(demo, policy, reset_seeds)
    rolled = time.perf_counter()

    np.savez_compressed(run_dir / "episodes.npz", observations=observations)
    meta = {
        "status": "done",
        "demo": name,
        "env_id": demo["env_id"],
        "peer_env_id": PEER_ENV[demo["env_id"]],
        "method": args.method,
        "label": args.label,
        "budget": args.budget if args.method == "gail" else None,
        "bc_epochs": args.bc_epochs if args.method == "bc" else None,
        "env_steps": env_steps,
        "wall_s": {
            "training": trained - started,
            "rollout": rolled - trained,
        },
        "seed": args.seed,
        "reset_seeds": reset_seeds,
        "episodes": len(reset_seeds),
        "steps": len(demo["actions"]),
        "max_episode_steps": demo["max_episode_steps"],
        "replay": replay_difference(demo),
        "versions": versions(),
        "command": [Path(sys.executable).name, *sys.argv],
    }
    (run_dir / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(
        f"{name} {args.label}: {env_steps} env steps, training {trained - started:.1f} s, "
        f"rollout {rolled - trained:.1f} s -> {run_dir}"
    )


# Stage B: in the project's environment ----------------------------------------------------


def metric_function() -> tuple[Callable[..., dict[str, Any]], str]:
    """The project's own metric (stage B runs in the project's environment)."""
    from sapsom_rs.imitation.metrics import score

    return score, "sapsom_rs.imitation.metrics.score"


def demo_paths(names: Sequence[str] | None) -> list[Path]:
    paths = sorted(DEMOS.glob("*.npz"))
    if names:
        chosen = [DEMOS / f"{name}.npz" for name in names]
        missing = [str(path) for path in chosen if not path.exists()]
        if missing:
            raise SystemExit(f"no such demonstration: {', '.join(missing)}")
        return chosen
    return paths


def sapsom_run(sapsom: Path | None, name: str) -> dict[str, Any] | None:
    if sapsom is None or not (sapsom / name / "results.json").exists():
        return None
    results = json.loads((sapsom / name / "results.json").read_text())
    results["_dir"] = str(sapsom / name)
    return results


def fmt(value: float | None, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def stage_b(args: argparse.Namespace) -> list[dict[str, Any]]:
    score, source = metric_function()
    rows: list[dict[str, Any]] = []
    for path in demo_paths(args.demos):
        demo = load_demo(path)
        name = path.stem
        runs: list[tuple[str, dict[str, Any], np.ndarray | None]] = []
        sapsom = sapsom_run(args.sapsom, name)
        if sapsom is not None:
            episodes = Path(sapsom["_dir"]) / "episodes.npz"
            with np.load(episodes) as data:
                runs.append(("sapsom", sapsom, data["observations"]))
        for label in ("bc", *GAIL_FACTORS):
            meta_path = args.out / name / label / "meta.json"
            if not meta_path.exists():
                continue
            meta = json.loads(meta_path.read_text())
            observations = None
            if meta["status"] == "done":
                with np.load(meta_path.parent / "episodes.npz") as data:
                    observations = data["observations"]
            runs.append((label, meta, observations))
        if sapsom is None:
            where = f"{args.sapsom / name}" if args.sapsom else "no --sapsom folder"
            reason = f"not run: no `sapsom imitate` results.json ({where})"
            rows.append(
                {"demo": name, "env_id": demo["env_id"], "method": "sapsom", "status": "missing"}
                | {"reason": reason}
            )
        for label, meta, observations in runs:
            row: dict[str, Any] = {"demo": name, "env_id": demo["env_id"], "method": label}
            if label == "sapsom":
                row.update(
                    env_steps=meta["training"]["env_steps"],
                    wall_s=meta.get("wall_s"),
                    episodes=len(observations) if observations is not None else None,
                    dir=meta["_dir"],
                )
            else:
                row.update(
                    peer_env_id=meta["peer_env_id"],
                    status=meta["status"],
                    env_steps=meta.get("env_steps"),
                    budget=meta.get("budget"),
                    wall_s=(sum(meta["wall_s"].values()) if "wall_s" in meta else None),
                    training_wall_s=meta.get("wall_s", {}).get("training"),
                    episodes=meta.get("episodes"),
                    replay=meta.get("replay"),
                    reason=meta.get("reason"),
                    versions=meta.get("versions"),
                )
            if observations is not None:
                row.update(
                    score(
                        demo["env_id"],
                        demo["observations"],
                        observations,
                        score_from=demo["score_from"],
                    )
                )
            rows.append(row)
    write_table(args.out, rows, source)
    return rows


def write_table(out: Path, rows: list[dict[str, Any]], source: str) -> None:
    names = {"sapsom": "SapSom (observations only)", "bc": "BC (with actions)"}
    names.update({label: f"GAIL {label[5:]} (with actions)" for label in GAIL_FACTORS})
    lines = [
        "# One-shot imitation: SapSom beside behaviour cloning and GAIL",
        "",
        f"Metric: {source}. RMSE in the task's unit (m; rad for Pendulum's angle) from "
        "each demonstration's score_from on; survival: share of episodes lasting the "
        "demonstration. Wall: training + rollout (SapSom: its results.json wall_s).",
        "",
        "| demo | method | env steps | RMSE | survival | episodes | wall s | note |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for row in rows:
        metric = row.get("metric", "")
        note = row.get("reason") or ""
        if row.get("peer_env_id") and row["peer_env_id"] != row["env_id"]:
            note = f"on {row['peer_env_id']}" + (f"; {note}" if note else "")
        rmse = f"{fmt(row.get('rmse'))} ({metric})" if metric else "-"
        lines.append(
            f"| {row['demo']} | {names.get(row['method'], row['method'])} | "
            f"{row.get('env_steps') if row.get('status', 'done') == 'done' else '-'} | {rmse} | "
            f"{fmt(row.get('survival'), 2)} | {row.get('episodes') or '-'} | "
            f"{fmt(row.get('wall_s'), 1)} | {note} |"
        )
    replays = {
        (row["demo"], row["peer_env_id"]): row["replay"] for row in rows if row.get("replay")
    }
    if replays:
        lines += [
            "",
            "The demonstrations' actions replayed open-loop on the peers' tasks, against the "
            "demonstrated observations:",
            "",
        ]
        for (demo, peer), replay in replays.items():
            past, ended = replay["first_step_past_1e-5"], replay["ended_at"]
            lines.append(
                f"- {demo} on {peer}: largest difference {replay['max_abs_diff_100_steps']:.1e} "
                "over the first 100 steps; "
                + (f"past 1e-5 from step {past}" if past is not None else "within 1e-5 throughout")
                + (f", the episode ended at step {ended}" if ended is not None else "")
            )
    text = "\n".join(lines) + "\n"
    (out / "table.md").write_text(text)
    (out / "table.json").write_text(json.dumps({"metric": source, "rows": rows}, indent=2) + "\n")
    print(text)


# The driver -----------------------------------------------------------------------------


def sapsom_steps(args: argparse.Namespace, env_id: str, sapsom: dict[str, Any] | None) -> int:
    if sapsom is not None and sapsom["training"].get("env_steps") is not None:
        return int(sapsom["training"]["env_steps"])
    given = dict(item.split("=", 1) for item in args.sapsom_steps)
    if env_id in given:
        return int(given[env_id])
    if args.solve_dir is not None:
        results = args.solve_dir / env_id / "results.json"
        if not results.exists():
            command = [sys.executable, "-m", "sapsom_rs", "solve", env_id, "--seed", str(args.seed)]
            command += ["--out", str(results.parent), "--episodes", "5", "--no-figures"]
            print("running", " ".join(command), flush=True)
            subprocess.run(["nice", "-n", "10", *command, "--no-progress"], check=True)
        return int(json.loads(results.read_text())["training"]["env_steps"])
    raise SystemExit(
        f"{env_id}: SapSom's environment steps unknown: give --sapsom (a `sapsom imitate` "
        f"run), --sapsom-steps {env_id}=N or --solve-dir (`sapsom solve` runs)"
    )


def run_sapsom(args: argparse.Namespace, demo_path: Path, env_id: str) -> None:
    """Runs `sapsom imitate` on the demonstration, where this build of sapsom has it."""
    probe = [sys.executable, "-m", "sapsom_rs", "imitate", "--help"]
    if subprocess.run(probe, capture_output=True).returncode != 0:
        print(f"{demo_path.stem}: SapSom not run: this build of sapsom has no imitate command")
        return
    out = args.sapsom / demo_path.stem
    command = [sys.executable, "-m", "sapsom_rs", "imitate", env_id, "--demo", str(demo_path)]
    command += ["--seed", str(args.seed), "--out", str(out)]
    print("running", " ".join(command), flush=True)
    subprocess.run(["nice", "-n", "10", *command], check=True)


def stage_a_command(args: argparse.Namespace, demo_path: Path, label: str) -> list[str]:
    command = [str(args.peers_python), str(Path(__file__).resolve()), "peers"]
    command += ["--demo", str(demo_path), "--out", str(args.out), "--seed", str(args.seed)]
    command += ["--label", label, "--bc-epochs", str(args.bc_epochs)]
    return command


def driver(args: argparse.Namespace) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    for demo_path in demo_paths(args.demos):
        demo = load_demo(demo_path)
        env_id, name = demo["env_id"], demo_path.stem
        if args.run_sapsom and args.sapsom and sapsom_run(args.sapsom, name) is None:
            run_sapsom(args, demo_path, env_id)
        sapsom = sapsom_run(args.sapsom, name)
        reset_seeds = sapsom["reset_seeds"] if sapsom else seeds_arg(args.reset_seeds)
        steps = sapsom_steps(args, env_id, sapsom)
        seeds_text = ",".join(str(seed) for seed in reset_seeds)
        for label in ("bc", *GAIL_FACTORS):
            if label not in args.methods:
                continue
            run_dir = args.out / name / label
            if (run_dir / "meta.json").exists() and not args.force:
                kept = json.loads((run_dir / "meta.json").read_text())
                if kept["reset_seeds"] == list(reset_seeds):
                    print(f"{name} {label}: kept {run_dir}")
                    continue
                print(f"{name} {label}: redone (its reset seeds are not these)")
            command = [*stage_a_command(args, demo_path, label), "--reset-seeds", seeds_text]
            if label == "bc":
                command += ["--method", "bc"]
            else:
                budget = GAIL_FACTORS[label] * steps
                command += ["--method", "gail", "--budget", str(budget)]
                reason = too_long(args, name, budget)
                if reason:
                    skip(run_dir, name, env_id, label, budget, reset_seeds, reason)
                    continue
            if run_dir.exists():
                shutil.rmtree(run_dir)
            run_dir.mkdir(parents=True)
            print(f"{name} {label}:", " ".join(command), flush=True)
            with open(run_dir / "log.txt", "w") as log:
                done = subprocess.run(
                    ["nice", "-n", "10", *command], stdout=log, stderr=subprocess.STDOUT
                )
            if done.returncode != 0:
                tail = (run_dir / "log.txt").read_text().splitlines()[-5:]
                raise SystemExit(f"{name} {label} failed ({done.returncode}):\n" + "\n".join(tail))
            print((run_dir / "log.txt").read_text().splitlines()[-1], flush=True)
    stage_b(args)


def too_long(args: argparse.Namespace, name: str, budget: int) -> str | None:
    """Why a GAIL budget is not run: its time predicted from the 10x run's training
    throughput on this machine is past --max-minutes."""
    measured = args.out / name / "gail-10x" / "meta.json"
    if not measured.exists():
        return None
    meta = json.loads(measured.read_text())
    if meta["status"] != "done":
        return None
    rate = meta["env_steps"] / meta["wall_s"]["training"]
    predicted = max(budget, GAIL_ROUND) / rate / 60
    if predicted <= args.max_minutes:
        return None
    return (
        f"not run: {budget} steps at the 10x run's {rate:.0f} steps/s would take about "
        f"{predicted:.0f} min of training, past the {args.max_minutes:g} min limit"
    )


def skip(
    run_dir: Path,
    name: str,
    env_id: str,
    label: str,
    budget: int,
    reset_seeds: list[int],
    reason: str,
) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    meta = {
        "status": "skipped",
        "demo": name,
        "env_id": env_id,
        "peer_env_id": PEER_ENV[env_id],
        "method": "gail",
        "label": label,
        "budget": budget,
        "reset_seeds": reset_seeds,
        "reason": reason,
    }
    (run_dir / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"{name} {label}: {reason}", flush=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="stage", required=True)

    peers = sub.add_parser("peers", help="stage A (in .venv-peers): one method, one demo")
    peers.add_argument("--demo", type=Path, required=True)
    peers.add_argument("--method", choices=["bc", "gail"], required=True)
    peers.add_argument("--budget", type=int, default=0, help="GAIL's environment steps")
    peers.add_argument("--label", required=True, help="the run's folder: bc, gail-10x, ...")
    peers.add_argument("--bc-epochs", type=int, default=200)
    peers.add_argument("--reset-seeds", default="1000-1019")
    peers.add_argument("--seed", type=int, default=10)
    peers.add_argument("--out", type=Path, required=True)

    for name, help_text in (
        ("table", "stage B (project venv): score the runs, write table.md/.json"),
        ("run", "both stages end to end (project venv)"),
    ):
        stage = sub.add_parser(name, help=help_text)
        stage.add_argument("--out", type=Path, required=True)
        stage.add_argument(
            "--sapsom", type=Path, help="folder of `sapsom imitate` runs, one per demo"
        )
        stage.add_argument("--demos", nargs="*", help="demo names (default: all)")
        if name == "run":
            stage.add_argument("--peers-python", type=Path, default=ROOT / ".venv-peers/bin/python")
            stage.add_argument("--methods", nargs="*", default=["bc", *GAIL_FACTORS])
            stage.add_argument("--reset-seeds", default="1000-1019")
            stage.add_argument("--sapsom-steps", nargs="*", default=[], metavar="ENV=N")
            stage.add_argument("--solve-dir", type=Path, help="folder of `sapsom solve` runs")
            stage.add_argument("--run-sapsom", action="store_true")
            stage.add_argument("--bc-epochs", type=int, default=200)
            stage.add_argument("--seed", type=int, default=10)
            stage.add_argument("--max-minutes", type=float, default=30.0)
            stage.add_argument("--force", action="store_true", help="redo runs already written")
    args = parser.parse_args(argv)
    if args.stage == "peers":
        stage_a(args)
    elif args.stage == "table":
        stage_b(args)
    else:
        driver(args)


if __name__ == "__main__":
    main()
