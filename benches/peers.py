"""A side-by-side with reward-trained agents on this machine: SapSom beside rl-zoo3's.

For each task of the registry (:mod:`sapsom_rs.tasks`) and each seed, in one process:

- SapSom: ``sapsom solve``'s run (:func:`sapsom_rs.tasks.solve.run`: the task's
  recipe, no reward), evaluated on ``--episodes`` episodes;
- the reward-trained peer: the algorithm and hyperparameters rl-baselines3-zoo
  has for the task (:data:`ZOO`, written out below with the zoo file and key
  they come from; the zoo itself is not needed), trained with stable-baselines3
  on the CPU with the same seed, for ``--steps``: ``zoo`` (the zoo's
  ``n_timesteps``), ``same`` (the environment steps SapSom learned from on that
  seed, rounded up to a multiple of ``n_envs``) or a number (stable-baselines3
  completes its last rollout, PPO's ``n_steps`` or DQN's ``train_freq`` per
  environment, so the steps it trained on are reported). It is evaluated
  deterministically on SapSom's evaluation resets
  (``seeds_for(seed, "evaluation", episodes)``), one episode per reset seed on
  ``gymnasium.make(env_id, max_episode_steps=task.max_steps)``, acting on the
  environment's own action space (SapSom acts on the task's discretization,
  held for the task's action repeat).

Wall times: SapSom's is its whole ``solve`` run (training, its evaluation, and
the random-policy and tabular Q-learning baselines ``solve`` runs beside it: an
upper bound), the peer's is its training (environments and model built) plus
its evaluation (one untimed build per task first: torch's first use took 2.5 s
here); training walls are given beside. The advantage is the peer's wall over
SapSom's, summed over the seeds. BLAS runs on one thread and torch on
``--torch-threads`` (default 1), as SapSom's core does.

Prints a Markdown table (mean over the seeds [min .. max]); ``--json`` writes
the per-seed numbers. Needs the ``peers`` extra (and ``tasks`` for MuJoCo)::

    python benches/peers.py --env InvertedPendulum-v5 CartPole-v1 --seeds 10-14 --steps same
    python benches/peers.py --env InvertedPendulum-v5 --seeds 10-12 --steps 20000
    python benches/peers.py --env CartPole-v1 --seeds 10-11 --steps zoo --json /tmp/peers.json
    python benches/peers.py --check-zoo    # ZOO against an installed rl_zoo3's files
"""

from __future__ import annotations

import os

# Before numpy is imported: one BLAS thread (benches/compare.py: two threads
# made one rank-1 update 700x slower on a 2-core machine).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from dataclasses import asdict, dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import sapsom_rs  # noqa: E402
import stable_baselines3 as sb3  # noqa: E402
import torch  # noqa: E402
from sapsom_rs.env import Episode, register_namespace, seeds_for  # noqa: E402
from sapsom_rs.studies.grid import parse_seeds  # noqa: E402
from sapsom_rs.tasks import TASKS, Task, get  # noqa: E402
from sapsom_rs.tasks.solve import SolveConfig, run  # noqa: E402
from stable_baselines3.common.base_class import BaseAlgorithm  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.noise import NormalActionNoise  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv, VecNormalize  # noqa: E402

ALGORITHMS: dict[str, type[BaseAlgorithm]] = {
    "dqn": sb3.DQN,
    "ppo": sb3.PPO,
    "sac": sb3.SAC,
    "td3": sb3.TD3,
}


