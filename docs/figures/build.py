"""The documentation's figures: every image the site and the README embed, drawn
again by the project's own commands and compressed into ``docs/assets/``.

    make figures                                    # every job, then the pages
    python docs/figures/build.py --only reproduce CartPole-v1
    python docs/figures/build.py --reuse            # compress the last runs again
    python docs/figures/build.py --pages            # only rewrite the pages' figure blocks

Each job is one ``sapsom`` command with its seed and budget written out below
(:func:`all_jobs`): ``sapsom reproduce`` for the paper's figures, ``sapsom solve``
for every registered task (``sapsom_rs.tasks.TASKS``), and :data:`EXTRA_JOBS`. The
commands write their full-size outputs into ``--runs`` (``results/docs-figures``,
not committed); this script keeps the ones the pages show, compresses them
(palette PNGs; GIFs with fewer, smaller frames and one palette) into
``docs/assets/JOB/``, and writes ``docs/assets/figures.json``: for each job its
command, seed, budget, date and the numbers of its run (read from the run's
``results.json``).

The pages hold the figures between markers that this script rewrites from
``figures.json`` (so every caption names the command that drew the image and
every number comes from its run):

    <!-- figure: reproduce/fig2_intuitive_physics.png -->  ...  <!-- /figure -->
    <!-- task-figures -->  ...  <!-- /task-figures -->      (each task's GIF and codebook)
    <!-- gallery -->  ...  <!-- /gallery -->                (one tile per task)

``sapsom solve`` draws ``episode.gif`` (the real episode beside the one the model
imagines) for the tasks whose environment state it can set; for the others this
script replays the same run's first evaluated episode (its reset seed and its
actions) in the environment's own renderer, checks that every observation comes
out as recorded, and keeps those frames.

``mkdocs build`` runs no experiment: it only reads what this script committed.
MuJoCo renders off-screen through EGL here (``MUJOCO_GL=egl`` unless set).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
ASSETS = DOCS / "assets"
MANIFEST = ASSETS / "figures.json"
RUNS = ROOT / "results" / "docs-figures"
#: The pages whose figure blocks this script writes (README.md is outside docs/).
PAGES = (*sorted(DOCS.rglob("*.md")), ROOT / "README.md")

# -- what is drawn -------------------------------------------------------------------------


@dataclass(frozen=True)
class Image:
    """One output of a job kept for the pages: ``source`` in the run's folder,
    written as ``docs/assets/JOB/<name>``; ``text`` says what it shows (the
    caption's first sentence)."""

    source: str
    text: str
    name: str = ""
    #: PNGs wider than this are scaled down (pixels).
    max_width: int = 1500
    #: GIFs: at most this many frames, this wide (two thirds of it for a single
    #: view, the real episode without the imagined one), from this many colours.
    frames: int = 48
    width: int = 480
    colors: int = 64
    #: GIFs: what the animation shows, where the caption is ``text`` itself
    #: (empty: a ``sapsom solve`` episode, real beside imagined or replayed).
    animation: str = ""

    @property
    def target(self) -> str:
        return self.name or self.source


def no_numbers(results: dict[str, Any]) -> dict[str, Any]:
    return {}


def no_detail(numbers: dict[str, Any]) -> str:
    return ""


@dataclass(frozen=True)
class Job:
    """One ``sapsom`` command (``argv``; ``{out}`` is its run folder) and the
    images kept from it. ``seed`` and ``budget`` are stated in every caption,
    ``budget`` followed by ``detail`` of what ``numbers`` read from the run's
    ``results`` file (the figures of the run the captions quote); ``tile``
    puts the job on the gallery page (``sapsom solve`` jobs, with ``env_id``)."""

    name: str
    argv: tuple[str, ...]
    seed: int
    budget: str
    images: tuple[Image, ...]
    numbers: Callable[[dict[str, Any]], dict[str, Any]] = no_numbers
    detail: Callable[[dict[str, Any]], str] = no_detail
    results: str = "results.json"
    env_id: str | None = None
    tile: bool = False

    def command(self) -> str:
        """The command as a user types it (the run folder as ``DIR``)."""
        return "sapsom " + " ".join("DIR" if a == "{out}" else a for a in self.argv if a)


def solve_numbers(results: dict[str, Any]) -> dict[str, Any]:
    """What the captions and tiles quote from a ``sapsom solve`` run."""
    ev = results["evaluation"]
    return {
        "env_id": results["env_id"],
        "description": results["task"]["description"],
        "mean_return": round(ev["mean_return"], 2),
        "std_return": round(ev["std_return"], 2),
        "success_rate": round(ev["success_rate"], 3),
        "episodes": ev["episodes"],
        "env_steps": results["training"]["env_steps"],
        "training_s": round(results["training"]["wall_s"], 1),
        "wall_s": round(results["wall_s"], 1),
        "random_return": round(results["baselines"]["random"]["mean_return"], 2),
        "target_return": results["task"]["target_return"],
    }


def reproduce_numbers(results: dict[str, Any]) -> dict[str, Any]:
    """What the captions quote from ``sapsom reproduce``'s ``results.json``."""
    training = results["training"]
    return {
        "backend": results["backend"],
        "pretrain_episodes": training["episodes_pretrain"],
        "train_episodes": training["episodes_train"],
        "states": training["steps"],
        "wall_s": round(results["timings"]["total"], 1),
    }


def reproduce_detail(n: dict[str, Any]) -> str:
    return (
        f": {n['pretrain_episodes']:,} pretraining and {n['train_episodes']:,} "
        f"joint-training episodes, {n['states']:,} states"
    )


def solve_detail(n: dict[str, Any]) -> str:
    return f"; {n['env_steps']:,} environment steps of learning"


#: ``sapsom reproduce``: the paper's seven experiments and the improved agent, seed 0.
REPRODUCE_SEED = 0
REPRODUCE = Job(
    name="reproduce",
    argv=(
        "reproduce",
        "--seed",
        str(REPRODUCE_SEED),
        "--workers",
        "1",
        "--out",
        "{out}",
    ),
    seed=REPRODUCE_SEED,
    budget="gymnasium's CartPole, the paper's protocols and schedule",
    numbers=reproduce_numbers,
    detail=reproduce_detail,
    images=(
        Image(
            "training.png",
            "Training: quantization error, neighbourhood width and "
            "transition error per episode (pretraining, then joint training).",
        ),
        Image(
            "fig2_intuitive_physics.png",
            "Fig 2: the one-step motion in the theta - theta_dot plane at the states of five "
            "random episodes: (a) the real motion against the one predicted for the same state "
            "and action (prediction by mode), (b) the motion predicted under a virtual left and "
            "right push.",
        ),
        Image(
            "fig2_intuitive_physics_local_linear.png",
            "Fig 2 drawn by the local linear readout: the same motion predicted within each unit.",
        ),
        Image(
            "fig3a_frames.png",
            "Fig 3a: CartPole from one start under left pushes, "
            "real (top) against imagined (bottom), rendered by gymnasium.",
        ),
        Image(
            "fig3_virtual_episodes.png",
            "Fig 3 (b-e): virtual episodes, real (dashed) "
            "against predicted (solid) from the same start.",
        ),
        Image(
            "table1_rmse.png",
            "Table 1 as a figure: RMSE of the predicted theta against "
            "the horizon for every readout, with the persistence baseline and the "
            "quantization floor of prediction by mode.",
        ),
        Image(
            "fig4_traces.png",
            "Fig 4: one-shot imitation, traces under four goals "
            "(balancing, controlled tilt, fast tilt, tilted balancing).",
        ),
        Image(
            "fig5a_controlled_tilt.png",
            "Fig 5a: controlled tilt, final theta_dot "
            "against the goal: the paper's agent, the raw goal and the improved agent.",
        ),
        Image(
            "fig5b_tilted_balancing.png",
            "Fig 5b: tilted balancing, achieved tilt "
            "against the goal tilt: the paper's agent, the raw goal and the improved agent.",
        ),
        Image(
            "fig_beyond.png",
            "Beyond the paper: long balancing runs, cart position and "
            "pole angle, the faithful agent against the improved one.",
        ),
    ),
)

#: ``sapsom solve``: every registered task, one seed, the task's own recipe.
SOLVE_SEED = 10
#: Evaluation episodes per task (``--episodes``; the command's default is 100).
#: dm_control's steps are slow (about 2 ms), so its run evaluates 10.
SOLVE_EPISODES: dict[str, int] = {"dm_control/cartpole-swingup-v0": 10}
DEFAULT_EPISODES = 100


def task_slug(env_id: str) -> str:
    """The task's folder name under docs/assets/tasks/."""
    return env_id.lower().replace("/", "-")


def solve_job(env_id: str) -> Job:
    """The ``sapsom solve`` job of one registered task."""
    episodes = SOLVE_EPISODES.get(env_id, DEFAULT_EPISODES)
    argv = ("solve", env_id, "--seed", str(SOLVE_SEED))
    if episodes != DEFAULT_EPISODES:
        argv += ("--episodes", str(episodes))
    return Job(
        name=f"tasks/{task_slug(env_id)}",
        argv=(*argv, "--out", "{out}"),
        seed=SOLVE_SEED,
        budget=f"the task's recipe, no reward; {episodes} evaluation episodes",
        numbers=solve_numbers,
        detail=solve_detail,
        env_id=env_id,
        tile=True,
        images=(
            Image("episode.gif", "One evaluated episode.", frames=48, width=480),
            Image(
                "codebook.png",
                "The codebook and its policy: each unit in two observation "
                "components, coloured by the action it plans, over the explored states, "
                "with the goal.",
                max_width=1100,
            ),
        ),
    )


def solve_jobs() -> list[Job]:
    from sapsom_rs.tasks import TASKS

    return [solve_job(env_id) for env_id in sorted(TASKS, key=str.lower)]


def imitate_numbers(results: dict[str, Any]) -> dict[str, Any]:
    """What the captions quote from a ``sapsom imitate`` run."""
    tracking = results["tracking"]
    return {
        "env_id": results["env_id"],
        "metric": tracking["metric"],
        "unit": tracking["unit"],
        "rmse": round(tracking["rmse"], 4),
        "survival": round(tracking["survival"], 3),
        "episodes": tracking["episodes"],
        "env_steps": results["training"]["env_steps"],
        "wall_s": round(results["wall_s"], 1),
    }


def imitate_detail(n: dict[str, Any]) -> str:
    return (
        f"; {n['metric']} RMSE {n['rmse']} {n['unit']}, survival {n['survival']} over "
        f"{n['episodes']} episodes, a model of {n['env_steps']:,} environment steps"
    )


#: ``sapsom imitate``: every shipped demonstration, one seed, the task's settings.
IMITATE_SEED = 10


def imitate_job(demo: str, env_id: str) -> Job:
    """The ``sapsom imitate`` job of one shipped demonstration."""
    return Job(
        name=f"imitation/{demo}",
        argv=(
            "imitate",
            env_id,
            "--demo",
            f"examples/demos/{demo}.npz",
            "--seed",
            str(IMITATE_SEED),
            "--out",
            "{out}",
        ),
        seed=IMITATE_SEED,
        budget="the task's recipe, no reward, no demonstrator's actions; 20 imitations",
        numbers=imitate_numbers,
        detail=imitate_detail,
        env_id=env_id,
        images=(
            Image(
                "components.png",
                "The demonstration (black) and five imitations: each observation component "
                "over the environment's steps.",
                max_width=1500,
            ),
            Image(
                "imitation.gif",
                "The demonstration (left) beside the first imitation (right), drawn from "
                "their observations.",
                frames=48,
                width=480,
                animation="demonstration beside imitation",
            ),
        ),
    )


#: Jobs of other commands, run after the ones above: ``sapsom imitate`` of every
#: shipped demonstration (``examples/demos/``). A job is a ``Job`` whose ``argv``
#: is the command (``{out}`` its run folder) with its seed and budget, the images
#: it keeps, and ``numbers``/``detail`` for what its captions quote from its
#: ``results`` file; its figures are then embedded in a page with
#: ``<!-- figure: JOB/IMAGE -->`` ... ``<!-- /figure -->`` blocks and
#: ``python docs/figures/build.py --only JOB``.
EXTRA_JOBS: list[Job] = [
    imitate_job(demo, env_id)
    for demo, env_id in (
        ("cartpole_shuttle", "CartPole-v1"),
        ("cartpole_sway", "CartPole-v1"),
        ("inverted_pendulum_steps", "InvertedPendulum-v5"),
        ("pendulum_swing_hold", "Pendulum-v1"),
        ("reacher_circle", "Reacher-v5"),
    )
]


def all_jobs() -> list[Job]:
    """Every job, in the order they run."""
    return [REPRODUCE, *solve_jobs(), *EXTRA_JOBS]


# -- running -------------------------------------------------------------------------------


@contextmanager
def captured_solves() -> Iterator[list[Any]]:
    """Collects the :class:`sapsom_rs.tasks.solve.Solved` of every ``sapsom
    solve`` the CLI runs inside the block (to replay its evaluated episode)."""
    from sapsom_rs.tasks import solve

    original, solved = solve.run, []

    def run(*args: Any, **kwargs: Any) -> Any:
        results, done = original(*args, **kwargs)
        solved.append(done)
        return results, done

    solve.run = run  # type: ignore[assignment]
    try:
        yield solved
    finally:
        solve.run = original  # type: ignore[assignment]


def run_job(job: Job, out: Path) -> tuple[float, Any]:
    """Runs the job's command in this process; returns its wall time and, for
    ``sapsom solve``, the run's ``Solved``."""
    from sapsom_rs import cli

    out.mkdir(parents=True, exist_ok=True)
    argv = [str(out) if a == "{out}" else a for a in job.argv]
    print(f"[figures] {job.name}: sapsom {' '.join(argv)}", flush=True)
    started = time.perf_counter()
    with captured_solves() as solved:
        code = cli.main(argv)
    wall = time.perf_counter() - started
    if code != 0:
        raise SystemExit(f"[figures] {job.name}: the command exited with {code}")
    print(f"[figures] {job.name}: {wall:.1f} s", flush=True)
    return wall, (solved[-1] if solved else None)


def replay_frames(solved: Any, seed: int, episodes: int, every: int) -> list[Any]:
    """Frames of the run's first evaluated episode, replayed from its reset seed
    with its actions (every ``every``-th step, and the last); fails unless each
    observation and the return come out as the run recorded them."""
    import numpy as np
    from PIL import Image as PILImage
    from sapsom_rs.env import seeds_for

    task = solved.task
    episode = solved.sapsom.episodes[0]
    env = task.environment(max_steps=task.max_steps, render=True)
    first = env.reset(seeds_for(seed, "evaluation", episodes)[0])
    np.testing.assert_allclose(first, episode.states[0], rtol=0, atol=1e-5)
    frames, total = [PILImage.fromarray(env.render())], 0.0
    steps = len(episode.actions)
    for t in range(steps):
        if episode.inputs is not None:
            obs, _ = env.step_input(episode.inputs[t])
        else:
            obs, _ = env.step(int(episode.actions[t]))
        total += env.reward
        np.testing.assert_allclose(obs, episode.states[t + 1], rtol=0, atol=1e-4)
        if (t + 1) % every == 0 or t + 1 == steps:
            frames.append(PILImage.fromarray(env.render()))
    env.close()
    if episode.rewards is not None and not math.isclose(
        total, float(np.sum(episode.rewards)), abs_tol=1e-6
    ):
        raise SystemExit(f"[figures] {task.env_id}: the replay's return {total} differs")
    return frames


# -- compressing ---------------------------------------------------------------------------


def compress_png(source: Path, target: Path, image: Image) -> None:
    """A palette PNG (256 colours, no dithering: flat plot colours stay flat),
    scaled down to ``image.max_width`` if wider."""
    from PIL import Image as PILImage

    with PILImage.open(source) as opened:
        rgb = opened.convert("RGB")
    if rgb.width > image.max_width:
        height = round(rgb.height * image.max_width / rgb.width)
        rgb = rgb.resize((image.max_width, height), PILImage.Resampling.LANCZOS)
    quantized = rgb.quantize(256, method=PILImage.Quantize.MEDIANCUT, dither=PILImage.Dither.NONE)
    target.parent.mkdir(parents=True, exist_ok=True)
    quantized.save(target, optimize=True)


def gif_frames(source: Path) -> tuple[list[Any], int]:
    """The frames of a GIF (RGB) and its frame duration (ms)."""
    from PIL import Image as PILImage
    from PIL import ImageSequence

    with PILImage.open(source) as gif:
        duration = int(gif.info.get("duration", 40))
        frames = [f.convert("RGB") for f in ImageSequence.Iterator(gif)]
    return frames, duration


def content_box(frames: Sequence[Any], margin: float = 0.25, least: float = 0.6) -> tuple:
    """The part of the frames where something is drawn, on a flat background (the
    corners' colour): the box around every pixel any frame draws, widened by
    ``margin`` of its size and to at least ``least`` of the frame's; the whole
    frame where the background is not flat (a sky, a floor)."""
    import numpy as np

    first = np.asarray(frames[0], dtype=np.int16)
    h, w = first.shape[:2]
    corners = first[[0, 0, -1, -1], [0, -1, 0, -1]]
    if np.ptp(corners, axis=0).max() > 8:
        return (0, 0, w, h)
    drawn = np.zeros((h, w), dtype=bool)
    for f in frames:
        drawn |= (np.abs(np.asarray(f, dtype=np.int16) - corners[0]) > 30).any(axis=2)
    if not drawn.any():
        return (0, 0, w, h)
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    box = []
    for lo, hi, size in ((cols[0], cols[-1] + 1, w), (rows[0], rows[-1] + 1, h)):
        half = max((hi - lo) * (1 + 2 * margin), least * size) / 2
        centre = min(max((lo + hi) / 2, half), size - half)
        box.append((max(0, round(centre - half)), min(size, round(centre + half))))
    (left, right), (top, bottom) = box
    return (left, top, right, bottom)


def write_gif(
    frames: Sequence[Any], duration: int, target: Path, image: Image, *, crop: bool = False
) -> int:
    """Writes at most ``image.frames`` of ``frames`` (every k-th, and the last),
    ``image.width`` wide, on one palette of ``image.colors`` colours, cropped to
    what is drawn if ``crop``; returns the frames written."""
    from PIL import Image as PILImage

    stride = max(1, math.ceil(len(frames) / image.frames))
    kept = list(frames[::stride])
    if (len(frames) - 1) % stride:
        kept.append(frames[-1])
    if crop:
        box = content_box(kept)
        kept = [f.crop(box) for f in kept]
    # Down to the width, or up to it (at most twice) where the drawing was cropped.
    scale = min(2.0, image.width / kept[0].width)
    size = (round(kept[0].width * scale), round(kept[0].height * scale))
    kept = [f.resize(size, PILImage.Resampling.LANCZOS) for f in kept]
    # One palette for every frame, from a strip of up to 12 of them.
    sample = kept[:: max(1, len(kept) // 12)][:12]
    strip = PILImage.new("RGB", (size[0], size[1] * len(sample)))
    for i, f in enumerate(sample):
        strip.paste(f, (0, i * size[1]))
    palette = strip.quantize(image.colors, method=PILImage.Quantize.MEDIANCUT)
    indexed = [f.quantize(palette=palette, dither=PILImage.Dither.NONE) for f in kept]
    target.parent.mkdir(parents=True, exist_ok=True)
    indexed[0].save(
        target,
        save_all=True,
        append_images=indexed[1:],
        duration=duration * stride,
        loop=0,
        optimize=True,
    )
    return len(indexed)


# -- the manifest --------------------------------------------------------------------------


def build_job(job: Job, runs: Path, reuse: bool) -> dict[str, Any]:
    """Runs (unless ``reuse`` and its run is there) and compresses one job."""
    out = runs / job.name
    solved = None
    if not (reuse and (out / job.results).is_file()):
        _, solved = run_job(job, out)
    results = json.loads((out / job.results).read_text())
    numbers = job.numbers(results)
    entry: dict[str, Any] = {
        "command": job.command(),
        "seed": job.seed,
        "budget": job.budget + job.detail(numbers),
        "date": dt.datetime.fromtimestamp(
            (out / job.results).stat().st_mtime, dt.timezone.utc
        ).strftime("%Y-%m-%d"),
        "numbers": numbers,
        "images": {},
    }
    for image in job.images:
        target = ASSETS / job.name / image.target
        source = out / image.source
        if image.source.endswith(".gif"):
            how = image.animation or "real beside imagined"
            if source.is_file():
                frames, duration = gif_frames(source)
            else:
                replayed = out / "replayed.gif"
                if solved is None and not replayed.is_file():
                    raise SystemExit(f"[figures] {job.name}: no episode.gif; run without --reuse")
                if solved is not None:
                    steps = len(solved.sapsom.episodes[0].actions)
                    every = max(1, math.ceil(steps / image.frames))
                    episodes = SOLVE_EPISODES.get(job.env_id or "", DEFAULT_EPISODES)
                    frames = replay_frames(solved, job.seed, episodes, every)
                    # The replay at full size beside the run's outputs (for --reuse).
                    frames[0].save(
                        replayed, save_all=True, append_images=frames[1:], duration=80, loop=0
                    )
                frames, duration = gif_frames(replayed)
                how = "replayed"
            if how == "replayed":
                image = replace(image, width=image.width * 2 // 3)
            n = write_gif(frames, duration, target, image, crop=how == "replayed")
            entry["images"][image.target] = {"animation": how, "frames": n}
        else:
            compress_png(source, target, image)
            entry["images"][image.target] = {}
        entry["images"][image.target]["bytes"] = target.stat().st_size
    return entry


# -- the pages -----------------------------------------------------------------------------

FIGURE_BLOCK = re.compile(
    r"(<!-- figure: (?P<key>[^ ]+) -->\n)(?P<body>.*?)(<!-- /figure -->)", re.DOTALL
)
NAMED_BLOCK = re.compile(
    r"(<!-- (?P<key>gallery|task-figures) -->\n)(?P<body>.*?)(<!-- /(?P=key) -->)", re.DOTALL
)


def _fmt(x: float) -> str:
    """A return as the captions print it: one decimal from 10 up, two below."""
    return f"{x:,.1f}" if abs(x) >= 10 else f"{x:.2f}"


def provenance(entry: dict[str, Any]) -> str:
    """The caption's last sentence: the command, its seed and budget."""
    return (
        f"Drawn by `{entry['command']}` (seed {entry['seed']}; {entry['budget']}; "
        f"run {entry['date']})."
    )


def _image_text(manifest: dict[str, Any], job_name: str, image: str) -> str:
    for job in all_jobs():
        if job.name == job_name:
            for im in job.images:
                if im.target == image:
                    return im.text
    raise KeyError(f"{job_name}/{image} is not an image of any job")


def score_text(numbers: dict[str, Any]) -> str:
    return (
        f"mean return {_fmt(numbers['mean_return'])} over {numbers['episodes']} episodes, "
        f"success {numbers['success_rate']:.2f}"
    )


def caption(manifest: dict[str, Any], key: str) -> str:
    """The caption of the image ``JOB/IMAGE``."""
    job_name, image = key.rsplit("/", 1)
    entry = manifest["jobs"][job_name]
    text = _image_text(manifest, job_name, image)
    numbers = entry["numbers"]
    how = entry["images"][image].get("animation")
    if how in ("real beside imagined", "replayed"):
        text = f"{numbers['env_id']}: the first evaluated episode ({score_text(numbers)})" + (
            ", real (left) beside the same actions imagined by the model (right)."
            if how == "real beside imagined"
            else ", replayed from its reset seed and actions in the environment's renderer."
        )
    elif "env_id" in numbers:
        text = f"{numbers['env_id']}: {text[0].lower()}{text[1:]}"
    return f"{text} {provenance(entry)}"


def relative(page: Path, asset: str) -> str:
    return os.path.relpath(ASSETS / asset, page.parent).replace(os.sep, "/")


def figure_html(page: Path, manifest: dict[str, Any], key: str) -> str:
    """A figure with its caption (plain Markdown on the README, which a code host renders)."""
    alt = caption(manifest, key).split(":")[0]
    if page.name == "README.md" and page.parent == ROOT:
        return f"![{alt}]({relative(page, key)})\n\n*{caption(manifest, key)}*\n"
    return (
        '<figure markdown="span">\n'
        f"  ![{alt}]({relative(page, key)}){{ loading=lazy }}\n"
        f'  <figcaption markdown="span">{caption(manifest, key)}</figcaption>\n'
        "</figure>\n"
    )


def task_jobs(manifest: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    return [(name, e) for name, e in manifest["jobs"].items() if e.get("tile")]


def gallery_md(page: Path, manifest: dict[str, Any]) -> str:
    """One grid card per task: its GIF, return, environment steps and command."""
    cards = ['<div class="grid cards" markdown>\n']
    for name, entry in task_jobs(manifest):
        n = entry["numbers"]
        gif = f"{name}/episode.gif"
        how = entry["images"]["episode.gif"]["animation"]
        cards.append(
            f"-   **{n['env_id']}**\n\n"
            "    ---\n\n"
            f"    ![{n['env_id']}, one evaluated episode]({relative(page, gif)})"
            "{ loading=lazy }\n\n"
            f"    Mean return **{_fmt(n['mean_return'])}** (success {n['success_rate']:.2f}, "
            f"{n['episodes']} episodes; random policy {_fmt(n['random_return'])}) from "
            f"**{n['env_steps']:,}** environment steps of learning, no reward.\n\n"
            f"    `{entry['command']}`, {entry['date']}"
            + (" (the episode replayed in the environment's renderer)" if how == "replayed" else "")
            + "\n"
        )
    cards.append("</div>\n")
    return "\n".join(cards)


def task_figures_md(page: Path, manifest: dict[str, Any]) -> str:
    """Each task's animation and codebook, under a heading of its own."""
    parts = []
    for name, entry in task_jobs(manifest):
        n = entry["numbers"]
        parts.append(f"### {n['env_id']}\n")
        parts.append('<div class="grid" markdown>\n')
        for image in ("episode.gif", "codebook.png"):
            parts.append(figure_html(page, manifest, f"{name}/{image}"))
        parts.append("</div>\n")
    return "\n".join(parts)


def render_page(page: Path, text: str, manifest: dict[str, Any]) -> str:
    """``text`` with every figure block rewritten from ``manifest``."""

    def figure(m: re.Match[str]) -> str:
        return m.group(1) + figure_html(page, manifest, m.group("key")) + m.group(4)

    def named(m: re.Match[str]) -> str:
        draw = gallery_md if m.group("key") == "gallery" else task_figures_md
        return m.group(1) + draw(page, manifest) + m.group(4)

    return NAMED_BLOCK.sub(named, FIGURE_BLOCK.sub(figure, text))


def write_pages(manifest: dict[str, Any]) -> list[Path]:
    changed = []
    for page in PAGES:
        text = page.read_text()
        new = render_page(page, text, manifest)
        if new != text:
            page.write_text(new)
            changed.append(page)
    return changed


# -- the command ---------------------------------------------------------------------------


def load_manifest() -> dict[str, Any]:
    if MANIFEST.is_file():
        return json.loads(MANIFEST.read_text())
    return {"jobs": {}}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=Path, default=RUNS, help="the commands' output folders")
    parser.add_argument("--only", nargs="+", metavar="JOB", help="job names or env ids")
    parser.add_argument("--reuse", action="store_true", help="reuse runs already in --runs")
    parser.add_argument("--pages", action="store_true", help="only rewrite the pages")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    manifest = load_manifest()
    if not args.pages:
        jobs = all_jobs()
        if args.only:
            jobs = [j for j in jobs if j.name in args.only or j.env_id in args.only]
            if not jobs:
                parser.error(f"no job named {args.only}")
        started = time.perf_counter()
        for job in jobs:
            entry = build_job(job, args.runs, args.reuse)
            entry["tile"] = job.tile
            manifest["jobs"][job.name] = entry
            MANIFEST.parent.mkdir(parents=True, exist_ok=True)
            # In the jobs' order, whatever order they were built in.
            order = [j.name for j in all_jobs()]
            manifest["jobs"] = dict(
                sorted(
                    manifest["jobs"].items(),
                    key=lambda kv: order.index(kv[0]) if kv[0] in order else len(order),
                )
            )
            MANIFEST.write_text(json.dumps(manifest, indent=1) + "\n")
        total = sum(p.stat().st_size for p in ASSETS.rglob("*") if p.is_file())
        print(
            f"[figures] {len(jobs)} jobs in {time.perf_counter() - started:.0f} s; "
            f"docs/assets holds {total / 1e6:.2f} MB",
            flush=True,
        )
    for page in write_pages(manifest):
        print(f"[figures] wrote {page.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
