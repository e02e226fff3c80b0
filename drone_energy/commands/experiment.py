"""`drone-energy experiment NAME`: regenerate a results/ table and its figure."""

from __future__ import annotations

import argparse
import importlib

from drone_energy.experiments import EXPERIMENT_MODULES


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="reproduce a table or figure of the paper into results/")
    inner = p.add_subparsers(dest="experiment", required=True, metavar="NAME")
    for name in EXPERIMENT_MODULES:
        importlib.import_module(name).add_parser(inner)
