"""Reproductions of the paper's tables and figures; each module adds one `experiment NAME`."""

#: Modules with `add_parser(subparsers)`, one per experiment.
EXPERIMENT_MODULES = [
    "drone_energy.experiments.paper_comparison",
    "drone_energy.experiments.table2",
    "drone_energy.experiments.scaling",
    "drone_energy.experiments.pads",
    "drone_energy.experiments.safety_frontier",
    "drone_energy.experiments.way_home",
]