@dataclass(frozen=True)
class ZooSettings:
    """One entry of rl-baselines3-zoo: the algorithm (its ``hyperparams/<algo>.yml``),
    the entry's key and the entry as the file writes it (``lin_X``: a linear
    schedule from X to 0; ``normalize``: VecNormalize on observations and
    rewards, with the entry's gamma; ``noise_type``/``noise_std``: action noise),
    except ``policy_kwargs``, a dict here and a string there."""

    algo: str
    key: str
    hyperparams: dict[str, Any] = field(default_factory=dict)
    #: False for a task the zoo has no entry for: stable-baselines3's defaults
    #: (``key`` names them), which ``--check-zoo`` does not compare.
    zoo: bool = True

    @property
    def n_envs(self) -> int:
        return int(self.hyperparams.get("n_envs", 1))

    @property
    def n_timesteps(self) -> int:
        return int(self.hyperparams["n_timesteps"])

    @property
    def label(self) -> str:
        return f"{self.algo.upper()} ({'rl-zoo3' if self.zoo else 'stable-baselines3 defaults'})"

    @property
    def named(self) -> str:
        """Where the settings come from, as the notes say it."""
        return f"{self.algo}.yml's {self.key!r} settings" if self.zoo else self.key


#: dqn.yml's settings for Acrobot-v1 and for LunarLander-v3: the same under both keys.
DQN_ACROBOT_LUNAR: dict[str, Any] = {
    "n_timesteps": 100_000,
    "policy": "MlpPolicy",
    "learning_rate": 6.3e-4,
    "batch_size": 128,
    "buffer_size": 50_000,
    "learning_starts": 0,
    "gamma": 0.99,
    "target_update_interval": 250,
    "train_freq": 4,
    "gradient_steps": -1,
    "exploration_fraction": 0.12,
    "exploration_final_eps": 0.1,
    "policy_kwargs": {"net_arch": [256, 256]},
}

