"""The documentation site builds with no warning, and its generated reference cannot drift.

* The site is built once per session with `mkdocs build --strict` into a temp dir (any warning,
  e.g. a broken link or anchor, fails it), through the same hook as scripts/docs.sh.
* CLI drift: every subcommand and flag of the programs, read from their parsers here, is on the
  built CLI page, in that command's section.
* Node drift: each node is started as a real process (the installed executable); every
  parameter it declares (its list_parameters service) and every topic and service it offers
  (the ROS graph) must be on the built node page, in its section, and every documented one
  must be offered.
"""

from __future__ import annotations

import argparse
import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "docs" / "_hooks"))
import docgen  # noqa: E402

#: rclpy's own parameters and graph entities, present on every node (not ours to document).
BUILTIN_PARAMETERS = {"use_sim_time", "start_type_description_service"}
BUILTIN_TOPICS = {"/rosout", "/parameter_events"}
BUILTIN_SERVICE_SUFFIXES = ("/describe_parameters", "/get_parameter_types", "/get_parameters", "/list_parameters",
                            "/set_parameters", "/set_parameters_atomically", "/get_type_description")


@pytest.fixture(scope="session")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, f"mkdocs build --strict failed:\n{run.stdout}\n{run.stderr}"
    return out


def sections(page: Path, levels: str = "23") -> dict[str, str]:
    """The page's text split at headings of `levels`: heading id -> the unescaped HTML up to the next one."""
    text = page.read_text()
    parts = re.split(rf'<h[{levels}] id="([^"]+)"', text)
    return {parts[i]: html.unescape(parts[i + 1]) for i in range(1, len(parts) - 1, 2)}


def test_site_builds_strict_with_every_page(site):
    for page in ("index.html", "reference/cli/index.html", "reference/nodes/index.html", "reference/api/index.html",
                 "tutorials/simulate-swarm/index.html", "tutorials/autopilot/index.html",
                 "tutorials/calibrate/index.html", "results/table2/index.html"):
        assert (site / page).is_file(), page
    sys.path.insert(0, str(REPO / "docs" / "_hooks"))
    import docgen

    pages = {g: (site / f"reference/api/{g}/index.html").read_text() for g in docgen.API_GROUPS}
    index = (site / "reference/api/index.html").read_text()
    for module in docgen.api_modules():  # every module on the page of its part, and listed in the index
        assert f'id="{module}"' in pages[docgen.api_group(module)], module
        assert f"<code>{module}</code>" in index, module
    for module, group in (("drone_energy.model", "core"), ("drone_energy.pads.sim", "pads"),
                          ("drone_energy.swarm.runner", "swarm"), ("msg_adapters.battery", "msg_adapters")):
        assert docgen.api_group(module) == group


def _commands(prog: str, parser: argparse.ArgumentParser):
    """(full command, parser) for a parser and its subcommands, read from argparse here (not docgen)."""
    yield prog, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(f"{prog} {name}", sub)


def _anchor(command: str) -> str:
    return command.replace(" ", "-")


def test_cli_reference_has_every_command_and_flag(site):
    from drone_energy.cli import build_parser
    from sim.autopilot_emulator import build_parser as emulator_parser

    page = sections(site / "reference/cli/index.html")
    parsers = [("drone-energy", build_parser()), ("autopilot_emulator", emulator_parser()),
               ("belief_group", docgen.get_parser("drone_energy.nodes.belief_group", "parse"))]
    checked = 0
    for prog, parser in parsers:
        for command, p in _commands(prog, parser):
            assert _anchor(command) in page, f"{command}: no section on the CLI page"
            text = page[_anchor(command)]
            for action in p._actions:
                if isinstance(action, argparse._HelpAction):
                    continue
                if isinstance(action, argparse._SubParsersAction):
                    for name in action.choices:
                        assert f"{command} {name}" in text, f"{command}: subcommand {name} not listed"
                    continue
                for flag in action.option_strings or [action.metavar or action.dest]:
                    assert f"<code>{flag}</code>" in text, f"{command}: {flag} missing from the CLI page"
                    checked += 1
    assert checked > 100  # every subcommand's flags, not a handful


def _wait_for_graph(probe, what, get, timeout: float = 30.0):
    return probe.wait(get, timeout=timeout, what=what)


