"""Reference pages generated from the code: the CLIs from their argparse parsers, the nodes
from their own parameter tables and their create_publisher / create_subscription /
create_service calls.

Used by the MkDocs hook (docs/_hooks/hooks.py, at every build) and by the drift tests
(test/test_docs.py), so the pages and the checks read the same code. Importing a node
module imports rclpy (no node is started); the CLI parsers are built, never run.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import inspect
import textwrap
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# ---------------------------------------------------------------------------------- CLIs

#: (title, module, how to get the parser): every command-line program documented.
CLIS: list[tuple[str, str, str]] = [
    ("drone-energy", "drone_energy.cli", "build_parser"),
    ("autopilot_emulator", "sim.autopilot_emulator", "build_parser"),
    ("belief_group", "drone_energy.nodes.belief_group", "parse"),
]


class _Captured(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__("parser captured")
        self.parser = parser


def get_parser(module: str, attr: str) -> argparse.ArgumentParser:
    """The parser of a CLI: build_parser() if the module has one, else the parser its function
    builds inline, captured at its parse_args call (never run)."""
    fn = getattr(importlib.import_module(module), attr)
    if attr == "build_parser":
        return fn()
    original = argparse.ArgumentParser.parse_args

    def capture(self, *args, **kwargs):
        raise _Captured(self)

    argparse.ArgumentParser.parse_args = capture  # type: ignore[method-assign]
    try:
        fn([attr])
    except _Captured as got:
        return got.parser
    finally:
        argparse.ArgumentParser.parse_args = original  # type: ignore[method-assign]
    raise RuntimeError(f"{module}.{attr} built no argparse parser")


def _subparsers(parser: argparse.ArgumentParser) -> Iterator[tuple[str, argparse.ArgumentParser, str]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, sub, helps.get(name, "")


def walk_parsers(prog: str, parser: argparse.ArgumentParser) -> Iterator[tuple[str, argparse.ArgumentParser, str]]:
    """(full command, parser, one-line help) for the parser and every subcommand, depth first."""
    yield prog, parser, parser.description or ""
    for name, sub, text in _subparsers(parser):
        for full, p, t in walk_parsers(f"{prog} {name}", sub):
            yield full, p, t or text


def cli_flags(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string (--flag, -f) and positional name of one parser level."""
    out: set[str] = set()
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        out.update(a.option_strings or [a.dest])
    return out


def _cell(text: Any) -> str:
    """Text for one Markdown table cell (no pipes, no newlines, no raw HTML)."""
    return str(text).replace("|", "\\|").replace("\n", " ").replace("<", "&lt;").replace(">", "&gt;")


def _default(a: argparse.Action) -> str:
    if isinstance(a, (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._CountAction)) or a.default in (
        None,
        argparse.SUPPRESS,
        [],
    ):
        return ""
    return f"`{a.default}`"


def _help(a: argparse.Action) -> str:
    text = (a.help or "").replace("%%", "%")
    if a.choices and not isinstance(a, argparse._SubParsersAction):
        text = f"{text} (one of: {', '.join(f'`{c}`' for c in a.choices)})".strip()
    return _cell(text)


def parser_markdown(full: str, parser: argparse.ArgumentParser, level: int) -> str:
    usage = " ".join(parser.format_usage().removeprefix("usage: ").split())
    lines = [f"{'#' * level} `{full}`", ""]
    if parser.description:
        lines += [_cell(parser.description), ""]
    lines += ["```text", textwrap.fill(usage, 100, subsequent_indent="    ", break_on_hyphens=False), "```", ""]
    rows = [a for a in parser._actions if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]
    if rows:
        lines += ["| option | default | meaning |", "|---|---|---|"]
        for a in rows:
            names = ", ".join(f"`{s}`" for s in a.option_strings) or f"`{a.metavar or a.dest}`"
            if a.option_strings and a.nargs != 0:
                names += f" `{a.metavar or a.dest.upper()}`"
            lines.append(f"| {names} | {_default(a)} | {_help(a)} |")
        lines.append("")
    subs = list(_subparsers(parser))
    if subs:
        lines += ["| command | what |", "|---|---|"]
        lines += [f"| `{full} {name}` | {_cell(text)} |" for name, _, text in subs]
        lines.append("")
    return "\n".join(lines)


def cli_page() -> str:
    out = [
        "# Command-line reference",
        "",
        "Generated at every docs build from the programs' own argparse parsers "
        "(`docs/_hooks/docgen.py`); `--help` prints the same.",
        "",
    ]
    for title, module, attr in CLIS:
        parser = get_parser(module, attr)
        for depth, (full, p, _) in enumerate(walk_parsers(title, parser)):
            out.append(parser_markdown(full, p, 2 if depth == 0 else 3))
    return "\n".join(out)


