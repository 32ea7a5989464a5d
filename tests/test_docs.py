"""The documentation: the README's links, the docs pages, and the blocks ``qpucm tables --write`` replaces."""

from __future__ import annotations

import pathlib
import re
import subprocess

import pytest

from qpucm import scenarios
from qpucm.errors import InvalidArgumentError
from qpucm.tables import MATRIX_BLOCK, MATRIX_PAGE, REPRODUCTION_PAGE, block_names, replace_blocks, write_blocks

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(DOCS.glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
SKIPPED_DIRS = {".git", ".venv", "out", "build", "dist", "__pycache__", "node_modules"}


def _links(page: pathlib.Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)  # not inside code blocks
    return LINK.findall(text)


def _relative(target: str) -> bool:
    return not re.match(r"[a-z][a-z0-9+.-]*:", target) and not target.startswith("#")


def _anchors(page: pathlib.Path) -> set[str]:
    """GitHub's anchors of a page's headings: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    headings = re.findall(r"^#+ (.+?)\s*$", text, flags=re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


def _repository_files() -> list[pathlib.Path]:
    try:
        out = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT, capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        return [ROOT / line for line in out.splitlines() if (ROOT / line).is_file()]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: walk it
        return [
            p for p in ROOT.rglob("*")
            if p.is_file() and not SKIPPED_DIRS.intersection(p.relative_to(ROOT).parts)
            and not p.relative_to(ROOT).parts[0].endswith(".egg-info")
        ]  # fmt: skip


def test_every_page_linked_from_the_readme_exists() -> None:
    linked = [t.split("#")[0] for t in _links(README) if _relative(t) and t.split("#")[0].startswith("docs/")]
    assert {"docs/design.md", "docs/reproduction.md", "docs/backends-and-robots.md"} <= set(linked)
    for target in linked:
        assert (ROOT / target).is_file(), f"README.md links to {target}, which does not exist"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_points_at_an_existing_file(page: pathlib.Path) -> None:
    for target in _links(page):
        if not _relative(target):
            if target.startswith("#"):
                assert target[1:] in _anchors(page), f"{page.name}: no heading for {target}"
            continue
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve()
        assert file.exists(), f"{page.relative_to(ROOT)} links to {target}, which does not exist"
        if anchor and file.suffix == ".md":
            assert anchor in _anchors(file), f"{page.relative_to(ROOT)} links to {target}: no such heading"


def test_no_file_cites_the_background_design_file() -> None:
    banned = "DESIGN" + ".md"  # the project's design document is docs/design.md
    citing = []
    for path in _repository_files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        if banned in text:
            citing.append(str(path.relative_to(ROOT)))
    assert not citing, f"these files cite {banned} instead of docs/design.md: {citing}"


def test_the_design_document_has_the_headings_the_code_cites() -> None:
    text = (DOCS / "design.md").read_text(encoding="utf-8")
    headings = set(re.findall(r"^#+ (.+?)\s*$", text, flags=re.M))
    assert {f"Erratum {i}" for i in range(1, 8)} <= headings
    assert {"Numerical pitfalls", "Metrics", "Public surface", "Module map", "The control pipeline"} <= headings
    assert {"How to add a task", "How to add a robot", "How to add a solver"} <= headings


def test_the_quick_start_commands_are_unchanged() -> None:
    # .ci/run runs these same commands: change both together
    block = '```bash\npython3 -m venv .venv && .venv/bin/pip install -e ".[dev]" && .venv/bin/qpucm run\n'
    block += ".venv/bin/python -m pytest\n```"
    assert block in README.read_text(encoding="utf-8")


def test_every_docs_page_says_how_its_tables_are_regenerated() -> None:
    for page in sorted(DOCS.glob("*.md")):
        if page.name == "link-protocol.md":  # a specification, not a page of results
            continue
        top = "\n".join(page.read_text(encoding="utf-8").splitlines()[:8])
        assert "Regenerate" in top or "has no generated table" in top, f"{page.name}: say how to regenerate it"


def test_the_pages_hold_every_block_qpucm_tables_writes() -> None:
    reproduction = block_names((DOCS / REPRODUCTION_PAGE).read_text(encoding="utf-8"))
    paper = [n for n in scenarios.names() if scenarios.load(n).paper is not None]
    assert reproduction == paper
    assert block_names((DOCS / MATRIX_PAGE).read_text(encoding="utf-8")) == [MATRIX_BLOCK]
    for page in (REPRODUCTION_PAGE, MATRIX_PAGE):  # replacing a block by its own content changes nothing
        text = (DOCS / page).read_text(encoding="utf-8")
        blocks = {
            name: text.split(f"<!-- qpucm tables: {name} -->\n", 1)[1].split(f"<!-- /qpucm tables: {name} -->", 1)[0]
            for name in block_names(text)
        }
        assert replace_blocks(text, blocks) == text


PAGE = """# A page

> Regenerate with `qpucm tables --write`; the marker `<!-- qpucm tables: a -->` quoted here does not count.

<!-- qpucm tables: a -->
| old | table |
|---|---|
<!-- /qpucm tables: a -->

Prose between the blocks stays.

<!-- qpucm tables: b -->
<!-- /qpucm tables: b -->
"""


def test_write_blocks_replaces_what_is_between_the_markers_only(tmp_path: pathlib.Path) -> None:
    page = tmp_path / "page.md"
    page.write_text(PAGE, encoding="utf-8")
    write_blocks(page, {"a": "| new |\n|---|\n| 1 |", "b": "\n\nB\n"})
    text = page.read_text(encoding="utf-8")
    assert "| old |" not in text
    assert "<!-- qpucm tables: a -->\n| new |\n|---|\n| 1 |\n<!-- /qpucm tables: a -->" in text
    assert "<!-- qpucm tables: b -->\nB\n<!-- /qpucm tables: b -->" in text
    assert text.startswith(PAGE.split("<!-- qpucm tables: a -->\n|", 1)[0])  # the quoted marker is prose
    assert "Prose between the blocks stays." in text
    write_blocks(page, {"a": "| new |\n|---|\n| 1 |"})
    assert page.read_text(encoding="utf-8") == text  # idempotent
    assert [p.name for p in tmp_path.iterdir()] == ["page.md"]  # no temporary file left


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("no markers\n", "0 and 0"),
        ("<!-- qpucm tables: a -->\n", "1 and 0"),
        ("<!-- /qpucm tables: a -->\nx\n<!-- qpucm tables: a -->\n", "the closing marker first"),
        ("<!-- qpucm tables: a -->\n<!-- /qpucm tables: a -->\n" * 2, "2 and 2"),
    ],
)
def test_a_missing_or_misplaced_marker_is_an_error_naming_the_page(text: str, why: str) -> None:
    with pytest.raises(InvalidArgumentError, match=why) as info:
        replace_blocks(text, {"a": "x"}, source="docs/x.md")
    assert str(info.value).startswith("docs/x.md: expected")


def test_tables_write_checks_the_pages_before_running_anything(tmp_path: pathlib.Path) -> None:
    from qpucm.cli import main

    # no page at all: a one-line error (exit code 2) before any simulation
    assert main(["tables", "--write", "--docs", str(tmp_path), "--scenario", "bench-rcm-spiral"]) == 2
    (tmp_path / REPRODUCTION_PAGE).write_text("no markers\n", encoding="utf-8")
    assert main(["tables", "--write", "--docs", str(tmp_path), "--scenario", "bench-rcm-spiral"]) == 2
    assert main(["tables", "--write", "--docs", str(tmp_path), "--matrix", "--scenario", "bench-rcm-spiral"]) == 2
    assert main(["tables", "--write", "--docs", str(tmp_path), "--projector", "exact"]) == 2
    assert (tmp_path / REPRODUCTION_PAGE).read_text(encoding="utf-8") == "no markers\n"


def test_tables_write_rewrites_one_scenarios_block_and_nothing_else(tmp_path: pathlib.Path) -> None:
    from qpucm.cli import main

    page = tmp_path / REPRODUCTION_PAGE
    original = (DOCS / REPRODUCTION_PAGE).read_text(encoding="utf-8")
    start, end = "<!-- qpucm tables: bench-rcm-spiral -->\n", "<!-- /qpucm tables: bench-rcm-spiral -->"
    before, rest = original.split(start)
    after = rest.split(end)[1]
    page.write_text(before + start + "stale\n" + end + after, encoding="utf-8")
    assert main(["tables", "--write", "--docs", str(tmp_path), "--scenario", "bench-rcm-spiral"]) == 0  # 2 short runs
    text = page.read_text(encoding="utf-8")
    assert text.startswith(before + start) and text.endswith(end + after)
    block = text[len(before + start) : -len(end + after)]
    assert block.startswith("**bench-rcm-spiral** — ours / paper, Section 7.2 (experiment)\n\n| run |")
    assert "| bench-rcm-spiral [exact] |" in block and "| bench-rcm-spiral [paper] |" in block
