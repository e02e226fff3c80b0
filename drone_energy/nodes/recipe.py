"""The package's one node recipe: a typed parameter table, validation, run, shut down.

Every node of the package (belief_node, belief_group, sim_node, recorder_node,
mavlink_bridge) is built the same way:

    from drone_energy.nodes.recipe import Param, declare_parameters, positive, run_node

    PARAMETERS = (                                   # one typed table: the type is the default's
        Param("rate", 10.0, "steps per second", positive),            # float: an int is accepted too
        Param("mode", "free", "free or lockstep", one_of("free", "lockstep")),
        Param("silence_steps", 5, "...", at_least(1), dynamic=True),  # changeable at run time
    )

    class MyNode(Node):
        def __init__(self, **kwargs) -> None:
            super().__init__("my_node", **kwargs)
            p = declare_parameters(self, PARAMETERS, on_change=self.on_change)  # {name: checked value}
            show_readonly(self, "model", params.to_dict())  # optional: values visible via `ros2 param get`

        def on_change(self, changed: dict[str, object]) -> None:
            ...  # only `dynamic=True` names, already type-checked and checked; raise ValueError to refuse

    def main(argv: list[str] | None = None) -> int:
        return run_node(MyNode, "my_node", argv, PARAMETERS, __doc__)

What the recipe guarantees:
* `declare_parameters` declares every entry with its description; a start-up
  value of the wrong type (`rate:=abc`), or one its check refuses
  (`rate:=-1.0`), raises ParameterError, which `run_node` prints as ONE line
  `my_node: error: parameter rate: must be > 0 (got -1.0)` and exits 2. An
  integer is accepted for a float (`rate:=5`), also at run time.
* Entries with `dynamic=True` can be changed with `ros2 param set`: the new
  value is type-checked and checked, then handed to `on_change`; an error (its
  message is the refusal reason) leaves the value unchanged. Every other entry
  is read-only (`ros2 param set` is refused), so no parameter is ever accepted
  and then ignored.
* `run_node(make, prog, argv, table, doc)`: `--help`/`-h` (before `--ros-args`)
  prints the usage (doc's first paragraph and the table) and exits 0 without
  starting ROS; otherwise it inits rclpy, builds the node(s) (`make` may return
  one Node or a list, spun on one executor), spins until shutdown or until a
  node sets `done = True`, and exits with `exit_code` (default 0). SIGINT and
  SIGTERM end the spin and exit 0 (a node's `on_interrupt()` is called): while
  spinning they only set a flag that the spin loop reads (rclpy's own handlers
  are off), because a KeyboardInterrupt raised inside rclpy's C++ take came out
  as a RuntimeError ("Unable to convert call argument") and exit 1. A
  DroneEnergyError or ValueError while building is one line and exit 2; a
  `SystemExit(n)` raised in a callback ends the node with code n. On every
  exit path each node's `finish()` (if it has one) runs before destroy_node.
  `events=True` spins on rclpy's EventsExecutor (C++, woken per event) instead of the
  SingleThreadedExecutor, which rebuilds its wait set from every entity of every node on each
  wake-up: 50 belief nodes in one process took 0.60 CPU-s/s while idle on it, 0.03 on the events
  executor (docs/guide/swarm.md "Scaling"). Processes hosting many nodes or topics use it.
"""

from __future__ import annotations

import contextlib
import gc
import math
import signal
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from drone_energy.errors import DroneEnergyError

#: A check: value -> None when fine, else what is wrong ("must be > 0").
Check = Callable[[object], "str | None"]


class ParameterError(DroneEnergyError):
    """A start-up parameter of the wrong type or out of range (one line, exit 2)."""


@dataclass(frozen=True)
class Param:
    """One parameter: its type is the default's (bool, int, float, str, or a list of one of them)."""

    name: str
    default: object
    description: str
    check: Check | None = None
    dynamic: bool = False  # changeable at run time through `ros2 param set`

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, list):
            item = type(d[0]).__name__ if d else "str"
            return f"{item}[]"
        return type(d).__name__


def _type_name(v: object) -> str:
    return {bool: "boolean", int: "integer", float: "double", str: "string"}.get(type(v), type(v).__name__)


