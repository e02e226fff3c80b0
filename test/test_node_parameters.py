"""The docs and the params files say what each node declares AT RUN TIME: names, defaults, types, run-time flag.

Each node is started as a real process (the installed executable) with no parameter given (but see
`start`), and its parameter services are asked: list_parameters, get_parameters (the values, i.e. the
defaults), describe_parameters (the type, read-only or not). That is compared with

* the user guide's parameter table of the node (docs/guide/*.md, `| `name` | default | meaning |`,
  parsed here: a backticked or bare literal, `""`, `[a, b, ..., z] (n values)`, or backticked list items);
  a table row for a parameter the node does not declare, a declared one missing from the table, another
  default or another type (`1` for a double) all fail; **(run time)** must mark exactly the changeable ones;
* the node's params file in config/ (every declared parameter with its run-time default), which the node,
  started with it, reads back as written.

Nothing here reads the parameter tables in the code (PARAMETERS): the running node is the reference.
"""

from __future__ import annotations

import re
import socket
import subprocess
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from ros_probe import exe

REPO = Path(__file__).resolve().parent.parent
#: rclpy's own parameters, on every node.
BUILTIN = {"use_sim_time", "start_type_description_service"}
#: Read-only views of the model a node shows (`model.<name>`): documented as such, not in the table.
VIEW_PREFIX = "model."

#: executable -> its ROS node name
ROS_NAME = {"recorder_node": "recorder"}
#: node -> (guide page, heading of its table's section, params file in config/)
DOCS = {
    "belief_node": ("runtime.md", "## belief_node parameters", "belief_node.yaml"),
    "sim_node": ("runtime.md", "## sim_node parameters", "sim_node.yaml"),
    "mavlink_bridge": ("mavlink.md", "## mavlink_bridge parameters", "mavlink_bridge.yaml"),
    "recorder_node": ("recording.md", "## recorder_node", "recorder_node.yaml"),
    "charger_node": ("pads.md", "## charger_node", "charger_node.yaml"),
}

PY_TYPE = {ParameterType.PARAMETER_BOOL: bool, ParameterType.PARAMETER_INTEGER: int,
           ParameterType.PARAMETER_DOUBLE: float, ParameterType.PARAMETER_STRING: str,
           ParameterType.PARAMETER_BOOL_ARRAY: list, ParameterType.PARAMETER_INTEGER_ARRAY: list,
           ParameterType.PARAMETER_DOUBLE_ARRAY: list, ParameterType.PARAMETER_STRING_ARRAY: list}


def guide_table(page: str, heading: str) -> dict[str, tuple[str, str]]:
    """name -> (default cell, meaning cell) of the first table after `heading` (to the next `## `)."""
    text = (REPO / "docs" / "guide" / page).read_text()
    start = next(i for i, line in enumerate(text.splitlines()) if line.startswith(heading))
    rows: dict[str, tuple[str, str]] = {}
    for line in text.splitlines()[start + 1:]:
        if line.startswith("## "):
            break
        m = re.match(r"^\| `([a-z_]+)` \| (.*?) \| (.*) \|$", line)
        if m:
            assert m.group(1) not in rows, f"{page}: {m.group(1)} twice in the table"
            rows[m.group(1)] = (m.group(2).strip(), m.group(3))
    assert rows, f"{page}: no parameter table after {heading!r}"
    return rows


def doc_default(cell: str, kind: type) -> object:
    """The default a table cell states, typed as written (`1` an int, `1.0` a float)."""
    if cell == '""':
        return ""
    short = re.fullmatch(r"\[(.+), \.\.\., (.+)\] \((\d+) values\)", cell)
    if short:  # an abbreviated list: its first items, its last one, and its length
        head = [yaml.safe_load(x) for x in short.group(1).split(", ")]
        return ("abbreviated", head, yaml.safe_load(short.group(2)), int(short.group(3)))
    items = re.findall(r"`([^`]*)`", cell)
    if kind is list and len(items) > 1:
        return items
    inner = items[0] if len(items) == 1 and cell == f"`{items[0]}`" else cell
    return inner if kind is str else yaml.safe_load(inner)


def same(doc: object, value: object) -> bool:
    if isinstance(doc, tuple) and doc[0] == "abbreviated":
        _, head, last, n = doc
        return (isinstance(value, list) and len(value) == n and value[-1] == last
                and [float(x) for x in value[:len(head)]] == [float(x) for x in head])
    return type(doc) is type(value) and doc == value


def _free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


