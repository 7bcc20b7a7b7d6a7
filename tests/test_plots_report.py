"""Tests of the figures (sapsom_rs.paper.plots) and the report (sapsom_rs.paper.report),
drawn from the results of one quick reproduction run."""

from __future__ import annotations

import copy
import io
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure
from matplotlib.image import imread
from sapsom_rs.paper import plots, report
from sapsom_rs.paper.reproduce import ReproduceConfig, run_all
from sapsom_rs.recipes import MODEL_PREDICTIVE, ablations

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: The figures every run has; fig3a_frames needs rendered frames.
BASE_STEMS = {
    "training",
    "fig2_intuitive_physics",
    "fig2_intuitive_physics_local_linear",
    "fig3_virtual_episodes",
    "fig3_virtual_episodes_local_linear",
    "table1_rmse",
    "fig4_traces",
    "fig5a_controlled_tilt",
    "fig5b_tilted_balancing",
    "fig_beyond",
}

#: Units each figure's axis labels must name.
UNITS = {
    "training": ["episode"],
    "fig2_intuitive_physics": ["(rad)", "(rad/s)"],
    "fig2_intuitive_physics_local_linear": ["(rad)", "(rad/s)"],
    "fig3_virtual_episodes": ["(m)", "(rad)", "time (steps)"],
    "fig3_virtual_episodes_local_linear": ["(m)", "(rad)", "time (steps)"],
    "table1_rmse": ["(rad)", "(steps)"],
    "fig4_traces": ["(m)", "(rad)", "time (steps)"],
    "fig5a_controlled_tilt": ["(rad/s)", "(steps)"],
    "fig5b_tilted_balancing": ["(rad)", "(steps)"],
    "fig_beyond": ["(m)", "(rad)", "time (steps)"],
}

SECTIONS = [
    "# SapSom on CartPole: reproduction report",
    "## What was run",
    "## Training",
    "## Intuitive physics (Fig 2)",
    "## Virtual episodes (Fig 3)",
    "## Prediction error (Table 1)",
    "## Balancing (Fig 4a, b)",
    "## Controlled tilt (Fig 4, 5a)",
    "## Tilted balancing (Fig 4c, d, 5b)",
    "## Tabular Q-learning baseline",
    "## Beyond the paper: the improved agent",
    "## Versions",
    "## Wall time",
]

#: The paper's and the reference code's numbers (SPEC section 3) as the report shows them.
ANCHOR_STRINGS = [
    "0.0280",  # Table 1, paper, horizon 1
    "0.0423",  # horizon 7
    "0.0284",  # reference, horizon 1
    "0.0463",
    "61 %",  # balancing, paper
    "188",
    "81 % / 69 % / 96 %",  # balancing, reference
    "191 / 178 / 200",
    "0.57 0.35 0.40 0.32 0.33",  # controlled tilt, paper, goal 0.5
    "-2.57",  # fast goal, paper
    "about -2.5",
    "about 0.08",  # tilted balancing, paper
    "0.016 (seed 0) / 0.084 (3-seed mean)",
    "87 %",  # Q-learning, paper
    "186",
    "184",  # Q-learning, reference
]


@pytest.fixture(scope="module")
def run() -> tuple[dict[str, Any], dict[str, Any]]:
    return run_all(ReproduceConfig.quick_config(), log=lambda _: None)


@pytest.fixture(scope="module")
def results(run: tuple[dict[str, Any], dict[str, Any]]) -> dict[str, Any]:
    return run[0]


@pytest.fixture(scope="module")
def frames(run: tuple[dict[str, Any], dict[str, Any]]) -> dict[str, npt.NDArray[np.uint8]] | None:
    frames: dict[str, npt.NDArray[np.uint8]] | None = run[1].get("frames")
    return frames


@pytest.fixture(scope="module")
def figs(results: dict[str, Any]) -> dict[str, Figure]:
    return plots.figures(results)


@pytest.fixture(scope="module")
def saved(
    results: dict[str, Any],
    frames: dict[str, npt.NDArray[np.uint8]] | None,
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, list[Path]]:
    out = tmp_path_factory.mktemp("figures")
    return out, plots.save_figures(results, out, frames)


@pytest.fixture(scope="module")
def report_text(results: dict[str, Any], saved: tuple[Path, list[Path]]) -> str:
    out, files = saved
    path = report.write_report(results, out, files)
    assert path == out / "report.md"
    return path.read_text(encoding="utf-8")


