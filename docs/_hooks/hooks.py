"""MkDocs hooks: the generated reference pages, generated snippets and the results files.

* `on_files` adds docgen.PAGES (CLI, node and API references), built from the code at every
  build (they never exist on disk, so they cannot go stale), and the committed results/*.md and
  *.png under results/.
* `on_page_markdown` replaces `<!-- generated: NAME -->` with SNIPPETS[NAME]() (docgen's, e.g. the
  policy specs from the policy registry, and results_tables', the figures the pages quote, read
  from the results files) and `<!-- results-list -->` with the results files.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from mkdocs.structure.files import File, Files

sys.path.insert(0, str(Path(__file__).resolve().parent))
import docgen  # noqa: E402
import results_tables  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
RESULTS_LIST = "<!-- results-list -->"
SNIPPET = re.compile(r"^<!-- generated: ([a-z-]+) -->$", re.M)
SNIPPETS = {**docgen.SNIPPETS, **results_tables.SNIPPETS}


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
    return SNIPPET.sub(lambda m: SNIPPETS[m.group(1)](), markdown)
