"""Every document a user needs is in the repository, and the README stays true to the CLI
(issue 8, item 12)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from monopod.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_the_docs_exist():
    names = {p.name for p in DOCS}
    assert {"model.md", "units.md", "file-formats.md"} <= names


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_links_stay_inside_the_repository_and_resolve(doc):
    text = doc.read_text()
    assert "../shared" not in text and "SPEC.md" not in text
    for target in LINK.findall(text):
        if re.match(r"[a-z]+://", target):
            continue
        path = (doc.parent / target).resolve()
        assert path.is_relative_to(ROOT), f"{doc.name}: {target} leaves the repository"
        assert path.exists(), f"{doc.name}: {target} does not exist"


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation but '-' dropped, spaces to '-'."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_links_to_a_section_name_one_that_exists(doc):
    for target, anchor in re.findall(r"\]\(([^)#\s]*)#([^)\s]+)\)", doc.read_text()):
        path = (doc.parent / target).resolve() if target else doc
        if path.suffix != ".md":
            continue
        headings = re.findall(r"^#+ (.*)$", path.read_text(), re.M)
        assert anchor in {_slug(h) for h in headings}, f"{doc.name}: {target}#{anchor}"


def test_the_readme_cites_the_paper_by_title_and_authors():
    text = " ".join((ROOT / "README.md").read_text().split())
    assert "Compliant and Adaptive Control of a Planar Monopod Hopper in Rough Terrain" in text
    assert "Ijspeert" in text


def _options(parser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings}


def test_every_option_of_every_subcommand_is_in_the_readme():
    readme = (ROOT / "README.md").read_text()
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    parsers = dict(sub)
    gait = next(a for a in sub["gait"]._actions if a.dest == "gait_command").choices
    parsers.update({f"gait {k}": v for k, v in gait.items()})
    missing = {}
    for name, p in parsers.items():
        if name == "gait":
            continue
        assert f"monopod {name}" in readme, name
        lost = {o for o in _options(p) - {"-h", "--help"}
                if o not in readme and f"--[no-]{o.removeprefix('--no-').lstrip('-')}"
                not in readme}
        if lost:
            missing[name] = sorted(lost)
    assert missing == {}