def coerce(p: Param, value: object) -> object:
    """`value` as p's type (an int for a float is widened) or ParameterError."""
    kind = p.kind
    want = {"bool": "true or false", "int": "an integer", "float": "a number", "str": "a string"}

    def one(v: object, k: str) -> object:
        if k == "float" and isinstance(v, int) and not isinstance(v, bool):
            return float(v)
        if type(v).__name__ == k:
            return v
        hint = " (quote it to pass a string)" if k == "str" else ""
        raise ParameterError(f"parameter {p.name}: expected {want[k]}, got {v!r} ({_type_name(v)}){hint}")

    if kind.endswith("[]"):
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"parameter {p.name}: expected a list of {kind[:-2]}, got {value!r} ({_type_name(value)})")
        return [one(v, kind[:-2]) for v in value]
    return one(value, kind)


def validate(p: Param, value: object) -> object:
    """Coerce and check one value; ParameterError names the parameter and the value."""
    v = coerce(p, value)
    if isinstance(v, float) and not math.isfinite(v):
        raise ParameterError(f"parameter {p.name}: must be finite (got {v!r})")
    problem = p.check(v) if p.check is not None else None
    if problem:
        raise ParameterError(f"parameter {p.name}: {problem} (got {v!r})")
    return v


# ------------------------------------------------------------------ checks


def positive(v: object) -> str | None:
    return None if v > 0 else "must be > 0"  # type: ignore[operator]


def non_negative(v: object) -> str | None:
    return None if v >= 0 else "must be >= 0"  # type: ignore[operator]


def at_least(low: float) -> Check:
    return lambda v: None if v >= low else f"must be >= {low:g}"  # type: ignore[operator]


def one_of(*choices: str) -> Check:
    return lambda v: None if v in choices else f"must be one of {', '.join(choices)}"


def either(*checks: Check, message: str) -> Check:
    """Fine when any check is fine, e.g. `either(equal_to(0.0), at_least(0.5), message="must be 0 or >= 0.5")`."""

    def check(v: object) -> str | None:
        return None if any(c(v) is None for c in checks) else message

    return check


def equal_to(x: object) -> Check:
    return lambda v: None if v == x else f"must be {x!r}"


# ------------------------------------------------------------------ declaring


def _descriptor(p: Param, **kwargs):
    from rcl_interfaces.msg import ParameterDescriptor

    extra = " [changeable at run time]" if p.dynamic else ""
    return ParameterDescriptor(description=p.description + extra, **kwargs)


