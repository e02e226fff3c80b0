"""What a swarm run is asked to do (`SwarmOptions`, `Fault`), checked up front, and its shape (groups,
participants, discovery). No ROS."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from drone_energy.errors import ConfigError

PREFIX = "/drone_"
#: Stamp (s) of step 0 in lockstep: fixed, so a restarted node knows which step a reading is for.
START_STAMP = 1000.0
#: Fast DDS localhost discovery finds about 32 participants; above this many, use a discovery server.
SERVER_ABOVE = 30
#: The runner's go for step 0 (the monitor publishes it, the sim waits for it: sim_node's start_topic).
START_TOPIC = "/swarm_start"
RECORDED = ("battery_state", "recharge_cmd", "belief", "true_level")
#: Free mode: the belief nodes' watchdog (a step with no reading by 1.5 periods after its stamp is taken
#: predict-only) and stamp lead check (3 periods), belief_node's defaults, passed explicitly.
FREE_MISS_AFTER = 1.5
FREE_MAX_LEAD_STEPS = 3.0


@dataclass
class Fault:
    """Fault injection: SIGKILL drone `drone`'s process once it has decided step `step`."""

    drone: int
    step: int
    restart: bool = False  # start it again from its last published belief
    target: str = "drone"  # or "recorder" / "charger" (SIGKILL that process at that step)


@dataclass
class LinkFault:
    """A radio fault: drone host `host`'s link is down for `seconds` from the moment the first drone decides
    step `step` (swarm/multihost.py); `loss` > 0 instead drops that share of its packets for the time."""

    host: int
    step: int
    seconds: float
    loss: float = 0.0  # 0: the link is down; in (0, 1): random packet loss on the host's link


@dataclass
class SwarmOptions:
    drones: int = 10
    policy: str = "dp"
    seed: int = 0
    steps: int = 0  # 0: the model horizon
    mode: str = "lockstep"  # or "free"
    rate: float = 10.0  # free mode: steps per second
    group: int = 1  # drones per belief process
    discovery: str = "auto"  # auto, localhost or server
    record_dir: str | None = None  # bag directory (None: no recorder)
    config: str | None = None
    timeout: float = 900.0  # seconds for start-up plus mission
    step_timeout: float = 60.0  # lockstep: seconds before the sim gives up on a drone for a step
    silent_timeout: float = 0.0  # lockstep: the same for drones silent in the step before too (0: step_timeout)
    silence_steps: int = 5
    run_dir: str | None = None  # logs, table, results (default: a temporary directory)
    baseline: str | None = None  # a policy evaluated offline on the same draws, for comparison
    other_baselines: list[str] = field(default_factory=list)  # more such policies, in further columns
    faults: list[Fault] = field(default_factory=list)
    hosts: int = 1  # simulated hosts (network namespaces, swarm/hosts.py): ground + hosts-1 drone hosts; 1: none
    link_faults: list[LinkFault] = field(default_factory=list)
    progress: Callable[[str], None] | None = None
    # shared charging pads (docs/guide/pads.md): C pads and a charger_node; 0: no pads (instant charging)
    pads: int = 0
    charge_rate: float | None = None  # r, % per step (None: the config's pads.charge_rate)
    wait_mode: str | None = None  # air or ground (None: the config's)
    allocator: str = "fifo"  # fifo or priority
    pad_timeout: float = 30.0  # a queued drone's wait for the charger's answer before its fallback (land)


def groups(n: int, size: int) -> list[tuple[int, int]]:
    """(first drone, count) of each belief process."""
    return [(first, min(size, n - first)) for first in range(0, n, size)]


def participants(opts: SwarmOptions) -> int:
    """DDS participants of a run: belief processes, sim, recorder, monitor, charger."""
    return len(groups(opts.drones, opts.group)) + 2 + (1 if opts.record_dir else 0) + (1 if opts.pads else 0)


def use_server(opts: SwarmOptions) -> bool:
    if opts.discovery not in ("auto", "localhost", "server"):
        raise ConfigError(f"discovery must be auto, localhost or server (got {opts.discovery!r})")
    if opts.hosts > 1 and opts.discovery == "localhost":
        raise ConfigError("--hosts needs the discovery server (a process on another host is not on localhost)")
    return opts.discovery == "server" or opts.hosts > 1 or (opts.discovery == "auto" and participants(opts) > SERVER_ABOVE)


def validate(opts: SwarmOptions) -> None:
    """Every option problem as a one-line ConfigError, before anything starts."""
    if opts.drones < 1:
        raise ConfigError(f"--drones must be >= 1 (got {opts.drones})")
    if opts.group < 1:
        raise ConfigError(f"--group must be >= 1 (got {opts.group})")
    if opts.mode not in ("lockstep", "free"):
        raise ConfigError(f"--mode must be lockstep or free (got {opts.mode!r})")
    if opts.mode == "free" and not opts.rate > 0:
        raise ConfigError(f"--rate must be > 0 (got {opts.rate})")
    if opts.record_dir and Path(opts.record_dir).exists() and (
            not Path(opts.record_dir).is_dir() or any(Path(opts.record_dir).iterdir())):
        raise ConfigError(f"--record-dir {opts.record_dir}: exists and is not an empty directory (bags are never overwritten)")
    for f in opts.faults:
        if f.target == "charger" and not opts.pads:
            raise ConfigError("--kill-charger-at needs --pads")
        if f.target == "drone" and not 0 <= f.drone < opts.drones:
            raise ConfigError(f"fault: drone {f.drone} out of range 0..{opts.drones - 1}")
        if f.restart and (opts.group != 1 or opts.mode != "lockstep"):
            raise ConfigError("a restart needs one process per drone (--group 1) and lockstep mode")
        if f.restart and opts.pads:
            raise ConfigError("--pads: a restarted drone cannot resume its pad client's state (no --restart-drone)")
    if not opts.pads and (opts.charge_rate is not None or opts.wait_mode is not None):
        raise ConfigError("--charge-rate and --wait-mode need --pads C (shared pads)")
    if opts.pads:
        if isinstance(opts.pads, bool) or opts.pads < 1:
            raise ConfigError(f"--pads must be >= 1 (got {opts.pads})")
        if opts.mode != "lockstep":
            raise ConfigError("--pads runs in lockstep mode only (the grants are made in step rounds)")
        if opts.allocator not in ("fifo", "priority"):
            raise ConfigError(f"--allocator must be fifo or priority (got {opts.allocator!r})")
        if opts.baseline:
            raise ConfigError("--pads: --baseline is not supported (the offline reference is the pads simulator)")
    if opts.hosts < 1:
        raise ConfigError(f"--hosts must be >= 1 (got {opts.hosts})")
    if opts.hosts > 1 and len(groups(opts.drones, opts.group)) < opts.hosts - 1:
        raise ConfigError(f"--hosts {opts.hosts}: {opts.hosts - 1} drone hosts but only "
                          f"{len(groups(opts.drones, opts.group))} belief process(es) to put on them")
    for lf in opts.link_faults:
        if not 1 <= lf.host < opts.hosts:
            raise ConfigError(f"link fault: host {lf.host} is not a drone host (1..{opts.hosts - 1}; 0 is the ground)")
        if lf.step < 0 or not lf.seconds > 0 or not 0 <= lf.loss < 1:
            raise ConfigError(f"link fault {lf}: needs step >= 0, seconds > 0 and loss in [0, 1)")
        if opts.pads:
            raise ConfigError("--pads with link faults: the pads check does not replay the steps a drone missed")