def synthetic_frames(steps: int = 9) -> dict[str, npt.NDArray[np.uint8]]:
    """White 400 x 600 frames with a track line and a small 'cart' moving left."""
    shots = np.full((steps, 400, 600, 3), 255, dtype=np.uint8)
    shots[:, 300, :] = 0
    for t in range(steps):
        shots[t, 280:300, 280 - 3 * t : 320 - 3 * t] = 0
        shots[t, 180:280, 298 - 3 * t : 302 - 3 * t] = (200, 150, 100)
    return {"real": shots, "predicted": shots[:, :, ::-1].copy()}


def png_pixels(fig: Figure) -> npt.NDArray[np.float32]:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=plots.DPI)
    buffer.seek(0)
    return np.asarray(imread(buffer))


def table_row(text: str, first_cell: str) -> list[str]:
    """The cells of the Markdown table row whose first cell starts with ``first_cell``."""
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0].startswith(first_cell):
            return cells
    raise AssertionError(f"no table row starting with {first_cell!r}")


def section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start : end if end >= 0 else len(text)]


# -- figures --------------------------------------------------------------------------------


def test_figures_have_the_expected_stems(figs: dict[str, Figure]) -> None:
    assert set(figs) == BASE_STEMS
    assert all(isinstance(fig, Figure) for fig in figs.values())


@pytest.mark.parametrize("stem", sorted(BASE_STEMS))
def test_axes_are_labelled_with_units(figs: dict[str, Figure], stem: str) -> None:
    fig = figs[stem]
    title = fig.get_suptitle()
    assert title, f"{stem} has no title"
    assert any(word in title for word in ("Fig", "Table", "Training", "Beyond"))
    labels = []
    for ax in fig.axes:
        assert ax.get_title() or ax.get_ylabel(), f"{stem}: an axes without title or label"
        if ax.xaxis.get_visible():
            assert ax.get_xlabel(), f"{stem}: x axis without a label"
        if ax.yaxis.get_visible():
            assert ax.get_ylabel(), f"{stem}: y axis without a label"
        labels += [ax.get_xlabel(), ax.get_ylabel()]
    text = " ".join(labels)
    for unit in UNITS[stem]:
        assert unit in text, f"{stem}: no {unit!r} in the axis labels {labels}"
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + fig.legends
    assert legends, f"{stem} has no legend"


def test_virtual_episodes_real_dashed_predicted_solid(
    figs: dict[str, Figure], results: dict[str, Any]
) -> None:
    theta_panel = figs["fig3_virtual_episodes"].axes[1]
    left = results["virtual_episodes"]["left"]
    styles = {(line.get_color(), line.get_linestyle()): line for line in theta_panel.get_lines()}
    predicted = styles[(plots.BLUE, "-")]
    real = styles[(plots.BLUE, "--")]
    assert (plots.RED, "-") in styles
    assert (plots.RED, "--") in styles
    np.testing.assert_allclose(
        np.asarray(predicted.get_ydata()), np.asarray(left["predicted"])[:, 2]
    )
    np.testing.assert_allclose(np.asarray(real.get_ydata()), np.asarray(left["real"])[:, 2])


def test_controlled_tilt_draws_the_results(
    figs: dict[str, Figure], results: dict[str, Any]
) -> None:
    fig = figs["fig5a_controlled_tilt"]
    titled = [ax for ax in fig.axes if ax.get_title()]
    assert len(titled) == 3, "imprinted, raw-goal and improved-agent panels"
    panel = fig.axes[0]
    means = [row["final_theta_dot_mean"] for row in results["controlled_tilt"]]
    excess = [row["action_excess_mean"] for row in results["controlled_tilt"]]
    ydata = [np.asarray(line.get_ydata(), dtype=float) for line in panel.get_lines()]
    assert any(len(y) == len(means) and np.allclose(y, means) for y in ydata)
    assert any(len(y) == len(excess) and np.allclose(y, excess) for y in ydata)
    twins = [ax for ax in fig.axes if ax is not panel and ax.bbox.bounds == panel.bbox.bounds]
    steps = [row["steps_mean"] for row in results["controlled_tilt"]]
    assert any(
        np.allclose(np.asarray(line.get_ydata(), dtype=float), steps)
        for twin in twins
        for line in twin.get_lines()
    ), "steps on the right axis"


