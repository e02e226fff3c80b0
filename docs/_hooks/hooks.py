"""MkDocs hooks: the generated reference pages, and README sections shown in place.

* `on_files` adds docgen.PAGES (CLI and node references), built from the code at every build:
  they never exist on disk, so they cannot go stale.
* `on_page_markdown` replaces a line `<!-- readme-section: TITLE -->` with the README section
  whose heading starts with TITLE (up to the next heading of the same or a higher level), so a
  page can show README text without a second copy of it.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

sys.path.insert(0, str(Path(__file__).resolve().parent))
import docgen  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
MARKER = re.compile(r"^<!-- readme-section: (.+?) -->$", re.M)
RESULTS_LIST = "<!-- results-list -->"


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


def readme_section(title: str, text: str) -> str:
    lines = text.splitlines()
    in_code = False
    start = level = None
    for i, line in enumerate(lines):
        if line.startswith("```"):
            in_code = not in_code
        if in_code or not line.startswith("#"):
            continue
        hashes = len(line) - len(line.lstrip("#"))
        heading = line[hashes:].strip()
        if start is None and heading.startswith(title):
            start, level = i, hashes
        elif start is not None and hashes <= level:
            return "\n".join(lines[start:i]).rstrip() + "\n"
    if start is None:
        raise PluginError(f"README.md has no section {title!r}")
    return "\n".join(lines[start:]).rstrip() + "\n"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if RESULTS_LIST in markdown:
        markdown = markdown.replace(RESULTS_LIST, results_list())
    if "readme-section" not in markdown:
        return markdown
    text = README.read_text()
    return MARKER.sub(lambda m: readme_section(m.group(1), text), markdown)