# --------------------------------------------------------------------------------- nodes


@dataclass
class Param:
    name: str
    default: Any
    description: str
    type: str  # bool, int, float, str, or float[] etc.
    runtime: bool  # changeable with `ros2 param set`


@dataclass
class Endpoint:
    kind: str  # publisher, subscription, service, client
    name: str  # relative names as declared; f-string parts as <expr>
    type: str  # pkg/msg/Type
    qos: str  # the QoS argument's source text


@dataclass
class NodeDoc:
    name: str  # the executable
    node_name: str  # the ROS node name (params files key on it)
    module: str
    where: str  # how it is run
    params: list[Param]
    endpoints: list[Endpoint]
    summary: str
    notes: str = ""


#: (executable, module, parameter-table attribute, how it runs, notes).
NODES: list[tuple[str, str, str, str, str]] = [
    ("belief_node", "drone_energy.nodes.belief_node", "PARAMETERS", "one per drone, in the drone's namespace", ""),
    ("sim_node", "sim.sim_node", "PARAMETERS", "one per simulated swarm; drone i in `<namespace_prefix><i>`", ""),
    ("recorder_node", "drone_energy.nodes.recorder_node", "PARAMETERS", "one per recording",
     "Besides the subscriptions below, it subscribes at run time to every topic matching `topics` "
     "(and, with `expect_drones`, to the runtime topics of drones 0..N-1)."),
    ("mavlink_bridge", "drone_energy.nodes.mavlink_bridge", "PARAMETERS", "one per drone, in the drone's namespace", ""),
    ("charger_node", "drone_energy.nodes.charger_node", "PARAMETERS", "one per group of shared pads, in its own namespace",
     "Besides the endpoints below it offers one std_srvs/SetBool service `pads/pad_<k>/set_in_service` per pad "
     "k = 0..pads-1 (with the default pads = 2: `pads/pad_0/set_in_service` and `pads/pad_1/set_in_service`); "
     "the protocol is in the [pads guide](../guide/pads.md)."),
]


def _kind(default: Any) -> str:
    if isinstance(default, list):
        return f"{type(default[0]).__name__ if default else 'str'}[]"
    return type(default).__name__


def param_rows(table: Any) -> list[Param]:
    """Rows of a node's parameter table: the recipe's typed `Param` entries (name, default,
    description, kind, dynamic), or the older shapes, (name, default, text) tuples or a dict
    name -> (default, text)."""
    rows: list[Param] = []
    items: Iterable[Any] = table.items() if isinstance(table, dict) else table
    for item in items:
        if isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], tuple):  # dict item
            name, (default, text) = item
            rows.append(Param(name, default, text, _kind(default), False))
        elif isinstance(item, tuple):
            name, default, text = item[:3]
            rows.append(Param(name, default, text, _kind(default), False))
        else:
            rows.append(Param(item.name, item.default, item.description, getattr(item, "kind", _kind(item.default)),
                              bool(getattr(item, "dynamic", False))))
    return rows


def readonly_rows(module: str) -> list[Param]:
    """The read-only views a node declares with `show_readonly(self, "model", ..., text)`: one row per
    model parameter, with the embedded default (the node shows the values of its `config`)."""
    from drone_energy.model import ModelParams

    rows = []
    for node in ast.walk(ast.parse(inspect.getsource(importlib.import_module(module)))):
        if (isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) == "show_readonly"
                and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)):
            prefix = node.args[1].value
            text = node.args[3].value if len(node.args) > 3 and isinstance(node.args[3], ast.Constant) else ""
            if prefix != "model":
                raise RuntimeError(f"{module}: show_readonly({prefix!r}) is not known to docgen.readonly_rows")
            for key, value in ModelParams().to_dict().items():
                rows.append(Param(f"model.{key}", value, text or "model parameter (read-only)", _kind(value), False))
    return rows


