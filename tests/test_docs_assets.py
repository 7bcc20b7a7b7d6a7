"""The documentation's figures: what the pages embed exists, is light enough, is
captioned from the runs that drew it (docs/assets/figures.json), and covers every
results page and every registered task. Reads files only (no experiment, no build)."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest
from sapsom_rs.tasks import TASKS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
ASSETS = DOCS / "assets"
PAGES = [*sorted(DOCS.rglob("*.md")), ROOT / "README.md"]
#: The weight all of docs/assets may reach (bytes).
BUDGET = 15_000_000
IMAGE = re.compile(r"!\[[^\]]*\]\(([^)\s]+)[^)]*\)|<img[^>]*\ssrc=\"([^\"]+)\"")
PICTURE = (".png", ".gif", ".webp", ".jpg", ".jpeg", ".svg")


def images_of(page: Path) -> list[str]:
    """Every image path a page embeds, as written (local ones only)."""
    found = [a or b for a, b in IMAGE.findall(page.read_text())]
    return [p for p in found if not re.match(r"[a-z]+://", p)]


def resolved(page: Path, path: str) -> Path:
    return (page.parent / path.split("#")[0]).resolve()


@pytest.fixture(scope="module")
def build() -> ModuleType:
    spec = importlib.util.spec_from_file_location("docs_figures_build", DOCS / "figures/build.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def manifest() -> dict:
    return json.loads((ASSETS / "figures.json").read_text())


def test_every_embedded_image_exists() -> None:
    missing = [
        f"{page.relative_to(ROOT)}: {path}"
        for page in PAGES
        for path in images_of(page)
        if not resolved(page, path).is_file()
    ]
    assert not missing
    assert sum(len(images_of(p)) for p in PAGES) >= 2 * len(TASKS) + 10


def test_assets_weigh_at_most_the_budget() -> None:
    files = [p for p in ASSETS.rglob("*") if p.is_file()]
    assert any(p.suffix == ".gif" for p in files)
    assert sum(p.stat().st_size for p in files) <= BUDGET


def test_every_asset_is_embedded_and_listed(manifest: dict) -> None:
    """No image weighs in the repository without a page showing it, and every one
    was written by a job of the figures script."""
    embedded = {resolved(page, path) for page in PAGES for path in images_of(page)}
    listed = {
        (ASSETS / job / image).resolve()
        for job, entry in manifest["jobs"].items()
        for image in entry["images"]
    }
    on_disk = {p.resolve() for p in ASSETS.rglob("*") if p.suffix in PICTURE}
    assert on_disk <= embedded, sorted(map(str, on_disk - embedded))
    assert on_disk == listed, sorted(map(str, on_disk ^ listed))


def test_every_results_page_shows_a_figure() -> None:
    pages = sorted((DOCS / "results").glob("*.md"))
    assert len(pages) >= 4
    assert [p.name for p in pages if not images_of(p)] == []


def test_every_registered_task_is_animated_on_the_tasks_or_gallery_page(
    build: ModuleType,
) -> None:
    shown = {
        resolved(page, path)
        for page in (DOCS / "results/tasks.md", DOCS / "gallery.md")
        for path in images_of(page)
    }
    for env_id in TASKS:
        gif = (ASSETS / "tasks" / build.task_slug(env_id) / "episode.gif").resolve()
        assert gif in shown, env_id
        assert gif.stat().st_size > 1000, env_id


def test_every_registered_task_and_the_paper_have_a_job_and_a_run(
    build: ModuleType, manifest: dict
) -> None:
    jobs = {job.name: job for job in build.all_jobs()}
    assert "reproduce" in jobs
    assert {j.env_id for j in jobs.values() if j.env_id} == set(TASKS)
    assert set(jobs) <= set(manifest["jobs"]), sorted(set(jobs) - set(manifest["jobs"]))
    for name, entry in manifest["jobs"].items():
        assert entry["command"] == jobs[name].command()
        assert {i.target for i in jobs[name].images} == set(entry["images"])


def test_the_pages_carry_the_captions_of_the_runs(build: ModuleType, manifest: dict) -> None:
    """Each figure block is what the script writes from figures.json (the command,
    seed, budget and numbers of the run), and every embedded asset sits in one."""
    stale = [
        str(page.relative_to(ROOT))
        for page in PAGES
        if build.render_page(page, page.read_text(), manifest) != page.read_text()
    ]
    assert not stale, f"run `python docs/figures/build.py --pages`: {stale}"
    for page in PAGES:
        outside = build.FIGURE_BLOCK.sub("", build.NAMED_BLOCK.sub("", page.read_text()))
        assert [p for p in images_of(page) if "assets/" in p and p in outside] == [], page
