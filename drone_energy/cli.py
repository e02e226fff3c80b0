"""The `drone-energy` command line.

Each subcommand lives in its own module with `add_parser(subparsers)`; the
module registers a `func(args) -> int` on its parser. Errors the user can fix
(DroneEnergyError) print one line and exit 2, with no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from drone_energy.errors import DroneEnergyError

#: Modules that contribute subcommands, in the order `--help` lists them.
COMMAND_MODULES = [
    "drone_energy.commands.solve",
    "drone_energy.commands.evaluate",
    "drone_energy.commands.experiment",
    "drone_energy.commands.train",
    "drone_energy.commands.figures",
    "drone_energy.commands.swarm",
    "drone_energy.commands.replay",
    "drone_energy.commands.fit",
    "drone_energy.commands.calibrate",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drone-energy",
        description="Energy management for drone swarms: solve, evaluate, train and run (s_t, S_t) policies.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DroneEnergyError as exc:
        print(f"drone-energy: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("drone-energy: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`drone-energy solve | head`): stop quietly, as Unix tools do. stdout is pointed
        # at /dev/null so that the interpreter's final flush of the broken pipe does not print a traceback.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