@pytest.fixture
def declared(probe, procs, tmp_path):
    """declared(node) -> (name -> (value, python type, read_only), the parameters given at start)."""
    listeners: list[socket.socket] = []

    def start(node: str, params_file: str | None = None):
        given: dict[str, str] = {}
        if node == "mavlink_bridge" and not _free(5760):
            # The default connection (tcp:127.0.0.1:5760) is someone else's here: use a listener of ours instead.
            with socket.socket() as s:
                s.bind(("127.0.0.1", 0))
                given["connection"] = f"tcp:127.0.0.1:{s.getsockname()[1]}"
        if node == "mavlink_bridge":  # something to connect to (it never answers: the link stays down)
            port = int(given.get("connection", "tcp:127.0.0.1:5760").rsplit(":", 1)[1])
            sock = socket.socket()
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(("127.0.0.1", port))
            sock.listen()
            listeners.append(sock)
        args = [exe(node), "--ros-args", "-r", "__ns:=/drift"]
        if params_file:
            args += ["--params-file", str(REPO / "config" / params_file)]
        for k, v in given.items():
            args += ["-p", f"{k}:={v}"]
        proc = procs.start(args, cwd=tmp_path)  # recorder_node's default output is made in the working directory
        client = AsyncParameterClient(probe.node, f"/drift/{ROS_NAME.get(node, node)}")
        probe.wait(client.services_are_ready, 60, f"{node}'s parameter services")
        names = probe.wait(lambda f=client.list_parameters(): f.done() and f, 20, "list_parameters").result().result.names
        names = sorted(set(names) - BUILTIN)
        values = probe.wait(lambda f=client.get_parameters(names): f.done() and f, 20, "get_parameters").result().values
        described = probe.wait(lambda f=client.describe_parameters(names): f.done() and f, 20,
                               "describe_parameters").result().descriptors
        procs.stop(proc)
        out = {}
        for name, value, d in zip(names, values, described, strict=True):
            out[name] = (parameter_value_to_python(value), PY_TYPE[value.type], d.read_only)
        return out, given

    yield start
    for sock in listeners:
        sock.close()


@pytest.mark.parametrize("node", sorted(DOCS))
def test_the_guide_and_the_params_file_state_what_the_running_node_declares(declared, node):
    page, heading, params_file = DOCS[node]
    running, given = declared(node)
    table = {k: v for k, v in running.items() if not k.startswith(VIEW_PREFIX)}
    assert len(table) >= 5, running  # the node really answered with its parameters
    rows = guide_table(page, heading)
    assert sorted(rows) == sorted(table), (f"{page} table vs {node} at run time: only in the docs "
                                           f"{sorted(set(rows) - set(table))}, only in the node "
                                           f"{sorted(set(table) - set(rows))}")
    problems = []
    for name, (value, kind, read_only) in sorted(table.items()):
        cell, meaning = rows[name]
        doc = doc_default(cell, kind)
        if name not in given and not same(doc, value):
            problems.append(f"{name}: the docs say {cell} ({type(doc).__name__}), the node has {value!r} "
                            f"({kind.__name__})")
        if not isinstance(doc, tuple) and type(doc) is not kind:
            problems.append(f"{name}: the docs' {cell} is a {type(doc).__name__}, the node declares a {kind.__name__}")
        if ("**(run time)**" in meaning) != (not read_only):
            problems.append(f"{name}: changeable at run time is {not read_only}, the docs say otherwise")
    assert not problems, f"{page}:\n" + "\n".join(problems)
    if params_file:
        doc = yaml.safe_load((REPO / "config" / params_file).read_text())["/**"]["ros__parameters"]
        assert sorted(doc) == sorted(table), params_file
        for name, (value, kind, _) in table.items():
            if name not in given:
                assert type(doc[name]) is kind and doc[name] == value, f"{params_file}: {name} {doc[name]!r} vs {value!r}"


@pytest.mark.parametrize("node", sorted(DOCS))
def test_the_node_reads_its_params_file_back_as_written(declared, node, tmp_path):
    """rcl's params-file parser (not PyYAML) reads every literal of the generated file as the declared type."""
    params_file = DOCS[node][2]
    running, given = declared(node, params_file)
    doc = yaml.safe_load((REPO / "config" / params_file).read_text())["/**"]["ros__parameters"]
    wrong = {k: (v, running[k][0]) for k, v in doc.items() if k not in given
             and (running[k][1] is not type(v) or running[k][0] != v)}
    assert not wrong, f"{params_file}: file value vs value read by the node: {wrong}"
    # ... and it did read the file: one numeric value made a string there is refused at start-up.
    name = next(k for k, v in doc.items() if k not in given and type(v) in (int, float))
    text = (REPO / "config" / params_file).read_text()
    bad = tmp_path / params_file
    bad.write_text(re.sub(rf"(?m)^    {name}: .*$", f"    {name}: 'oops'", text, count=1))
    out = subprocess.run([exe(node), "--ros-args", "-r", "__ns:=/drift", "--params-file", str(bad)],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert out.returncode == 2 and f"parameter {name}:" in out.stdout + out.stderr, (out.returncode, out.stderr)