def test_frames_figure_is_a_cropped_film_strip(results: dict[str, Any]) -> None:
    frames = synthetic_frames()
    fig = plots.figures(results, frames)["fig3a_frames"]
    assert "Fig 3a" in fig.get_suptitle()
    images = [ax for ax in fig.axes if ax.images]
    assert len(images) == 2 * len(frames["real"])
    array = images[0].images[0].get_array()
    assert array is not None
    shape = array.shape
    assert shape[0] < 400, "frames are cropped"
    assert shape[1] < 600, "frames are cropped"
    assert images[0].get_ylabel() == "real"
    assert images[len(frames["real"])].get_ylabel() == "predicted"


def test_figures_with_frames(
    results: dict[str, Any], frames: dict[str, npt.NDArray[np.uint8]] | None
) -> None:
    given = frames if frames is not None else synthetic_frames()
    figs = plots.figures(results, given)
    assert set(figs) == BASE_STEMS | {"fig3a_frames"}
    assert list(figs) == [stem for stem in plots.STEMS if stem in figs], "the paper's order"


def test_save_figures_writes_valid_pngs(
    saved: tuple[Path, list[Path]],
    figs: dict[str, Figure],
    frames: dict[str, npt.NDArray[np.uint8]] | None,
) -> None:
    out, paths = saved
    expected = BASE_STEMS | ({"fig3a_frames"} if frames is not None else set())
    assert {p.stem for p in paths} == expected
    for path in paths:
        assert path.parent == out
        assert path.suffix == ".png"
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE), path
        assert len(data) > 5_000, path
        pixels = imread(path)
        if path.stem in figs:
            width, height = figs[path.stem].get_size_inches()
            # Agg renders int(inches * dpi) pixels.
            assert pixels.shape[:2] == (int(height * plots.DPI), int(width * plots.DPI))
        assert pixels.std() > 0.01, f"{path.name} is blank"


def test_figures_redraw_from_json(results: dict[str, Any], saved: tuple[Path, list[Path]]) -> None:
    """The ``sapsom plot`` path: results.json alone redraws the same pictures."""
    out, _ = saved
    round_tripped = json.loads(json.dumps(results))
    redrawn = plots.figures(round_tripped)
    assert set(redrawn) == BASE_STEMS
    for stem, fig in redrawn.items():
        np.testing.assert_array_equal(png_pixels(fig), imread(out / f"{stem}.png"), err_msg=stem)


def test_plots_import_without_matplotlib() -> None:
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "import sapsom_rs.paper.plots, sapsom_rs.paper.report\n"
        "try:\n"
        "    sapsom_rs.paper.plots.figures({})\n"
        "except ImportError as e:\n"
        "    assert 'matplotlib' in str(e), e\n"
        "else:\n"
        "    raise SystemExit('figures() ran without matplotlib')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


# -- report ---------------------------------------------------------------------------------


def test_report_has_every_section(report_text: str) -> None:
    positions = [report_text.index(heading) for heading in SECTIONS]
    assert positions == sorted(positions), "sections in order"
    assert "QUICK RUN" in report_text[: report_text.index("## What was run")]


def test_report_shows_the_anchors(report_text: str) -> None:
    for anchor in ANCHOR_STRINGS:
        assert anchor in report_text, anchor
    assert "the authors' reference code, as measured by this project" in report_text
    row = table_row(section(report_text, "## Prediction error"), "1")
    assert row[1:3] == ["0.0280", "0.0284"]


def test_report_links_point_to_existing_figures(
    report_text: str, saved: tuple[Path, list[Path]]
) -> None:
    out, paths = saved
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report_text)
    assert sorted(links) == sorted(p.name for p in paths)
    for link in links:
        assert not Path(link).is_absolute()
        assert (out / link).is_file(), link


def test_report_numbers_are_the_results(report_text: str, results: dict[str, Any]) -> None:
    balancing = section(report_text, "## Balancing")
    b = results["balancing"]
    assert table_row(balancing, "episodes reaching")[-1] == report.fmt_percent(b["success_rate"])
    assert table_row(balancing, "mean steps")[-1] == report.fmt(b["mean_steps"])
    rmse = section(report_text, "## Prediction error")
    for h, mode in enumerate(results["rmse_theta"]["mode"]):
        assert table_row(rmse, str(h + 1))[3] == report.fmt(mode)
    q = section(report_text, "## Tabular Q-learning")
    ours = table_row(q, "Q-learning: last")[-1]
    assert ours == report.fmt_percent(results["qlearning"]["last1000_success_rate"])
    total = report.fmt(results["timings"]["total"])
    assert f"**{total}**" in section(report_text, "## Wall time")
    for phase in results["timings"]:
        if phase != "total":
            assert table_row(section(report_text, "## Wall time"), phase)