#: The zoo's settings per task: rl_zoo3 2.9.2, ``rl_zoo3/hyperparams/<algo>.yml``.
ZOO: dict[str, ZooSettings] = {
    # dqn.yml, key "CartPole-v1"
    "CartPole-v1": ZooSettings(
        "dqn",
        "CartPole-v1",
        {
            "n_timesteps": 50_000,
            "policy": "MlpPolicy",
            "learning_rate": 2.3e-3,
            "batch_size": 64,
            "buffer_size": 100_000,
            "learning_starts": 1000,
            "gamma": 0.99,
            "target_update_interval": 10,
            "train_freq": 256,
            "gradient_steps": 128,
            "exploration_fraction": 0.16,
            "exploration_final_eps": 0.04,
            "policy_kwargs": {"net_arch": [256, 256]},
        },
    ),
    # dqn.yml, key "MountainCar-v0"
    "MountainCar-v0": ZooSettings(
        "dqn",
        "MountainCar-v0",
        {
            "n_timesteps": 120_000,
            "policy": "MlpPolicy",
            "learning_rate": 4e-3,
            "batch_size": 128,
            "buffer_size": 10_000,
            "learning_starts": 1000,
            "gamma": 0.98,
            "target_update_interval": 600,
            "train_freq": 16,
            "gradient_steps": 8,
            "exploration_fraction": 0.2,
            "exploration_final_eps": 0.07,
            "policy_kwargs": {"net_arch": [256, 256]},
        },
    ),
    # dqn.yml, key "Acrobot-v1"
    "Acrobot-v1": ZooSettings(
        "dqn",
        "Acrobot-v1",
        DQN_ACROBOT_LUNAR,
    ),
    # dqn.yml, key "LunarLander-v3"
    "LunarLander-v3": ZooSettings(
        "dqn",
        "LunarLander-v3",
        DQN_ACROBOT_LUNAR,
    ),
    # ppo.yml, key "InvertedPendulum-v2" (the zoo has no v4 or v5 entry)
    "InvertedPendulum-v5": ZooSettings(
        "ppo",
        "InvertedPendulum-v2",
        {
            "normalize": True,
            "n_envs": 1,
            "policy": "MlpPolicy",
            "n_timesteps": 1_000_000,
            "batch_size": 64,
            "n_steps": 32,
            "gamma": 0.999,
            "learning_rate": 0.000222425,
            "ent_coef": 1.37976e-07,
            "clip_range": 0.4,
            "n_epochs": 5,
            "gae_lambda": 0.9,
            "max_grad_norm": 0.3,
            "vf_coef": 0.19816,
        },
    ),
    # ppo.yml, key "InvertedDoublePendulum-v2" (the zoo has no v4 or v5 entry)
    "InvertedDoublePendulum-v5": ZooSettings(
        "ppo",
        "InvertedDoublePendulum-v2",
        {
            "normalize": True,
            "n_envs": 1,
            "policy": "MlpPolicy",
            "n_timesteps": 1_000_000,
            "batch_size": 512,
            "n_steps": 128,
            "gamma": 0.98,
            "learning_rate": 0.000155454,
            "ent_coef": 1.05057e-06,
            "clip_range": 0.4,
            "n_epochs": 10,
            "gae_lambda": 0.8,
            "max_grad_norm": 0.5,
            "vf_coef": 0.695929,
        },
    ),
    # ppo.yml, key "Reacher-v2" (the zoo has no v4 or v5 entry)
    "Reacher-v5": ZooSettings(
        "ppo",
        "Reacher-v2",
        {
            "normalize": True,
            "n_envs": 1,
            "policy": "MlpPolicy",
            "n_timesteps": 1_000_000,
            "batch_size": 32,
            "n_steps": 512,
            "gamma": 0.9,
            "learning_rate": 0.000104019,
            "ent_coef": 7.52585e-08,
            "clip_range": 0.3,
            "n_epochs": 5,
            "gae_lambda": 1.0,
            "max_grad_norm": 0.9,
            "vf_coef": 0.950368,
        },
    ),
    # sac.yml, key "Pendulum-v1" (td3.yml has one too; SAC is the task's reference figure)
    "Pendulum-v1": ZooSettings(
        "sac",
        "Pendulum-v1",
        {"n_timesteps": 20_000, "policy": "MlpPolicy", "learning_rate": 1e-3},
    ),
    # sac.yml, key "MountainCarContinuous-v0"
    "MountainCarContinuous-v0": ZooSettings(
        "sac",
        "MountainCarContinuous-v0",
        {
            "n_timesteps": 50_000,
            "policy": "MlpPolicy",
            "learning_rate": 3e-4,
            "buffer_size": 50_000,
            "batch_size": 512,
            "ent_coef": 0.1,
            "train_freq": 32,
            "gradient_steps": 32,
            "gamma": 0.9999,
            "tau": 0.01,
            "learning_starts": 0,
            "use_sde": True,
            "policy_kwargs": {"log_std_init": -3.67, "net_arch": [64, 64]},
        },
    ),
    # The zoo has no dm_control entry: SAC with stable-baselines3's defaults, for the
    # 500,000 steps after which published state-based agents score about 800 to 870.
    "dm_control/cartpole-swingup-v0": ZooSettings(
        "sac",
        "stable-baselines3's SAC defaults",
        {"n_timesteps": 500_000, "policy": "MlpPolicy"},
        zoo=False,
    ),
}


@dataclass(frozen=True)
class Linear:
    """rl-zoo3's ``lin_X``: X times the progress remaining (X at the start, 0 at the end)."""

    initial: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial


def zoo_differences() -> list[str]:
    """Where :data:`ZOO` differs from the installed rl_zoo3's hyperparameter files."""
    import rl_zoo3  # type: ignore[import-untyped]
    import yaml  # type: ignore[import-untyped]

    folder = Path(rl_zoo3.__file__).parent / "hyperparams"
    out = []
    for env_id, settings in ZOO.items():
        if not settings.zoo:
            continue
        with open(folder / f"{settings.algo}.yml") as f:
            entry = yaml.safe_load(f).get(settings.key)
        if entry is None:
            out.append(f"{env_id}: {settings.algo}.yml has no {settings.key!r}")
            continue
        theirs = {
            # the zoo evaluates this string itself (exp_manager.py)
            k: eval(v, {"__builtins__": {}, "dict": dict}) if k == "policy_kwargs" else v
            for k, v in entry.items()
        }
        for k in sorted(set(theirs) | set(settings.hyperparams)):
            ours, zoo = settings.hyperparams.get(k), theirs.get(k)
            if ours != zoo:
                out.append(
                    f"{env_id}: {settings.algo}.yml {settings.key!r} {k}: {zoo!r}, ours {ours!r}"
                )
    return out


