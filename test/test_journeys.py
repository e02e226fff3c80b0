"""The tutorials' commands run as written: docs and commands cannot drift.

Each tutorial page marks the code blocks a reader runs with `<!-- journey: run [timeout=S] -->`
on the line before the block. The test runs a page's marked blocks in order as one bash script
(so exports and background jobs carry over, as in a reader's terminal), with `set -euo
pipefail`, in a scratch directory that links the checkout's inputs (config/, bags/, docs/, test/,
.venv/). Two substitutions keep parallel runs apart: `ROS_DOMAIN_ID=10` becomes the session's
claimed domain, TCP port 5760 a free port. Whatever the script leaves running is stopped with
its process group.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
TUTORIALS = REPO / "docs" / "tutorials"
MARKED = re.compile(r"^<!-- journey: run(?: timeout=(\d+))? -->\n```bash\n(.*?)^```$", re.M | re.S)
LINKED = ("config", "bags", "docs", "test", ".venv")
DEFAULT_TIMEOUT = 60


def journey(page: Path) -> tuple[str, int]:
    """A page's marked blocks as one script, and its time budget (the blocks' timeouts added up)."""
    blocks = MARKED.findall(page.read_text())
    budget = sum(int(t or DEFAULT_TIMEOUT) for t, _ in blocks)
    return "set -euo pipefail\n" + "\n".join(code for _, code in blocks), budget


def test_every_tutorial_has_marked_blocks():
    pages = sorted(TUTORIALS.glob("*.md"))
    assert {p.stem for p in pages} >= {"simulate-swarm", "autopilot", "calibrate"}
    for page in pages:
        if page.stem != "index":
            assert journey(page)[0].count("\n") > 3, f"{page.name}: no marked code blocks"


def _stop_group(pgid: int, wait_until) -> None:
    for sig in (signal.SIGINT, signal.SIGKILL):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return

        def gone() -> bool:
            try:
                os.killpg(pgid, 0)
            except ProcessLookupError:
                return True
            return False

        try:
            wait_until(gone, timeout=10, what=f"process group {pgid} to exit")
            return
        except TimeoutError:
            continue


@pytest.mark.parametrize("name", ["simulate-swarm", "autopilot", "calibrate"])
def test_journey_runs(name, tmp_path, ros_domain_id, wait_until):
    from mavlink_harness import free_port

    script, budget = journey(TUTORIALS / f"{name}.md")
    script = script.replace("ROS_DOMAIN_ID=10", f"ROS_DOMAIN_ID={ros_domain_id}")
    script = re.sub(r"\b5760\b", str(free_port()), script)
    for entry in LINKED:
        (tmp_path / entry).symlink_to(REPO / entry)
    (tmp_path / "journey.sh").write_text(script)
    log = tmp_path / "journey.log"
    with log.open("w") as out:
        proc = subprocess.Popen(["bash", "journey.sh"], cwd=tmp_path, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            code = proc.wait(timeout=budget)
        except subprocess.TimeoutExpired:
            code = None
        finally:
            _stop_group(proc.pid, wait_until)
            proc.wait(timeout=10)
    output = log.read_text()
    assert code == 0, f"{name}: exit {code} (budget {budget} s)\n{output[-6000:]}"


def _command_lines(code: str) -> list[str]:
    """Shell lines with `\\` continuations joined and spaces normalized."""
    return [" ".join(line.split()) for line in code.replace("\\\n", " ").splitlines() if line.strip()]


def test_readme_front_door_commands_are_the_tutorials():
    """README's journeys show commands that the tutorials have (and, for drone-energy, run)."""
    readme = (REPO / "README.md").read_text()
    assert len(readme.splitlines()) < 200, "README is the front door: the rest belongs in docs/"
    journeys = readme[readme.index("## Three journeys"):]
    journeys = journeys[:journeys.index("\n## ", 1)]
    shown = [line for code in re.findall(r"```bash\n(.*?)```", journeys, re.S) for line in _command_lines(code)]
    assert len(shown) >= 3
    pages = sorted(TUTORIALS.glob("*.md"))
    ran = {line for page in pages for _, code in MARKED.findall(page.read_text()) for line in _command_lines(code)}
    anywhere = {line for page in pages for code in re.findall(r"```bash\n(.*?)```", page.read_text(), re.S)
                for line in _command_lines(code)}
    for line in shown:
        if line.startswith("drone-energy"):
            assert line in ran, f"README command not run by a tutorial: {line}"
        else:
            assert line in anywhere, f"README command not in a tutorial: {line}"
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", readme):
        if "://" not in target:
            assert (REPO / target).exists(), f"README links to a missing file: {target}"