def test_report_follows_the_results(results: dict[str, Any]) -> None:
    """Change the results and the report changes with them (no number is hard-coded)."""
    doctored = copy.deepcopy(results)
    doctored["quick"] = False
    doctored["balancing"]["success_rate"] = 0.4242
    doctored["balancing"]["mean_steps"] = 123.456
    doctored["rmse_theta"]["mode"][0] = 0.0123456
    doctored["controlled_tilt"][0]["final_theta_dot_mean"] = 7.654321
    doctored["tilted_balancing"][0]["mean_tilt_mean"] = -0.0987654
    text = report.render_report(doctored, [])
    assert "QUICK RUN" not in text
    balancing = section(text, "## Balancing")
    assert table_row(balancing, "episodes reaching")[-1] == "42.4 %"
    assert table_row(balancing, "mean steps")[-1] == "123"
    assert table_row(section(text, "## Prediction error"), "1")[3] == "0.0123"
    assert "7.65 ±" in section(text, "## Controlled tilt")
    assert "-0.0988 ±" in section(text, "## Tilted balancing")
    assert "![" not in text, "no figures given, none linked"


def test_a_subset_of_experiments(results: dict[str, Any], tmp_path: Path) -> None:
    """``sapsom evaluate --experiments balancing prediction_error`` results: the figures
    there are data for, the report says what was not run."""
    subset = {k: copy.deepcopy(results[k]) for k in ("seed", "backend", "balancing", "rmse_theta")}
    figs = plots.figures(subset)
    assert set(figs) == {"table1_rmse", "fig4_traces"}
    paths = plots.save_figures(subset, tmp_path)
    text = report.write_report(subset, tmp_path, paths).read_text(encoding="utf-8")
    for heading in SECTIONS:
        assert heading in text, heading
    assert text.count("Not run (not in the results).") == 7
    balancing = section(text, "## Balancing")
    assert table_row(balancing, "episodes reaching")[-1] == report.fmt_percent(
        results["balancing"]["success_rate"]
    )


def test_number_formats() -> None:
    assert report.fmt(0.028) == "0.0280"
    assert report.fmt(192.37) == "192"
    assert report.fmt(1.0) == "1.00"
    assert report.fmt(93_100) == "93,100"
    assert report.fmt(float("nan")) == "n/a"
    assert report.fmt(None) == "n/a"
    assert report.fmt_percent(0.716) == "71.6 %"
    assert report.fmt_percent(0.61) == "61 %"
    assert report.fmt_pm(0.43, 0.134) == "0.430 ± 0.134"
    assert report.fmt_pm(float("nan"), float("nan")) == "n/a"


# -- beyond the paper -------------------------------------------------------------------------


def test_beyond_tables_read_the_results(results: dict[str, Any], report_text: str) -> None:
    b = results["beyond"]
    value = b["value_planner"]
    text = section(report_text, "## Beyond the paper")
    for key in ("balancing", "balancing_long"):
        cap = report.fmt(b[key]["max_steps"])
        cells = table_row(text, f"balancing: reach {cap} steps")
        assert cells[2] == report.fmt_percent(b["faithful"][key]["success_rate"])
        assert cells[3] == report.fmt_percent(value[key]["success_rate"])
        assert cells[4] == report.fmt_percent(b[key]["success_rate"])
        exits = table_row(text, f"balancing {cap}: cart left the track")
        assert exits[4] == report.fmt(b[key]["cart_exits"])
    values = {r["goal_theta_dot"]: r for r in value["controlled_tilt"]}
    for row in b["controlled_tilt"]:
        goal = row["goal_theta_dot"]
        cells = table_row(text, f"controlled tilt, goal {report.fmt_value(goal)}:")
        assert cells[3] == report.fmt(values[goal]["final_theta_dot_mean"])
        assert cells[4] == report.fmt(row["final_theta_dot_mean"])
        close = abs(row["final_theta_dot_mean"] - goal) <= report.TILT_TOLERANCE
        assert cells[5] == ("yes" if close else "no")
    cells = table_row(text, "tilted balancing, goal 0.15: mean tilt")
    tilted = {r["goal_theta"]: r for r in b["tilted_balancing"]}[0.15]
    assert cells[4].startswith(report.fmt(tilted["mean_tilt_mean"]))
    # The recipe's variants, then the value-planner and the faithful agents.
    assert len(b["ablation"]) == len(ablations(MODEL_PREDICTIVE)) + 2
    for row in b["ablation"]:
        cells = table_row(text, row["name"])
        assert cells[1] == report.fmt_percent(row["balancing_success_rate"])
        assert cells[4] == report.fmt(row["env_steps"])
    assert "recognition metric: weights 0.0001, 0.0001, 100, 1" in text
    assert "planner: lqr (discount" not in text, "the default discount is not the recipe's"
    assert "planner: lqr;" in text
    assert "goals the episode ends at: search, horizon 1 on the local_linear readout" in text
    assert "planner: value (discount 0.95)" in text, "the value-planner recipe"