def _imported_types(tree: ast.Module) -> dict[str, str]:
    """Local name -> pkg/msg/Type for `from pkg.msg import Type` lines."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.count(".") == 1:
            pkg, kind = node.module.split(".")
            if kind in ("msg", "srv", "action"):
                for alias in node.names:
                    out[alias.asname or alias.name] = f"{pkg}/{kind}/{alias.name}"
    return out


def _name_text(arg: ast.expr) -> str | None:
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value
    if isinstance(arg, ast.JoinedStr):
        parts = []
        for v in arg.values:
            if isinstance(v, ast.Constant):
                parts.append(str(v.value))
            else:
                parts.append(f"<{ast.unparse(v.value)}>")
        return "".join(parts)
    return None  # computed at run time


def _qos_text(mod: Any, arg: ast.expr) -> str:
    """A QoS argument in words: a depth, or a module-level QoSProfile; else its source text."""
    if isinstance(arg, ast.Constant) and isinstance(arg.value, int):
        return f"reliable, volatile, depth {arg.value}"
    value = getattr(mod, arg.id, None) if isinstance(arg, ast.Name) else None
    if value is not None and hasattr(value, "reliability") and hasattr(value, "durability"):
        return (f"{value.reliability.name.lower().replace('_', ' ')}, {value.durability.name.lower().replace('_', ' ')}, "
                f"depth {value.depth} (`{arg.id}`)")
    return f"`{ast.unparse(arg)}` (set at run time)"


CALLS = {"create_publisher": "publisher", "create_subscription": "subscription", "create_service": "service",
         "create_client": "client"}


def endpoints(module: str) -> list[Endpoint]:
    """The node module's create_* calls whose name is a literal (or an f-string), in source order."""
    mod = importlib.import_module(module)
    source = inspect.getsource(mod)
    tree = ast.parse(source)
    types = _imported_types(tree)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in CALLS:
            if len(node.args) < 2:
                continue
            name = _name_text(node.args[1])
            if name is None:
                continue
            kind = CALLS[node.func.attr]
            type_src = ast.unparse(node.args[0])
            at = 3 if kind in ("subscription", "service") else 2  # (type, name, callback, qos) or (type, name, qos)
            qos_arg = node.args[at] if len(node.args) > at else next(
                (k.value for k in node.keywords if k.arg == "qos_profile"), None)
            qos = _qos_text(mod, qos_arg) if qos_arg is not None else "rclpy default (reliable, volatile, depth 10)"
            out.append((node.lineno, Endpoint(kind, name, types.get(type_src, type_src), qos)))
    return [e for _, e in sorted(out, key=lambda pair: pair[0])]


def ros_node_name(module: str) -> str:
    """The name a node module gives rclpy: the first string of a `super().__init__("name", ...)` call."""
    tree = ast.parse(inspect.getsource(importlib.import_module(module)))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "__init__"
                and isinstance(node.func.value, ast.Call) and getattr(node.func.value.func, "id", "") == "super"
                and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            return node.args[0].value
    raise RuntimeError(f"{module}: no super().__init__(\"name\") call found for the node name")


