"""A study's ``report.md`` and figures, from its ``summary.json``.

The report has the runs (done, failed with their error, missing), the
headline metrics beside the paper's numbers, every metric per setting (mean,
median, IQM, std, the 95 % intervals of the IQM and of the mean), the
per-seed table, the probability of improvement of each setting over the
first, and the figures. Figures need matplotlib (the ``plots`` extra): the
success rates per setting (each seed a dot, the mean with its interval) and
every curve (a metric family ``name[x]`` with three or more points, such as
Table 1's RMSE by horizon or the tilt sweeps by goal), the mean over seeds
with its 95 % interval as a band and the paper's numbers as black crosses.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from sapsom_rs.studies.experiments import EXPERIMENTS, metric_family

__all__ = ["curve_families", "headline_table", "render_report", "write_figures", "write_report"]


def fmt(value: float | None) -> str:
    """Four significant digits; '' for no value, 'nan' for NaN."""
    if value is None:
        return ""
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return f"{value:.4g}"


def _interval(low: float | None, high: float | None) -> str:
    return "" if low is None or high is None else f"[{fmt(low)}, {fmt(high)}]"


def _paper(entry: Mapping[str, Any]) -> str:
    return fmt(entry["paper"]) if entry["paper"] is not None else entry["paper_text"]


def _headline(summary: Mapping[str, Any]) -> list[str]:
    experiment = EXPERIMENTS.get(summary["experiment"])
    names = [n for n in (experiment.headline if experiment else ()) if n in summary["metrics"]]
    return names or list(summary["metrics"])[:8]


def _row(name: str, entry: Mapping[str, Any], setting: str) -> str | None:
    s = entry["settings"].get(setting, {}).get("summary")
    if s is None:
        return None
    return (
        f"| {name} | {_paper(entry)} | {fmt(s['mean'])} | {fmt(s['median'])} | "
        f"{fmt(s['iqm'])} | {fmt(s['std'])} | {_interval(s['ci_low'], s['ci_high'])} | "
        f"{_interval(s['mean_ci_low'], s['mean_ci_high'])} | {s['n']} |"
    )


_HEADER = (
    "| metric | paper | mean | median | IQM | std "
    "| 95 % CI of the IQM | 95 % CI of the mean | n |\n"
    "|---|---|---|---|---|---|---|---|---|"
)


def headline_table(summary: Mapping[str, Any], setting: str | None = None) -> str:
    """The headline metrics of one setting (default the first) beside the
    paper's numbers, as a Markdown table."""
    setting = setting if setting is not None else summary["settings"][0]["name"]
    rows = [_row(n, summary["metrics"][n], setting) for n in _headline(summary)]
    return "\n".join([_HEADER, *(r for r in rows if r is not None)])


