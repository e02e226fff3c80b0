"""Every figure and table of README.md, docs/ and results/ names the command that made it, and that
command exists (static: nothing is run, the drone-energy commands are only parsed).

Where a page says which command made a figure or table (nearest first):
* a `<!-- made by: CMD -->` line just above it (CMD: commands joined by ", then ", remarks in
  parentheses);
* in results/*.md, the generated section it sits in (`<!-- NAME:begin (CMD) -->` .. `<!-- NAME:end -->`),
  else the file's own "Made by `CMD`" line (the generators write both);
* tables that docs/_hooks/results_tables.py builds from the results files at each docs build
  (`<!-- generated: NAME -->`) name their file and its command themselves.
Which need one: every image; every table in results/ and docs/results/; every other table whose
header names a statistic (a measured table: median, p99, error, ...).
"""

from __future__ import annotations

import re
import shlex
import sys
from pathlib import Path

import pytest

from drone_energy.cli import build_parser

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "docs" / "_hooks"))
import results_tables  # noqa: E402

PAGES = [REPO / "README.md", *sorted(p for p in (REPO / "docs").rglob("*.md") if "_hooks" not in p.parts),
         *sorted((REPO / "results").glob("*.md"))]
MADE_BY = re.compile(r"^<!-- made by: (.+) -->$")
SECTION = re.compile(r"^<!-- ([a-z-]+):begin(?: \((.+)\))? -->$")
FILE_MADE_BY = re.compile(r"Made by `([^`]+)`")
IMAGE = re.compile(r"!\[[^\]]*\]\(([^)\s]+\.png)\)")
STATISTIC = re.compile(r"\b(median|mean|p50|p90|p99|error|coverage|wall|CPU)\b", re.I)
#: Pages whose measured tables are not annotated yet, and why.
NOT_YET: dict[str, str] = {}


def command_problems(text: str) -> list[str]:
    """What is wrong with the commands of a made-by text ([] when each exists and parses)."""
    problems = []
    for part in re.sub(r"\s*\([^)]*\)", "", text).split(", then "):
        tokens = shlex.split(part.strip().strip("`"))
        while tokens and tokens[0] in ("nice", "-n", "10", ".venv/bin/python", "python"):
            tokens.pop(0)
        if not tokens:
            problems.append(f"{text!r}: no command")
        elif tokens[0] in ("drone-energy", ".venv/bin/drone-energy"):
            try:
                build_parser().parse_args(tokens[1:])
            except SystemExit:
                problems.append(f"{part!r}: drone-energy does not take these arguments")
        elif not (REPO / tokens[0]).is_file():
            problems.append(f"{part!r}: no file {tokens[0]} in the repository")
        else:
            source = (REPO / tokens[0]).read_text()
            problems += [f"{part!r}: {tokens[0]} has no option {t}" for t in tokens[1:]
                         if t.startswith("--") and f'"{t.split("=")[0]}"' not in source]
    return problems


def items(path: Path):
    """(kind, line number, text, the made-by text or None, required) of each image and table of a page."""
    lines = path.read_text().splitlines()
    rel = path.relative_to(REPO).as_posix()
    in_results = rel.startswith(("results/", "docs/results/"))
    file_made_by = next((m.group(1) for ln in lines[:6] if (m := FILE_MADE_BY.search(ln))), None) \
        if rel.startswith("results/") else None
    fence, open_sections, i = False, {}, 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            fence = not fence
        if fence:
            i += 1
            continue
        if m := SECTION.match(line):
            open_sections[m.group(1)] = m.group(2)
        elif line.startswith("<!-- ") and line.endswith(":end -->"):
            open_sections.pop(line[5:-8], None)
        above = [ln for ln in lines[max(0, i - 3):i] if ln.strip()][-2:]
        explicit = next((m.group(1) for ln in reversed(above) if (m := MADE_BY.match(ln))), None)
        section = next((c for c in reversed(list(open_sections.values())) if c), None)
        made_by = explicit or section or file_made_by
        if line.startswith("|"):
            start = i
            while i < len(lines) and lines[i].startswith("|"):
                i += 1
            required = (in_results or bool(STATISTIC.search(line))) and rel not in NOT_YET
            yield "table", start + 1, line, made_by, required
            continue
        for m in IMAGE.finditer(line):
            yield "image", i + 1, m.group(1), made_by, True
        i += 1


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_every_figure_and_table_names_an_existing_command(page):
    problems = []
    for kind, line, text, made_by, required in items(page):
        if made_by is None:
            if required:
                problems.append(f"line {line}: {kind} {text[:60]!r} says no command that made it")
        else:
            problems += [f"line {line}: {p}" for p in command_problems(made_by)]
    assert not problems, "\n".join(problems)


def test_every_results_figure_is_shown_with_its_command():
    shown = {Path(src).name for page in PAGES for kind, _, src, made_by, _ in items(page)
             if kind == "image" and made_by}
    assert sorted(p.name for p in (REPO / "results").glob("*.png") if p.name not in shown) == []


def test_generated_results_tables_read_the_results_files_and_name_their_commands():
    for name, make in results_tables.SNIPPETS.items():
        text = make()  # raises when a results file lacks what the page quotes
        named = re.findall(r"made by `([^`]+)`", text) + re.findall(r"\| `((?:bench|scripts)/[^`]+|drone-energy [^`]+)` \|",
                                                                      text)
        assert named or name == "results-summary", f"{name} names no command"
        for cmd in named:
            assert not command_problems(cmd), (name, command_problems(cmd))


def test_the_check_catches_what_it_should():
    # the checker itself: a missing script, an unknown option, a drone-energy typo, a table without a source
    assert command_problems("bench/no_such_bench.py")
    assert command_problems("bench/bench_swarm_modes.py --no-such-flag 3")
    assert command_problems("drone-energy experiment no-such-experiment")
    assert not command_problems("scripts/main.sh, then drone-energy figures (the newest bags/*/mission.json)")
    assert not command_problems("nice -n 10 .venv/bin/python bench/bench_swarm_modes.py --drones 20 --group 10")
