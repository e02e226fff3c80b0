"""The nodes' params files (config/<node>.yaml), generated from their parameter tables.

    python -m drone_energy.nodes.params_files            # rewrite config/*.yaml of every node
    python -m drone_energy.nodes.params_files --check    # exit 1 if a shipped file differs from its table

Each file holds every parameter of the node's `PARAMETERS` table (drone_energy.nodes.recipe) with its
default and its description as a comment, under `/**:` (every node of that name, in any namespace).
The tables are the one source: a file typed by hand drifts from them (a default changed in the code, a
comment left behind), so the files are made here and test/test_params_files.py checks that the shipped
ones equal what this writes.
"""

from __future__ import annotations

import argparse
import math
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

from drone_energy.nodes import belief_node, charger_node, mavlink_bridge, recorder_node
from drone_energy.nodes.recipe import Param
from sim import sim_node

#: The repository's config/ (where the shipped files live; `--out` writes elsewhere).
CONFIG = Path(__file__).resolve().parents[2] / "config"
WIDTH = 116  # comment lines wrap here (the YAML keys are indented 4)


@dataclass(frozen=True)
class NodeFile:
    """One node's params file: its table, the docs section that explains it, how it is started."""

    table: tuple[Param, ...]
    docs: str
    run: str
    note: str = ""


NODES: dict[str, NodeFile] = {
    "belief_node": NodeFile(
        belief_node.PARAMETERS, 'docs/guide/runtime.md "belief_node parameters"',
        "ros2 run drone_energy belief_node --ros-args -r __ns:=/drone_0 --params-file config/belief_node.yaml",
        "On a drone set after_horizon: stationary (the default keeps missions equal to the offline evaluator)."),
    "sim_node": NodeFile(
        sim_node.PARAMETERS, 'docs/guide/runtime.md "sim_node parameters"',
        "ros2 run drone_energy sim_node --ros-args --params-file config/sim_node.yaml"),
    "mavlink_bridge": NodeFile(
        mavlink_bridge.PARAMETERS, 'docs/guide/mavlink.md "mavlink_bridge parameters"',
        "ros2 run drone_energy mavlink_bridge --ros-args -r __ns:=/drone_0 --params-file config/mavlink_bridge.yaml",
        "The defaults connect to ArduPilot SITL on tcp:127.0.0.1:5760."),
    "recorder_node": NodeFile(
        recorder_node.PARAMETERS, 'docs/guide/recording.md "recorder_node"',
        "ros2 run drone_energy recorder_node --ros-args --params-file config/recorder_node.yaml"),
    "charger_node": NodeFile(
        charger_node.PARAMETERS, 'docs/guide/pads.md "charger_node"',
        "ros2 run drone_energy charger_node --ros-args --params-file config/charger_node.yaml"),
}


def yaml_value(v: object) -> str:
    """`v` as a YAML literal that rclpy's params-file parser and PyYAML both read back as the same type."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"no finite YAML literal for {v!r}")
        text = repr(v)
        # PyYAML (YAML 1.1) reads 1e-05 as a string: a float literal needs a dot.
        return text if "." in text else text.replace("e", ".0e", 1)
    if isinstance(v, str):
        return "'" + v.replace("'", "''") + "'"  # quoted: 'true', '1' or '' stay strings
    if isinstance(v, list):
        return "[" + ", ".join(yaml_value(x) for x in v) + "]"
    raise TypeError(f"no YAML literal for {type(v).__name__} {v!r}")


def comment(text: str, indent: str) -> list[str]:
    return textwrap.wrap(text, WIDTH - len(indent) - 2, initial_indent=f"{indent}# ", subsequent_indent=f"{indent}# ",
                         break_on_hyphens=False, break_long_words=False)


def render(name: str) -> str:
    """The params file of node `name` (a key of NODES)."""
    f = NODES[name]
    head = [f"{name} parameters: every one, at its default. {f.docs} documents each.",
            f"Generated from {name}'s PARAMETERS by `python -m drone_energy.nodes.params_files`: do not edit by hand."]
    lines = [line for text in head for line in comment(text, "")]
    lines.append(f"# {f.run}")
    if f.note:
        lines += comment(f.note, "")
    lines += ["/**:", "  ros__parameters:"]
    for p in f.table:
        lines += comment(p.description + (" [changeable at run time]" if p.dynamic else ""), "    ")
        lines.append(f"    {p.name}: {yaml_value(p.default)}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m drone_energy.nodes.params_files", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=CONFIG, help="directory to write <node>.yaml into (default: %(default)s)")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file in --out differs")
    args = ap.parse_args(argv)
    stale = []
    for name in NODES:
        path = args.out / f"{name}.yaml"
        text = render(name)
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
        else:
            args.out.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(path)
    if stale:
        print("stale (regenerate: python -m drone_energy.nodes.params_files): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