def render_report(
    summary: Mapping[str, Any],
    figures: list[Path],
    *,
    about: Mapping[str, Any] | None = None,
    out: Path | None = None,
) -> str:
    """``report.md`` as text (see the module docstring)."""
    about = about or {}
    settings = summary["settings"]
    seeds = summary["seeds"]
    lines = [
        f"# Study: {summary['experiment']}",
        "",
        f"{summary['description']}.",
        "",
        f"{len(settings)} setting(s) x {len(seeds)} seeds ({_seeds(seeds)}).",
    ]
    if about.get("engine"):
        lines.append(f"Ran on: {about['engine']}.")
    if about.get("wall_s") is not None:
        lines.append(f"Wall time of this invocation: {about['wall_s']:.1f} s.")
    if about.get("timings"):
        phases = ", ".join(f"{k} {v:.2f}" for k, v in about["timings"].items())
        lines.append(f"Mean seconds per run: {phases}.")
    st = summary["statistics"]
    lines += [
        "",
        f"Statistics over seeds: mean, median, interquartile mean (IQM: {st['iqm']}), std "
        f"({st['std']}), and {st['confidence']:.0%} intervals of the IQM and of the mean "
        f"(bootstrap: {st['bootstrap']}, {st['bootstrap_reps']} replicates). The paper's "
        "numbers are single runs.",
        "",
        "## Runs",
        "",
        "| setting | parameters | done | failed | missing |",
        "|---|---|---|---|---|",
    ]
    for s in settings:
        params = ", ".join(f"{k}={v}" for k, v in s["params"].items())
        lines.append(
            f"| {s['name']} | {params} | {len(s['seeds'])} | {len(s['failed'])} | "
            f"{len(s['missing'])} |"
        )
    failures = [(s["name"], f) for s in settings for f in s["failed"]]
    if failures:
        lines += ["", "Failed runs (rerun the same command to retry them):", ""]
        lines += ["| setting | seed | error |", "|---|---|---|"]
        lines += [f"| {name} | {f['seed']} | `{f['error']}` |" for name, f in failures]
    for s in settings:
        lines += ["", f"## Headline: {s['name']}", "", headline_table(summary, s["name"])]
    lines += _per_seed(summary)
    if summary["improvement"]:
        base = summary["improvement"][0]["baseline"]
        lines += [
            "",
            f"## Probability of improvement over {base!r}",
            "",
            "P(setting > baseline) on one seed each, ties half, in the metric's better "
            "direction; 0.5 is no difference.",
            "",
            "| metric | setting | P | 95 % CI |",
            "|---|---|---|---|",
        ]
        for r in summary["improvement"]:
            lines.append(
                f"| {r['metric']} | {r['setting']} | {fmt(r['probability'])} | "
                f"{_interval(r['ci_low'], r['ci_high'])} |"
            )
    for s in settings:
        lines += ["", f"## All metrics: {s['name']}", "", _HEADER]
        for name, entry in summary["metrics"].items():
            row = _row(name, entry, s["name"])
            if row is not None:
                lines.append(row)
    if figures:
        lines += ["", "## Figures", ""]
        for path in figures:
            rel = path.relative_to(out) if out is not None else path
            lines += [f"![{path.stem}]({rel.as_posix()})", ""]
    return "\n".join(lines).rstrip() + "\n"


def _seeds(seeds: list[int]) -> str:
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    return ", ".join(map(str, seeds))


def _per_seed(summary: Mapping[str, Any]) -> list[str]:
    names = _headline(summary)
    lines = ["", "## Per seed", "", "| setting | seed | " + " | ".join(names) + " |"]
    lines.append("|---|---|" + "---|" * len(names))
    for s in summary["settings"]:
        for i, seed in enumerate(s["seeds"]):
            cells = []
            for n in names:
                entry = summary["metrics"][n]["settings"].get(s["name"])
                cells.append(fmt(entry["values"][i]) if entry else "")
            lines.append(f"| {s['name']} | {seed} | " + " | ".join(cells) + " |")
    return lines


def write_report(
    summary: Mapping[str, Any],
    out: Path,
    figures: list[Path],
    *,
    about: Mapping[str, Any] | None = None,
) -> Path:
    """``out/report.md``."""
    path = out / "report.md"
    path.write_text(render_report(summary, figures, about=about, out=out))
    return path


# -- figures --------------------------------------------------------------------------------


def curve_families(summary: Mapping[str, Any]) -> dict[str, list[tuple[float, str]]]:
    """Metric families with three or more numeric points: ``family -> [(x,
    metric name)]`` sorted by x."""
    families: dict[str, list[tuple[float, str]]] = {}
    for name in summary["metrics"]:
        family, x = metric_family(name)
        if x is not None:
            families.setdefault(family, []).append((x, name))
    return {f: sorted(points) for f, points in families.items() if len(points) >= 3}


