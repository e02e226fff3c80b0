"""A swarm run's result as types (`SwarmSummary` and its parts), its JSON layout and the printed table."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from drone_energy.swarm.children import Restart, Usage
from drone_energy.swarm.multihost import HostsReport


@dataclass
class DroneResult:
    """One drone: its ROS mission against the offline evaluator and the replay."""

    drone: int
    cost: float  # discounted, as the sim_node charged it
    offline_cost: float  # evaluate.simulate on the same draws
    decisions_match: bool  # every decision equals the offline one
    replay_match: bool  # the recorded readings through a fresh DroneController give the same decisions
    cost_match: bool
    recharges: int
    stragglers: int  # steps the sim waited for this drone in vain (lockstep) or got its decision late (free)
    decisions_received: int
    failures: int
    missed_steps: list[int] = field(default_factory=list)  # steps the drone took predict-only (as it reported)
    #: the predict-only steps the fault schedule requires or allows (swarm/expected.py), the offline mission's
    expected_missed: list[int] = field(default_factory=list)
    unexpected: list[str] = field(default_factory=list)  # what does not fit the schedule (stragglers, missed steps)
    baseline_cost: float | None = None
    first_missing_step: int | None = None
    first_mismatch_step: int | None = None
    other_baseline_costs: list[float] | None = None  # the other baselines' costs, in their order

    @property
    def ok(self) -> bool:
        return (self.decisions_match and self.replay_match and self.cost_match
                and self.missed_steps == self.expected_missed and not self.unexpected)


@dataclass
class BaselineResult:
    policy: str
    total_cost: float
    mean_cost: float


@dataclass
class PadCheck:
    """Shared pads (`--pads`): the mission's pad use against the offline pads simulator's."""

    pads: int
    charge_rate: float
    wait_mode: str
    allocator: str
    grants: int  # charges started (bought) over the mission
    offline_grants: int
    utilization: float  # busy pad-steps / (C T)
    offline_utilization: float
    wait_steps: int  # queue steps, all drones
    offline_wait_steps: int
    mean_wait: float  # queue steps per charge
    offline_mean_wait: float
    max_wait: int
    offline_max_wait: int
    drones_waited: int  # drones that queued at least once
    ground_steps: int = 0  # queue steps on the ground: with wait_mode air, the charger-unreachable fallback's
    offline_ground_steps: int = 0


@dataclass
class Verification:
    """The offline check of a finished mission (`swarm.verify.verify`)."""

    decisions_match: bool
    mismatched_drones: list[int]
    total_cost: float
    offline_total_cost: float
    mean_cost: float
    offline_mean_cost: float
    stragglers: int
    per_drone: list[DroneResult]
    baseline: BaselineResult | None
    mission_record: str  # the mission.json written for `drone-energy figures`
    other_baselines: list[BaselineResult] = field(default_factory=list)
    pads: PadCheck | None = None


#: Keys of the JSON summary that are left out while they have no value (as the runner never reached them).
_OPTIONAL = {"discovery_server", "graph_seconds", "sim_ready_seconds", "mission_seconds", "bag_wait_seconds",
             "bag_recovered", "bag_messages", "interrupted", "hosts", "timing"}


@dataclass
class SwarmSummary:
    """Everything `drone-energy swarm` reports; `to_dict()` is its JSON (`--json`, run_dir/summary.json)."""

    drones: int
    seed: int
    steps: int
    policy: str
    mode: str
    group: int
    belief_processes: int
    participants: int
    discovery: str  # "server" or "localhost"
    domain_id: int
    run_dir: str
    bag: str | None
    model_hash: str
    discovery_server: str | None = None  # host:port
    graph_seconds: float | None = None  # start of the nodes to a complete ROS graph
    sim_ready_seconds: float | None = None  # sim start to its first reading
    mission_seconds: float | None = None
    restarts: list[Restart] = field(default_factory=list)
    bag_wait_seconds: float | None = None
    fault_killed: list[str] = field(default_factory=list)
    teardown_seconds: float = 0.0
    teardown_sigkilled: list[str] = field(default_factory=list)
    shm_files_removed: int = 0
    processes: Usage | None = None  # after the teardown
    hosts: HostsReport | None = None  # a multi-host run (--hosts)
    #: the belief nodes' timing: step_period (s), miss_after (watchdog, 0: off), max_lead_steps (lead check, 0: off)
    timing: dict[str, float] | None = None
    bag_recovered: list[str] | None = None
    bag_messages: dict[str, int] | None = None
    interrupted: str | None = None
    check: Verification | None = None  # None: the mission did not finish far enough to be checked
    wall_seconds: float = 0.0
    errors: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors

    def to_dict(self) -> dict[str, Any]:
        """The JSON layout: these fields with the check's flattened in (decisions_match, total_cost, ...)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "check" or (f.name in _OPTIONAL and value is None):
                continue
            if f.name == "wall_seconds" and self.check is not None:
                out.update(_check_dict(self.check))
            if f.name == "restarts":
                value = [asdict(r) for r in value]
            elif f.name == "processes":
                value = asdict(value) if value is not None else {}
            elif f.name == "hosts" and value is not None:
                value = asdict(value)
            out[f.name] = value
        if self.check is None:
            out.update({"decisions_match": False, "total_cost": None, "offline_total_cost": None})
        out["ok"] = self.ok
        return out


def _check_dict(v: Verification) -> dict[str, Any]:
    d = asdict(v)
    d["per_drone"] = [{k: x for k, x in asdict(r).items()
                       if (x is not None or k not in ("baseline_cost", "first_missing_step", "first_mismatch_step",
                                                      "other_baseline_costs"))
                       and (x or k not in ("missed_steps", "expected_missed", "unexpected"))}
                      for r in v.per_drone]
    if v.baseline is None:
        del d["baseline"]
    if not v.other_baselines:
        del d["other_baselines"]
    if v.pads is None:
        del d["pads"]
    return d