def flattened(env_id: str) -> type[gymnasium.wrappers.FlattenObservation] | None:
    """``FlattenObservation`` for an environment whose observation is a dict
    (dm_control's: the peers' MLPs take a vector; flattened, it is the task's
    state, the dict's entries in the order of their keys), else None."""
    register_namespace(env_id)
    env = gymnasium.make(env_id)
    structured = isinstance(env.observation_space, gymnasium.spaces.Dict)
    env.close()
    return gymnasium.wrappers.FlattenObservation if structured else None


def budget(steps: str, settings: ZooSettings, sapsom_steps: int) -> int:
    """The peer's environment steps for ``--steps``."""
    if steps == "zoo":
        return settings.n_timesteps
    if steps == "same":
        return math.ceil(sapsom_steps / settings.n_envs) * settings.n_envs
    return int(steps)


def build(
    settings: ZooSettings, env_id: str, seed: int
) -> tuple[BaseAlgorithm, VecNormalize | None]:
    """The peer as rl-zoo3's ``train.py`` builds it (its environments seeded
    ``seed``, ``seed + 1``, ...) and its VecNormalize, if the zoo normalizes."""
    hp = dict(settings.hyperparams)
    for key in ("n_envs", "n_timesteps"):
        hp.pop(key, None)
    normalize = bool(hp.pop("normalize", False))
    policy = hp.pop("policy")
    for k, v in hp.items():
        if isinstance(v, str) and v.startswith("lin_"):
            hp[k] = Linear(float(v.removeprefix("lin_")))
    env: VecEnv = make_vec_env(
        env_id, n_envs=settings.n_envs, seed=seed, wrapper_class=flattened(env_id)
    )
    if "noise_type" in hp:
        if hp.pop("noise_type") != "normal":
            raise ValueError(f"{env_id}: only the zoo's normal action noise is implemented")
        n = int(np.prod(env.action_space.shape))
        hp["action_noise"] = NormalActionNoise(np.zeros(n), hp.pop("noise_std") * np.ones(n))
    norm = None
    if normalize:
        env = norm = VecNormalize(env, gamma=hp.get("gamma", 0.99))
    model = ALGORITHMS[settings.algo](policy, env, seed=seed, device="cpu", verbose=0, **hp)
    return model, norm


