"""The README is a front page and the docs hold together: links, anchors and paths resolve."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.helpers.processes import ROOT

DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *DOCS]
# Pages other branches add (faults, bounds, outputs, maps); linked already. Empty this set
# once they are merged, so their links are checked like every other.
PENDING = {"docs/faults.md", "docs/bounds.md", "docs/outputs.md", "docs/maps.md"}
LINK = re.compile(r"\]\(([^)\s]+)\)")
PATH = re.compile(
    r"`((?:workers|service|schemas|driftfleet|clients|tests|benchmarks|scripts|examples|docs)"
    r"/[\w/.\-]*)`"
)


def slug(heading: str) -> str:
    """GitHub's anchor for a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {slug(m) for m in re.findall(r"^#+ (.+)$", text, flags=re.M)}


def test_readme_is_a_front_page() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    assert "## Quick start" in text
    assert "![" in text and "(docs/paper-map.png)" in text
    for page in DOCS:
        assert f"(docs/{page.name})" in text, f"README does not link docs/{page.name}"
    for name in PENDING:
        assert f"({name})" in text


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_and_anchors_resolve(page: Path) -> None:
    for target in LINK.findall(page.read_text()):
        if target.startswith(("http://", "https://", "mailto:")):
            continue
        file, _, anchor = target.partition("#")
        path = (page.parent / file).resolve() if file else page
        relative = path.relative_to(ROOT).as_posix()
        if relative in PENDING:
            continue
        assert path.exists(), f"{page.name} links {target}: no such file"
        if anchor and path.suffix == ".md":
            assert anchor in anchors(path), f"{page.name} links {target}: no such heading"


@pytest.mark.parametrize(
    "page", [p for p in PAGES if p.name != "CHANGELOG.md"], ids=lambda p: p.name
)
def test_paths_named_in_the_docs_exist(page: Path) -> None:
    # The changelog names paths that moved away on purpose; every other page names today's.
    for name in PATH.findall(page.read_text()):
        assert (ROOT / name.rstrip("/")).exists(), f"{page.name} names {name}: no such path"


def test_slug_matches_github() -> None:
    assert slug("Path planners (`python -m benchmarks.bench_planners`)") == (
        "path-planners-python--m-benchmarksbench_planners"
    )
    assert slug("Geographic missions: lon/lat, NetCDF currents") == (
        "geographic-missions-lonlat-netcdf-currents"
    )