def format_table(s: SwarmSummary) -> str:
    """The per-drone and total table printed by `drone-energy swarm`."""
    lines = []
    check = s.check
    base = check.baseline if check else None
    others = check.other_baselines if check else []
    head = f"{'drone':>5} {'cost (ROS)':>12} {'offline':>12} {'match':>6} {'recharges':>9} {'stragglers':>10}"
    for b in ([base] if base else []) + others:
        head += f" {b.policy + ' (offline)':>20}"
    lines.append(head)
    for r in check.per_drone if check else []:
        line = (f"{r.drone:>5} {r.cost:>12.4f} {r.offline_cost:>12.4f} {'yes' if r.ok else 'NO':>6} {r.recharges:>9} "
                f"{r.stragglers:>10}")
        if base:
            line += f" {r.baseline_cost:>20.4f}"
        line += "".join(f" {c:>20.4f}" for c in r.other_baseline_costs or [])
        lines.append(line)
    if check is not None:
        total = (f"{'total':>5} {check.total_cost:>12.4f} {check.offline_total_cost:>12.4f} "
                 f"{'yes' if check.decisions_match else 'NO':>6}")
        if base:
            total += " " * 28 + f"{base.total_cost:>20.4f}" + "".join(f" {b.total_cost:>20.4f}" for b in others)
        lines.append(total)
        lines.append(f"{'mean':>5} {check.mean_cost:>12.4f} {check.offline_mean_cost:>12.4f}"
                     + (" " * 35 + f"{base.mean_cost:>20.4f}" + "".join(f" {b.mean_cost:>20.4f}" for b in others)
                        if base else ""))
    pc = check.pads if check else None
    if pc is not None:
        lines.append(f"pads: {pc.pads} at r = {pc.charge_rate:g} %/step, {pc.allocator}, waiting {pc.wait_mode}: "
                     f"{pc.grants} charges (offline {pc.offline_grants}), utilization {pc.utilization:.3f} "
                     f"(offline {pc.offline_utilization:.3f}), queue steps {pc.wait_steps} (offline "
                     f"{pc.offline_wait_steps}), mean wait {pc.mean_wait:.2f} (offline {pc.offline_mean_wait:.2f}) "
                     f"steps per charge, max {pc.max_wait} (offline {pc.offline_max_wait}), "
                     f"{pc.drones_waited} of {s.drones} drones queued")
        if pc.ground_steps != pc.offline_ground_steps:
            lines.append(f"pads: {pc.ground_steps} queue steps on the ground (offline {pc.offline_ground_steps}): "
                         "the charger did not answer and drones landed (the fallback)")
    if check is not None:
        missed = sum(len(r.missed_steps) for r in check.per_drone)
        expected = sum(len(r.expected_missed) for r in check.per_drone)
        failing = [r.drone for r in check.per_drone if not r.ok]
        lines.append(f"offline check (evaluate.simulate on the same draws, the faults as the runner injected them): "
                     f"{len(check.per_drone) - len(failing)} of {len(check.per_drone)} drones match; predict-only "
                     f"steps {missed} (expected {expected}), stragglers {check.stragglers}")
    if s.timing is not None:
        lines.append("onboard timing: " + (
            f"watchdog after {s.timing['miss_after']:g} periods, lead check {s.timing['max_lead_steps']:g} periods "
            f"(period {s.timing['step_period']:g} s)" if s.timing["miss_after"] > 0 else
            "stamps number the steps (lockstep): watchdog and lead check off"))
    t = [f"wall {s.wall_seconds:.1f} s"]
    for value, label in ((s.graph_seconds, "graph"), (s.sim_ready_seconds, "sim ready"),
                         (s.mission_seconds, "mission"), (s.teardown_seconds, "teardown")):
        if value is not None:
            t.append(f"{label} {value:.1f} s")
    lines.append(f"{s.drones} drones, {s.belief_processes} belief process(es), {s.discovery} discovery, "
                 f"domain {s.domain_id}: " + ", ".join(t))
    if s.hosts is not None:
        h = s.hosts
        lines.append(f"{h.hosts} hosts on {h.subnet} (ground {h.ground_address}, {h.transports})"
                     + "".join(f"; host {e.host}'s link {f'lost {e.loss:.0%}' if e.loss else 'down'} for "
                               f"{(e.up_at or e.down_at) - e.down_at:.1f} s from step {e.step}" for e in h.link_events))
        if check is not None:
            missed = {r.drone: r.missed_steps for r in check.per_drone if r.missed_steps}
            if missed:
                lines.append("steps taken predict-only (no reading): "
                             + ", ".join(f"drone {i}: {_ranges(m)}" for i, m in list(missed.items())[:12])
                             + (" ..." if len(missed) > 12 else ""))
    p = s.processes
    if p:
        lines.append(f"CPU {p.total_cpu_seconds:.1f} s in children (belief {p.belief_cpu_seconds:.1f} s), "
                     f"peak RSS {p.total_peak_rss_mib:.0f} MiB, PSS {p.total_peak_pss_mib:.0f} MiB")
    if s.bag:
        lines.append(f"bag: {s.bag}")
    for e in s.errors:
        lines.append(f"FAILED: {e}")
    return "\n".join(lines)


def _ranges(steps: list[int]) -> str:
    """[3, 4, 5, 9] -> '3-5, 9'."""
    out: list[str] = []
    for t in steps:
        if out and out[-1].split("-")[-1] == str(t - 1):
            out[-1] = f"{out[-1].split('-')[0]}-{t}"
        else:
            out.append(str(t))
    return ", ".join(out)
