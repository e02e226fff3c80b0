"""MkDocs hooks: the generated reference pages, the results files, and README sections shown in place.

* `on_files` adds docgen.PAGES (CLI, node and API references), built from the code at every
  build (they never exist on disk, so they cannot go stale), and the committed results/*.md and
  *.png under results/.
* `on_page_markdown` replaces `<!-- generated: NAME -->` with docgen.SNIPPETS[NAME]() (e.g. the
  policy specs from the policy registry), `<!-- results-list -->` with the results files, and a
  line `<!-- readme-section: TITLE -->` with the README section whose heading starts with TITLE,
  down to the next heading of the same or a higher level, less the subsections that another
  marker (on any page) shows, so that no text appears twice.
"""

from __future__ import annotations

import logging
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from mkdocs.structure.files import File, Files

sys.path.insert(0, str(Path(__file__).resolve().parent))
import docgen  # noqa: E402

log = logging.getLogger("mkdocs.hooks.drone_energy")
REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
DOCS = REPO / "docs"
MARKER = re.compile(r"^<!-- readme-section: (.+?) -->$", re.M)
RESULTS_LIST = "<!-- results-list -->"
SNIPPET = re.compile(r"^<!-- generated: ([a-z-]+) -->$", re.M)


# ------------------------------------------------------------------------ README sections


@dataclass
class Section:
    level: int
    title: str
    start: int  # line index of the heading
    end: int  # line index after its last line (subsections included)


def sections(text: str) -> list[Section]:
    """The README's headings (outside code blocks), each with its extent."""
    lines = text.splitlines()
    found: list[Section] = []
    in_code = False
    for i, line in enumerate(lines):
        if line.startswith("```"):
            in_code = not in_code
        if not in_code and line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            found.append(Section(level, line[level:].strip(), i, len(lines)))
    for k, s in enumerate(found):
        s.end = next((t.start for t in found[k + 1:] if t.level <= s.level), len(lines))
    return found


def find(title: str, secs: list[Section]) -> Section | None:
    return next((s for s in secs if s.title.startswith(title)), None)


def claimed_titles() -> list[str]:
    """Every TITLE that a docs page shows through a marker."""
    return [m.group(1) for page in sorted(DOCS.rglob("*.md")) for m in MARKER.finditer(page.read_text())]


def section_text(title: str, text: str, claimed: list[str]) -> str:
    """The section's lines, less the subsections whose own titles are claimed by other markers."""
    lines = text.splitlines()
    secs = sections(text)
    top = find(title, secs)
    if top is None:
        # Lenient on purpose: README headings are edited by several people; the page says so.
        log.info("README.md has no section %r", title)
        return f"*(README section \"{title}\" not found.)*\n"
    skip = [s for t in claimed if t != title and (s := find(t, secs)) and top.start < s.start < top.end]
    keep = [line for i, line in enumerate(lines[top.start:top.end], top.start)
            if not any(s.start <= i < s.end for s in skip)]
    return "\n".join(keep).rstrip() + "\n"


# ---------------------------------------------------------------------------------- hooks


def results_files() -> list[Path]:
    """The committed results tables and figures: shown as they are, under results/ in the site."""
    return sorted(p for p in (REPO / "results").iterdir() if p.suffix in (".md", ".png"))


def on_files(files: Files, config) -> Files:
    for path, make in docgen.PAGES.items():
        files.append(File.generated(config, path, content=make()))
    for path in results_files():
        files.append(File.generated(config, f"results/{path.name}", abs_src_path=str(path)))
    return files


def results_list() -> str:
    rows = []
    for path in results_files():
        if path.suffix == ".md":
            title = next((ln.lstrip("# ").strip() for ln in path.read_text().splitlines() if ln.startswith("#")), path.stem)
            rows.append(f"* [{title}]({path.name}) (`results/{path.name}`)")
    return "\n".join(rows) + "\n"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if RESULTS_LIST in markdown:
        markdown = markdown.replace(RESULTS_LIST, results_list())
    markdown = SNIPPET.sub(lambda m: docgen.SNIPPETS[m.group(1)](), markdown)
    if "readme-section" not in markdown:
        return markdown
    text = README.read_text()
    claimed = claimed_titles()
    return MARKER.sub(lambda m: section_text(m.group(1), text, claimed), markdown)