def node_docs() -> list[NodeDoc]:
    docs = []
    for exe, module, attr, where, notes in NODES:
        mod = importlib.import_module(module)
        summary = (mod.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ").removeprefix(f"{exe}: ")
        params = param_rows(getattr(mod, attr)) + readonly_rows(module)
        docs.append(NodeDoc(exe, ros_node_name(module), module, where, params, endpoints(module), summary, notes))
    return docs


def _value(v: Any) -> str:
    if isinstance(v, list) and len(v) > 6:
        return f"`[{v[0]}, {v[1]}, ..., {v[-1]}]` ({len(v)} values)"
    if v == "":
        return '`""`'
    return f"`{v}`"


def node_markdown(doc: NodeDoc) -> str:
    lines = [f"## {doc.name}", "", _cell(doc.summary[:1].upper() + doc.summary[1:]), "",
             f"ROS node name `{doc.node_name}` (the key in a params file, the name `ros2 param` takes); "
             f"module `{doc.module}`; {doc.where}. Run it as `ros2 run drone_energy {doc.name} --ros-args ...` "
             f"in a ROS 2 workspace, or `.venv/lib/drone_energy/{doc.name}` from the pip install.", ""]
    lines += ["### Topics and services", "", "| kind | name | type | QoS (source) |", "|---|---|---|---|"]
    for e in doc.endpoints:
        lines.append(f"| {e.kind} | `{e.name}` | `{e.type}` | {_cell(e.qos)} |")
    if not doc.endpoints:
        lines.append("| | none with a fixed name | | |")
    lines.append("")
    if doc.notes:
        lines += [doc.notes, ""]
    lines += ["### Parameters", "",
              "**run time**: changeable with `ros2 param set` (checked like a start-up value); every other "
              "parameter is read-only. `model.*` show the model in force (from `config`).", "",
              "| parameter | type | default | run time | meaning |", "|---|---|---|---|---|"]
    for p in doc.params:
        lines.append(f"| `{p.name}` | {p.type} | {_value(p.default)} | {'yes' if p.runtime else ''} | "
                     f"{_cell(p.description)} |")
    lines.append("")
    return "\n".join(lines)


def nodes_page() -> str:
    out = [
        "# Nodes: topics, services, parameters",
        "",
        "Generated at every docs build from each node's own parameter table and its "
        "`create_publisher` / `create_subscription` / `create_service` calls (`docs/_hooks/docgen.py`). "
        "Names are relative to the node's namespace unless they start with `/`; `<ns>` is a drone's "
        "namespace. The QoS column is the argument as written in the code; the "
        "[ROS 2 runtime guide](../guide/runtime.md) explains the profiles. Every node also has rclpy's own "
        "`use_sim_time` parameter.",
        "",
    ]
    out += [node_markdown(d) for d in node_docs()]
    return "\n".join(out)


# ------------------------------------------------------------------------------ snippets


def policy_kinds_table() -> str:
    """The policy specs every `--policy` / `policy` takes, from the registry `policies.POLICY_KINDS`."""
    from drone_energy.policies import POLICY_KINDS

    rows = ["| spec | policy |", "|---|---|",
            "| `dp` | the exact (s_t, S_t) table of the model, solved at start-up (about 0.5 s) |",
            "| `FILE.json` | a table written by `drone-energy solve --out FILE.json` |"]
    rows += [f"| `{kind.form}` | {_cell(kind.detail.strip('()'))} |" for kind in POLICY_KINDS.values()]
    return "\n".join(rows) + "\n"


#: `<!-- generated: NAME -->` lines in hand-written pages -> function giving the Markdown.
SNIPPETS = {"policy-kinds": policy_kinds_table}


# ----------------------------------------------------------------------------------- API

REPO = Path(__file__).resolve().parents[2]
#: Packages whose modules get an API section, and the sub-packages left out (ROS shells and
#: the CLI, documented by the node and CLI references instead).
API_PACKAGES = ["drone_energy", "msg_adapters"]
API_SKIP = ("drone_energy.nodes", "drone_energy.commands", "drone_energy.cli")


def api_modules() -> list[str]:
    """Every module of the API packages, found on disk (so a moved or new module is picked up)."""
    out = []
    for package in API_PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            rel = path.relative_to(REPO).with_suffix("")
            parts = list(rel.parts[:-1]) if rel.name == "__init__" else list(rel.parts)
            name = ".".join(parts)
            if not name.startswith(API_SKIP) and "__pycache__" not in name:
                out.append(name)
    return out


#: API pages: the core's top-level modules, then one page per sub-package, then msg_adapters.
API_GROUPS = {
    "core": ("The core: model, belief, solver, policies, evaluation, safety, fitting, bags (no ROS, torch "
             "or pymavlink)", "drone_energy"),
    "pads": ("Shared charging pads: spec, simulator, policies, the pad client", "drone_energy.pads"),
    "swarm": ("The swarm runner: options, children, monitor, hosts, verification, report", "drone_energy.swarm"),
    "autopilot": ("The MAVLink bridge's logic: recharge cycle, screening, failsafe, sites", "drone_energy.autopilot"),
    "learn": ("DDPG: networks, replay buffer, training", "drone_energy.learn"),
    "logs": ("Missions from flight logs", "drone_energy.logs"),
    "experiments": ("The paper's tables and figures, and the frontier, pads and scaling experiments",
                    "drone_energy.experiments"),
    "msg_adapters": ("ROS message and MAVLink conversions, log readers", "msg_adapters"),
}


def api_group(module: str) -> str:
    """The API page of a module: its sub-package's, or core for drone_energy's top-level modules."""
    for group, (_, package) in API_GROUPS.items():
        if package != "drone_energy" and (module == package or module.startswith(package + ".")):
            return group
    return "core"


def api_index() -> str:
    out = [
        "# Python API",
        "",
        "Generated from the docstrings (mkdocstrings) of every module in `drone_energy/` and "
        "`msg_adapters/`, except the ROS nodes and the CLI (see [Nodes](../nodes.md) and "
        "[Command line](../cli.md)), one page per part:",
        "",
        "| page | what | modules |",
        "|---|---|---|",
    ]
    modules = api_modules()
    for group, (what, _) in API_GROUPS.items():
        mine = [m for m in modules if api_group(m) == group]
        out.append(f"| [{group}]({group}.md) | {what} | {', '.join(f'`{m}`' for m in mine)} |")
    return "\n".join(out) + "\n"


def api_page(group: str) -> str:
    what, _ = API_GROUPS[group]
    out = [f"# Python API: {group}", "", f"{what}. [All parts](index.md).", ""]
    for name in api_modules():
        if api_group(name) == group:
            out += [f"::: {name}", "    options:", "      show_submodules: false", ""]
    return "\n".join(out)


#: Generated page path (relative to docs/) -> function returning its Markdown.
PAGES = {"reference/cli.md": cli_page, "reference/nodes.md": nodes_page, "reference/api/index.md": api_index,
         **{f"reference/api/{g}.md": (lambda g=g: api_page(g)) for g in API_GROUPS}}