def declare_parameters(node, table: Sequence[Param],
                       on_change: Callable[[dict[str, object]], None] | None = None) -> dict[str, object]:
    """Declare, validate and return {name: value} of every entry of `table` (module doc)."""
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.parameter import Parameter

    values: dict[str, object] = {}
    for p in table:
        # Declared loosely typed first, to read whatever the user gave (an int for a double, a string for an
        # int) and give a one-line error ourselves; then again, typed and read-only unless dynamic.
        raw = node.declare_parameter(p.name, p.default, _descriptor(p, dynamic_typing=True)).value
        value = validate(p, raw)
        node.undeclare_parameter(p.name)
        node.declare_parameter(p.name, value, _descriptor(p, read_only=not p.dynamic), ignore_override=True)
        values[p.name] = value
    by_name = {p.name: p for p in table if p.dynamic}
    if not by_name:
        return values

    def widen(params: list) -> list:
        # A pre-set callback may rewrite the request: `ros2 param set rate 5` means 5.0.
        return [Parameter(q.name, value=float(q.value)) if q.name in by_name and by_name[q.name].kind == "float"
                and q.type_ == Parameter.Type.INTEGER else q for q in params]

    def on_set(params: list) -> SetParametersResult:
        changed = {}
        try:
            for q in params:
                if q.name in by_name:
                    changed[q.name] = validate(by_name[q.name], q.value)
            if changed and on_change is not None:
                on_change(changed)
        except (DroneEnergyError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if changed:
            node.get_logger().info("parameters changed: " + ", ".join(f"{k}={v!r}" for k, v in changed.items()))
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(widen)
    node.add_on_set_parameters_callback(on_set)
    return values


def show_readonly(node, prefix: str, values: Mapping[str, object], description: str = "") -> None:
    """Declare read-only parameters `prefix.key` showing `values` (e.g. the model), for `ros2 param get`."""
    from rcl_interfaces.msg import ParameterDescriptor

    for key, v in values.items():
        if isinstance(v, (bool, int, float, str)) or (isinstance(v, list) and v):
            node.declare_parameter(f"{prefix}.{key}", v,
                                   ParameterDescriptor(description=description or f"{prefix} (read-only)", read_only=True))


def usage(prog: str, table: Iterable[Param], doc: str | None = None) -> str:
    """`--help` text: the doc's first paragraph and one line per parameter."""
    lines = [f"usage: {prog} [--ros-args [-r __ns:=NS] [-p NAME:=VALUE ...] [--params-file FILE]]", ""]
    if doc:
        lines += [doc.strip().split("\n\n")[0], ""]
    params = list(table)
    if params:
        lines.append("parameters (* = changeable at run time with `ros2 param set`):")
        for p in params:
            lines.append(f"  {p.name} ({p.kind}, default {p.default!r}){' *' if p.dynamic else ''}: {p.description}")
    return "\n".join(lines)


def wants_help(argv: Sequence[str]) -> bool:
    args = list(argv[1:])
    if "--ros-args" in args:
        args = args[: args.index("--ros-args")]
    return "-h" in args or "--help" in args


# ------------------------------------------------------------------ running


def freeze_startup_objects() -> None:
    """Move everything built at start-up (rclpy, numpy, the policy table) out of the GC's reach.

    Later collections then scan only the objects made while running, so none of them stalls a
    reading-to-command path (a small, measured gain in the latency p99: bench/bench_ros_latency.py).
    """
    gc.collect()
    gc.freeze()


def _each(nodes: list, hook: str) -> int:
    """Call `hook()` on every node that has it; the first non-zero SystemExit code."""
    code = 0
    for node in nodes:
        fn = getattr(node, hook, None)
        if fn is None:
            continue
        try:
            fn()
        except SystemExit as exc:
            code = code or int(exc.code or 0)
    return code


def run_node(make: Callable[[], object], prog: str, argv: list[str] | None = None,
             table: Sequence[Param] = (), doc: str | None = None, events: bool = False) -> int:
    """Init rclpy, build the node(s), spin until shutdown or `done`; the exit code (module doc)."""
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(usage(prog, table, doc))
        return 0
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    nodes: list = []
    code = 0
    executor = None
    stop = _StopFlag()
    previous = {sig: signal.signal(sig, stop.on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        built = make()
        nodes = list(built) if isinstance(built, (list, tuple)) else [built]
        freeze_startup_objects()
        executor = _events_executor() if events else SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        stop.building = False
        while rclpy.ok() and not stop.requested and not any(getattr(n, "done", False) for n in nodes):
            executor.spin_once(timeout_sec=0.1)
        if stop.requested:
            raise KeyboardInterrupt
        code = max((int(getattr(n, "exit_code", 0)) for n in nodes), default=0)
    except (KeyboardInterrupt, ExternalShutdownException):
        _each(nodes, "on_interrupt")
    except SystemExit as exc:  # raised by a callback: the node's own verdict
        code = int(exc.code or 0)
    except Exception as exc:
        if stop.requested or not rclpy.ok():
            _each(nodes, "on_interrupt")  # a signal while the node was being built: a clean stop
        elif isinstance(exc, (DroneEnergyError, ValueError)):
            print(f"{prog}: error: {exc}", file=sys.stderr)
            code = 2
        else:
            raise
    finally:
        code = _each(nodes, "finish") or code
        if executor is not None:
            with contextlib.suppress(Exception):  # best effort: a signal may have invalidated the context already
                executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


def _events_executor():
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


class _StopFlag:
    """SIGINT/SIGTERM: KeyboardInterrupt while the node is being built, else a flag the spin loop reads.

    A second signal never raises: it must not cut short the `finish()` (a bag's footer, say) of the first.
    """

    def __init__(self) -> None:
        self.requested = False
        self.building = True

    def on_signal(self, signum: int, frame: object) -> None:
        first = not self.requested
        self.requested = True
        if first and self.building:  # a DP solve at start-up, say: stop it now
            raise KeyboardInterrupt