def write_figures(
    summary: Mapping[str, Any], out: Path, *, log: Callable[[str], None] = print
) -> list[Path]:
    """``out/figures/*.png`` (see the module docstring); none without matplotlib."""
    if importlib.util.find_spec("matplotlib") is None:
        log("matplotlib is not installed (pip install 'sapsom_rs[plots]'): no figures")
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    settings = [s["name"] for s in summary["settings"]]
    rates = [n for n in summary["metrics"] if n.endswith("success_rate")]
    if rates:
        fig, axes = plt.subplots(1, len(rates), figsize=(3.2 * len(rates), 3.4), squeeze=False)
        for ax, name in zip(axes[0], rates, strict=True):
            _success_panel(ax, name, summary["metrics"][name], settings)
        fig.tight_layout()
        written.append(_save(fig, folder / "success_rates.png", plt))
    groups: dict[str, list[str]] = {}
    for family in curve_families(summary):
        group = family.rsplit(".", 1)[0].removesuffix("_raw_goal")
        groups.setdefault(group, []).append(family)
    families = curve_families(summary)
    for group, members in groups.items():
        fig, axes = plt.subplots(1, len(members), figsize=(4.2 * len(members), 3.6), squeeze=False)
        for ax, family in zip(axes[0], members, strict=True):
            _curve_panel(ax, family, families[family], summary["metrics"], settings)
        fig.tight_layout()
        written.append(_save(fig, folder / f"{group.replace('.', '_')}.png", plt))
    return written


def _save(fig: Any, path: Path, plt: Any) -> Path:
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _success_panel(ax: Any, name: str, entry: Mapping[str, Any], settings: list[str]) -> None:
    for i, setting in enumerate(settings):
        data = entry["settings"].get(setting)
        if data is None or data["summary"] is None:
            continue
        values = [v for v in data["values"] if v is not None]
        jitter = [i + 0.08 * ((k % 5) - 2) for k in range(len(values))]
        ax.scatter(jitter, values, s=10, alpha=0.5, color="tab:blue")
        s = data["summary"]
        low, high = s["mean_ci_low"], s["mean_ci_high"]
        ax.errorbar(
            [i],
            [s["mean"]],
            yerr=[[s["mean"] - low], [high - s["mean"]]],
            fmt="o",
            color="black",
            capsize=4,
            label="mean, 95 % CI" if i == 0 else None,
        )
        ax.plot([i], [s["iqm"]], "D", color="tab:orange", label="IQM" if i == 0 else None)
    if entry["paper"] is not None:
        ax.axhline(entry["paper"], ls="--", color="gray", label="paper")
    ax.set_xticks(range(len(settings)), settings, rotation=20, fontsize=7)
    ax.set_title(name, fontsize=8)
    ax.legend(fontsize=6)


def _curve_panel(
    ax: Any,
    family: str,
    points: list[tuple[float, str]],
    metrics: Mapping[str, Any],
    settings: list[str],
) -> None:
    xs = [x for x, _ in points]
    for setting in settings:
        mean, low, high = [], [], []
        for _, name in points:
            s = metrics[name]["settings"].get(setting, {}).get("summary") or {}
            mean.append(_nan(s.get("mean")))
            low.append(_nan(s.get("mean_ci_low")))
            high.append(_nan(s.get("mean_ci_high")))
        (line,) = ax.plot(xs, mean, "o-", ms=3, label=setting)
        ax.fill_between(xs, low, high, alpha=0.25, color=line.get_color())
    paper = [(x, metrics[n]["paper"]) for x, n in points if metrics[n]["paper"] is not None]
    if paper:
        ax.plot(*zip(*paper, strict=True), "kx", label="paper")
    if "theta_dot" in family or "tilt" in family:
        ax.plot([xs[0], xs[-1]], [xs[0], xs[-1]], ":", color="gray", label="goal")
    ax.set_title(f"{family}: mean, 95 % CI", fontsize=8)
    ax.legend(fontsize=6)


def _nan(value: float | None) -> float:
    return math.nan if value is None else value