def test_beyond_results_hold_what_the_issue_asks(results: dict[str, Any]) -> None:
    b = results["beyond"]
    assert set(b) >= {
        "config",
        "training",
        "balancing",
        "balancing_long",
        "controlled_tilt",
        "tilted_balancing",
        "ablation",
        "value_planner",
    }
    assert b["config"]["name"] == "model-predictive"
    assert b["config"]["planning"]["planner"] == "lqr"
    assert b["value_planner"]["config"]["planning"]["planner"] == "value"
    assert b["training"]["env_steps"] > 0
    # 5 + 15 episodes, each learned again mirrored.
    assert b["training"]["episodes"] == 2 * 20
    assert b["balancing"]["max_steps"] == 500
    assert b["balancing_long"]["max_steps"] == 2000
    for agent in (b, b["value_planner"]):
        for key in ("balancing", "balancing_long"):
            steps = np.asarray(agent[key]["steps"])
            assert agent[key]["success_rate"] == np.mean(steps >= agent[key]["max_steps"])
            assert agent[key]["cart_exits"] == sum(agent[key]["exits"])
            assert agent[key]["cart_exits"] <= np.sum(steps < agent[key]["max_steps"])
    paper_keys = set(results["controlled_tilt"][0])
    assert set(b["controlled_tilt"][0]) == paper_keys
    assert set(b["tilted_balancing"][0]) == set(results["tilted_balancing"][0])
    for row in b["ablation"]:
        assert set(row) == {
            "name",
            "balancing_success_rate",
            "balancing_mean_steps",
            "cart_exits",
            "env_steps",
        }
    rows = {r["name"]: r for r in b["ablation"]}
    assert rows["value-planner recipe"]["env_steps"] == b["value_planner"]["training"]["env_steps"]
    faithful = rows["the paper's recipe (the faithful agent)"]
    assert faithful["balancing_success_rate"] == b["faithful"]["balancing"]["success_rate"]


def test_fig5_has_a_panel_of_the_improved_agent(
    figs: dict[str, Figure], results: dict[str, Any]
) -> None:
    b = results["beyond"]
    for stem, key, value in (
        ("fig5a_controlled_tilt", "controlled_tilt", "final_theta_dot_mean"),
        ("fig5b_tilted_balancing", "tilted_balancing", "mean_tilt_mean"),
    ):
        (panel,) = [ax for ax in figs[stem].axes if "improved agent" in ax.get_title()]
        means = np.asarray([row[value] for row in b[key]], dtype=float)
        ydata = [np.asarray(line.get_ydata(), dtype=float) for line in panel.get_lines()]
        assert any(len(y) == len(means) and np.allclose(y, means, equal_nan=True) for y in ydata)


def test_fig_beyond_draws_the_long_runs(figs: dict[str, Figure], results: dict[str, Any]) -> None:
    b = results["beyond"]
    axes = figs["fig_beyond"].axes
    for panel, result in (
        (axes[0], b["faithful"]["balancing_long"]),
        (axes[2], b["balancing_long"]),
    ):
        xs = [np.asarray(t, dtype=float)[:, 0] for t in result["traces"]]
        ydata = [np.asarray(line.get_ydata(), dtype=float) for line in panel.get_lines()]
        for x in xs:
            assert any(len(y) == len(x) and np.allclose(y, x) for y in ydata)