def evaluate_peer(
    model: BaseAlgorithm, norm: VecNormalize | None, task: Task, seeds: Sequence[int]
) -> dict[str, Any]:
    """Deterministic episodes, one per reset seed, on the task's environment
    with its time limit (observations normalized by the training statistics, frozen)."""
    env = gymnasium.make(task.env_id, max_episode_steps=task.max_steps)
    flatten = flattened(task.env_id)
    if flatten is not None:
        env = flatten(env)
    discrete = isinstance(env.action_space, gymnasium.spaces.Discrete)
    returns, successes = [], []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        states, actions, rewards = [obs], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            seen = norm.normalize_obs(obs) if norm is not None else obs
            action, _ = model.predict(seen, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(int(action) if discrete else action)
            states.append(obs)
            actions.append(action)
            rewards.append(float(reward))
        episode = Episode(
            states=np.asarray(states, dtype=np.float32),
            actions=np.asarray(actions if discrete else np.zeros(len(actions)), dtype=np.int64),
            terminated=bool(terminated),
            rewards=np.asarray(rewards),
            inputs=None if discrete else np.asarray(actions, dtype=np.float64),
        )
        returns.append(float(np.sum(rewards)))
        successes.append(task.success(episode))
    env.close()
    return {
        "returns": returns,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "success_rate": float(np.mean(successes)),
    }


def one_seed(task: Task, seed: int, episodes: int, steps: str) -> dict[str, Any]:
    """SapSom's and the peer's numbers for one seed."""
    results, _ = run(SolveConfig(task.env_id, seed=seed, episodes=episodes), progress=False)
    ev, training = results["evaluation"], results["training"]
    ours = {
        "agent": f"SapSom ({results['task']['recipe']['name']} recipe, no reward)",
        "mean_return": ev["mean_return"],
        "std_return": ev["std_return"],
        "success_rate": ev["success_rate"],
        "env_steps": training["env_steps"],
        "train_wall_s": training["wall_s"],
        "wall_s": results["wall_s"],
    }
    settings = ZOO[task.env_id]
    total = budget(steps, settings, training["env_steps"])
    started = time.perf_counter()
    model, norm = build(settings, task.env_id, seed)
    model.learn(total_timesteps=total)
    trained = time.perf_counter()
    if norm is not None:
        norm.training = False
    scores = evaluate_peer(model, norm, task, seeds_for(seed, "evaluation", episodes))
    finished = time.perf_counter()
    peer = {
        "agent": settings.label,
        "zoo": f"{settings.algo}.yml {settings.key}" if settings.zoo else None,
        "budget": total,
        **scores,
        "env_steps": int(model.num_timesteps),
        "train_wall_s": trained - started,
        "wall_s": finished - started,
    }
    return {"env_id": task.env_id, "seed": seed, "sapsom": ours, "peer": peer}


def spread(values: Sequence[float], digits: int) -> str:
    """``mean [min .. max]``."""
    return (
        f"{np.mean(values):.{digits}f} [{np.min(values):.{digits}f} .. {np.max(values):.{digits}f}]"
    )


def ratio(theirs: Sequence[float], ours: Sequence[float]) -> str:
    """``sum(theirs) / sum(ours)``, as ``12.3x`` (two significant digits below 1)."""
    x = sum(theirs) / sum(ours)
    return f"{x:.1f}x" if x >= 1 else f"{x:.2g}x"


def table(rows: list[dict[str, Any]], steps: str) -> str:
    """The Markdown table: per task, SapSom's row and the peer's."""
    out = [
        "| task | agent | mean return | environment steps | wall time (s) to its result "
        "(training) | SapSom's wall-time advantage (training) |",
        "|---|---|---|---|---|---|",
    ]
    notes = []
    for env_id in dict.fromkeys(r["env_id"] for r in rows):
        mine = [r for r in rows if r["env_id"] == env_id]
        walls = {who: [r[who]["wall_s"] for r in mine] for who in ("sapsom", "peer")}
        trains = {who: [r[who]["train_wall_s"] for r in mine] for who in ("sapsom", "peer")}
        for who in ("sapsom", "peer"):
            first = mine[0][who]
            advantage = (
                "-"
                if who == "sapsom"
                else f"{ratio(walls['peer'], walls['sapsom'])} "
                f"({ratio(trains['peer'], trains['sapsom'])})"
            )
            out.append(
                f"| {env_id} | {first['agent']} | "
                f"{spread([r[who]['mean_return'] for r in mine], 1)} | "
                f"{spread([r[who]['env_steps'] for r in mine], 0)} | "
                f"{np.mean(walls[who]):.1f} ({np.mean(trains[who]):.1f}) | {advantage} |"
            )
        task, zoo = get(env_id), ZOO[env_id]
        space = gymnasium.make(env_id).action_space
        listed = None if task.actions is None else ", ".join(map(action_text, task.actions))
        if listed is None:
            ours = f"the environment's {space.n} actions"
        elif task.recipe.planning.is_continuous:
            ours = f"continuous actions in that space, having explored with the actions {listed}"
        else:
            ours = f"the actions {listed}"
        if task.action_repeat > 1:
            ours += f", each held {task.action_repeat} steps"
        notes.append(
            f"- {env_id}: {zoo.label} has {zoo.named}; it acts on "
            f"the environment's action space ({space}), SapSom on {ours}; "
            f"seeds {', '.join(str(r['seed']) for r in mine)}, "
            f"{task.max_steps}-step episodes."
        )
    budget_text = {
        "zoo": "the zoo's n_timesteps",
        "same": "SapSom's environment steps on the seed (up to a multiple of n_envs)",
    }.get(steps, f"{steps} environment steps")
    return "\n".join(
        [
            *out,
            "",
            f"Peer budget: {budget_text}. Evaluation: {rows[0]['episodes']} episodes per seed, "
            "on SapSom's evaluation resets (deterministic peer). SapSom's wall is its whole "
            "`solve` run, with the random and Q-learning baselines it runs beside (an upper "
            "bound); the peer's is training plus evaluation. Advantage: the peer's wall over "
            "SapSom's, summed over the seeds.",
            *notes,
        ]
    )


def action_text(action: float | Sequence[float]) -> str:
    """One model action as the notes print it: ``-3`` or ``(0.1, -0.1)``."""
    if isinstance(action, int | float):
        return f"{action:g}"
    return "(" + ", ".join(f"{a:g}" for a in action) + ")"


def makeable(env_id: str) -> bool:
    """Whether gymnasium makes ``env_id`` here (MuJoCo's need the ``tasks`` extra)."""
    try:
        register_namespace(env_id)
        gymnasium.make(env_id).close()
    except Exception as err:  # a missing dependency shows as any of several errors
        print(f"skipping {env_id}: {type(err).__name__}: {err}", file=sys.stderr)
        return False
    return True


def steps_arg(text: str) -> str:
    if text in ("zoo", "same") or (text.isdigit() and int(text) > 0):
        return text
    raise argparse.ArgumentTypeError(f"--steps takes zoo, same or a number, not {text!r}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=None, help="default: every task made here")
    parser.add_argument("--seeds", type=parse_seeds, default=parse_seeds("10-14"))
    parser.add_argument("--steps", type=steps_arg, default="zoo", help="zoo, same or a number")
    parser.add_argument("--episodes", type=int, default=20, help="evaluation episodes per seed")
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--json", type=Path, default=None, help="write the per-seed numbers here")
    parser.add_argument("--check-zoo", action="store_true", help="compare ZOO with rl_zoo3's")
    args = parser.parse_args()
    if args.check_zoo:
        differences = zoo_differences()
        print("\n".join(differences) or "ZOO matches the installed rl_zoo3's hyperparameters")
        sys.exit(1 if differences else 0)
    env_ids = args.env or [e for e in TASKS if e in ZOO and makeable(e)]
    for env_id in env_ids:
        get(env_id)
        if env_id not in ZOO:
            parser.error(f"no rl-zoo3 settings are written here for {env_id}")
    torch.set_num_threads(args.torch_threads)
    # The zoo's InvertedPendulum batch (64) exceeds its rollout (32): SB3 warns, the zoo trains so.
    warnings.filterwarnings("ignore", message="You have specified a mini-batch size")
    rows = []
    for env_id in env_ids:
        build(ZOO[env_id], env_id, 0)  # untimed: torch's and the environment's first use
        for seed in args.seeds:
            row = {
                **one_seed(get(env_id), seed, args.episodes, args.steps),
                "episodes": args.episodes,
            }
            rows.append(row)
            s, p = row["sapsom"], row["peer"]
            print(
                f"{env_id} seed {seed}: SapSom {s['mean_return']:.1f} ({s['env_steps']} steps, "
                f"{s['wall_s']:.1f} s); {p['agent']} {p['mean_return']:.1f} "
                f"({p['env_steps']} steps, {p['wall_s']:.1f} s)",
                file=sys.stderr,
            )
    if args.json is not None:
        versions = {
            "python": platform.python_version(),
            "sapsom_rs": getattr(sapsom_rs, "__version__", None),
            "stable_baselines3": sb3.__version__,
            "torch": torch.__version__,
            "gymnasium": gymnasium.__version__,
        }
        config = {k: v for k, v in vars(args).items() if k not in ("json", "check_zoo")}
        zoo = {e: asdict(ZOO[e]) for e in env_ids}
        document = {"config": config, "versions": versions, "zoo": zoo, "runs": rows}
        args.json.write_text(json.dumps(document, indent=1, default=list) + "\n")
    print(table(rows, args.steps))


if __name__ == "__main__":
    main()
