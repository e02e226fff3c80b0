"""Citations in the code point at documentation a user of the repository has.

Static (no ROS): every `docs/...md` path named in a tracked .py file or a config/*.yaml exists, and a section named beside it
(`docs/guide/swarm.md "Scaling"`, also `README "Tests"`) is a heading or a bold paragraph lead of that page;
no module cites the model specification the project was built from, which is not shipped (its content is in
docs/concepts/).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SELF = Path(__file__).resolve()
SPEC = "SPEC" + ".md"  # spelled apart so that this file does not cite it
PATH = re.compile(r"\bdocs/[\w/.-]+?\.md\b")
SECTION = re.compile(r"\b(docs/[\w/.-]+?\.md|README(?:\.md)?),? \\?\"([^\"\\]+)\\?\"")
#: Files that may still cite SPEC.md, with a reason each (none: every module cites docs/concepts/).
PENDING_SPEC: set[str] = set()


def sources() -> dict[str, str]:
    """Every tracked .py file and the shipped config/ YAML files (their comments cite docs too)."""
    files = subprocess.run(["git", "ls-files", "*.py", "config/*.yaml"], cwd=REPO, capture_output=True, text=True,
                           check=True).stdout
    return {f: (REPO / f).read_text() for f in files.split() if (REPO / f).resolve() != SELF and (REPO / f).exists()}


def leads(page: Path) -> list[str]:
    """The page's headings and bold paragraph leads ("**Tests.** ..."), as text."""
    out = []
    for line in page.read_text().splitlines():
        if line.startswith("#"):
            out.append(line.lstrip("#").strip())
        elif m := re.match(r"\*\*(.+?)\*\*", line):
            out.append(m.group(1))
    return [re.sub(r"[`*]", "", s) for s in out]


def test_every_cited_docs_page_exists():
    missing = sorted({(f, p) for f, text in sources().items() for p in PATH.findall(text) if not (REPO / p).is_file()})
    assert not missing, f"cited docs pages that do not exist: {missing}"


def test_every_cited_section_is_a_heading_of_its_page():
    bad = []
    for f, text in sources().items():
        for page, section in SECTION.findall(text):
            path = REPO / ("README.md" if page.startswith("README") else page)
            if path.is_file() and not any(lead.startswith(section.rstrip(".")) for lead in leads(path)):
                bad.append((f, page, section))
    assert not bad, f"cited sections that are no heading of their page: {sorted(set(bad))}"


def test_no_module_cites_the_unshipped_spec():
    citing = {f for f, text in sources().items() if SPEC in text}
    assert citing - PENDING_SPEC == set(), f"cite the docs/concepts/ page instead: {sorted(citing - PENDING_SPEC)}"
    assert PENDING_SPEC <= citing, f"fixed: remove from PENDING_SPEC: {sorted(PENDING_SPEC - citing)}"