def _node_cases(tmp_path: Path, port: int) -> list[tuple[str, str, list[str]]]:
    """(executable, namespace, ROS arguments) of every node in docgen.NODES."""
    cases = {
        "belief_node": ("/drone_0", ["-r", "__ns:=/drone_0", "-p", "policy:=static:20,40"]),
        "sim_node": ("/", ["-p", "drones:=1", "-p", "wait_for_nodes:=120.0"]),
        "recorder_node": ("/", ["-p", f"output:={tmp_path / 'bag'}"]),
        "mavlink_bridge": ("/drone_0", ["-r", "__ns:=/drone_0", "-p", f"connection:=tcp:127.0.0.1:{port}"]),
        "charger_node": ("/site_0", ["-r", "__ns:=/site_0", "-p", "pads:=2"]),
    }
    documented = [exe for exe, *_ in docgen.NODES]
    assert sorted(documented) == sorted(cases), "a node was added to or removed from docgen.NODES: add its case here"
    return [(exe, *cases[exe]) for exe in documented]


def _doc_name(name: str, namespace: str) -> str:
    """A graph name as the reference writes it: relative to the node's namespace, `<ns>` for a drone's."""
    if namespace != "/" and name.startswith(namespace + "/"):
        return name[len(namespace) + 1:]
    return re.sub(r"^/drone_\d+(?=/)", "<ns>", name)


def test_node_reference_has_every_parameter_topic_and_service(site, procs, wait_until, tmp_path):
    from mavlink_harness import free_port
    from rclpy.parameter_client import AsyncParameterClient
    from ros_probe import RosProbe, exe

    page = sections(site / "reference/nodes/index.html", levels="2")
    probe = RosProbe(wait_until, name="docs_probe")
    try:
        for name, namespace, ros_args in _node_cases(tmp_path, free_port()):
            assert name in page, f"{name}: no section on the node page"
            text = page[name]
            before = set(probe.node.get_node_names_and_namespaces())
            proc = procs.start([exe(name), "--ros-args", *ros_args])
            # The node's ROS name, as the graph shows it: the page must give it (params files key on it).
            (node_name, _), = _wait_for_graph(probe, f"{name} in the ROS graph",
                                              lambda b=before: set(probe.node.get_node_names_and_namespaces()) - b)
            assert f"ROS node name <code>{node_name}</code>" in text, f"{name}: node name {node_name} not on the page"
            fqn = f"{namespace.rstrip('/')}/{node_name}"
            client = AsyncParameterClient(probe.node, fqn)
            _wait_for_graph(probe, f"{name}'s parameter services",
                            lambda c=client: c.services_are_ready(), timeout=60)
            future = client.list_parameters()
            probe.wait(future.done, timeout=20, what=f"{name}'s parameter list")
            declared = set(future.result().result.names) - BUILTIN_PARAMETERS
            assert declared, name
            for param in sorted(declared):
                assert f"<code>{param}</code>" in text, f"{name}: parameter {param} missing from the node page"

            documented = {e.name for e in docgen.endpoints(dict((n, m) for n, m, *_ in docgen.NODES)[name])}

            def offered(namespace=namespace, node_name=node_name):
                g = probe.node
                names = set()
                for get in (g.get_publisher_names_and_types_by_node, g.get_subscriber_names_and_types_by_node,
                            g.get_service_names_and_types_by_node, g.get_client_names_and_types_by_node):
                    names |= {n for n, _ in get(node_name, namespace)}
                names = {n for n in names if n not in BUILTIN_TOPICS and not n.endswith(BUILTIN_SERVICE_SUFFIXES)}
                return {_doc_name(n, namespace) for n in names}

            if name != "recorder_node":  # its subscriptions follow its `topics` patterns (documented as such)
                def all_documented(offered=offered, documented=documented):
                    now = offered()
                    return now if documented <= now else None

                seen = _wait_for_graph(probe, f"{name}'s documented endpoints {sorted(documented)}", all_documented)
                for endpoint in sorted(seen):
                    assert f"<code>{endpoint}</code>" in text, f"{name}: {endpoint} missing from the node page"
            procs.stop(proc)
    finally:
        probe.close()


#: Node classes that are not programs of their own (the swarm runner's internal monitor).
INTERNAL_NODES = {"drone_energy.swarm.monitor"}


def test_every_node_and_program_is_in_the_reference():
    """A new node class or console script cannot be left out of docgen's lists."""
    nodes = {module for _, module, *_ in docgen.NODES}
    for path in sorted([*(REPO / "drone_energy").rglob("*.py"), *(REPO / "sim").rglob("*.py")]):
        if re.search(r"^class \w+\((?:rclpy\.node\.)?Node\)", path.read_text(), re.M):
            module = ".".join(path.relative_to(REPO).with_suffix("").parts)
            assert module in nodes | INTERNAL_NODES, f"{module} defines a node: add it to docgen.NODES"
    from importlib.metadata import distribution

    programs = {exe for exe, *_ in docgen.NODES} | {title for title, *_ in docgen.CLIS}
    scripts = [e.name for e in distribution("drone_energy").entry_points if e.group == "console_scripts"]
    assert "belief_node" in scripts
    for script in scripts:
        assert script in programs, f"console script {script} is in neither docgen.NODES nor docgen.CLIS"
