"""The layers of docs/design.md "Layers" hold in the imports: the core imports no ROS, torch or pymavlink, no layer
imports one above it, and no first-party module imports itself back through others.

The import graph is read from the source (every `import`, at module level or inside a function: a lazy
import is a dependency too); the blocked-import check runs the real imports in a subprocess whose
meta-path finder refuses rclpy, the ROS message packages, torch and pymavlink.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("drone_energy", "msg_adapters", "sim")

#: Layers from the bottom; a module may import its own layer and those listed for it.
LAYERS = ("core", "learning", "adapters", "nodes", "runner")
MAY_IMPORT = {
    "core": {"core"},
    "learning": {"core", "learning"},
    "adapters": {"core", "adapters"},
    "nodes": {"core", "adapters", "nodes"},
    "runner": set(LAYERS),
}
#: The first matching prefix decides; everything else in drone_energy is core.
LAYER_OF = (
    ("drone_energy.learn", "learning"),
    ("msg_adapters", "adapters"),
    ("drone_energy.nodes", "nodes"),
    ("sim", "nodes"),
    ("drone_energy.swarm", "runner"),  # its monitor is an rclpy program too, started as a child
    ("drone_energy.supervisor", "runner"),
    ("drone_energy.domain", "runner"),
    ("drone_energy.cli", "runner"),
    ("drone_energy.commands", "runner"),
    ("drone_energy.experiments", "runner"),
    ("drone_energy.ros_layout", "runner"),
)
#: What no core module may import (top-level package names).
BLOCKED = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rcl_interfaces", "builtin_interfaces", "std_msgs",
           "sensor_msgs", "diagnostic_msgs", "std_srvs", "torch", "pymavlink")
#: Runner modules that must import without ROS too (the runner keeps ROS in its children).
ROS_FREE_RUNNER = ("drone_energy.swarm", "drone_energy.swarm.runner", "drone_energy.supervisor", "drone_energy.domain")

# Known exceptions, each with the helper whose issue removes it; delete an entry when its fix lands
# (the tests warn about an entry that no longer applies).
KNOWN_BLOCKED: dict[str, str] = {}
KNOWN_LAYER_EDGES: dict[tuple[str, str], str] = {}
#: Adapter modules the core may still import, whoever the importer: pure logic that belongs next to the core.
KNOWN_LAYER_TARGETS: dict[str, str] = {}  # (i14: replay and the log extraction no longer import msg_adapters.battery)
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = f.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


MODULES = modules()


def first_party_imports(name: str) -> set[str]:
    """The first-party modules `name` imports, anywhere in its source."""
    f = MODULES[name]
    package = name if f.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(f.read_text(), str(f))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for a in node.names:  # `from pkg import module` imports the module
                found.add(f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base)
    out = set()
    for target in found:
        while target and target not in MODULES:
            target = target.rpartition(".")[0]
        if target and target != name:
            out.add(target)
    return out


GRAPH = {name: first_party_imports(name) for name in MODULES}


def layer(name: str) -> str:
    for prefix, lay in LAYER_OF:
        if name == prefix or name.startswith(prefix + "."):
            return lay
    assert name.startswith("drone_energy"), name
    return "core"


def _stale(kind: str, entries: set) -> None:
    if entries:
        warnings.warn(f"test_layers: known {kind} no longer apply, remove them: {sorted(map(str, entries))}",
                      stacklevel=2)


def test_the_graph_is_read():
    assert "drone_energy.model" in GRAPH["drone_energy.belief"]
    assert "drone_energy.swarm.options" in GRAPH["drone_energy.swarm.runner"]
    assert layer("drone_energy.solver") == "core" and layer("sim.sim_node") == "nodes"


def test_no_layer_imports_one_above_it():
    bad = {(a, b) for a, targets in GRAPH.items() for b in targets if layer(b) not in MAY_IMPORT[layer(a)]}
    unexpected = {(a, b) for a, b in bad - set(KNOWN_LAYER_EDGES) if not (layer(a) == "core" and b in KNOWN_LAYER_TARGETS)}
    assert not unexpected, "imports against the layers: " + ", ".join(
        f"{a} ({layer(a)}) -> {b} ({layer(b)})" for a, b in sorted(unexpected))
    _stale("layer edges", set(KNOWN_LAYER_EDGES) - bad)
    _stale("layer targets", {t for t in KNOWN_LAYER_TARGETS if not any(b == t and layer(a) == "core" for a, b in bad)})


def test_the_core_never_imports_the_cli_nodes_or_runner():
    core = [m for m in MODULES if layer(m) == "core"]
    for m in core:
        for target in GRAPH[m]:
            assert layer(target) not in ("runner", "nodes"), f"{m} imports {target}"


def _cycles() -> list[set[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[set[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    cycles = {frozenset(c) for c in _cycles()}
    unexpected = cycles - set(KNOWN_CYCLES)
    assert not unexpected, "import cycles: " + "; ".join(" <-> ".join(sorted(c)) for c in unexpected)
    _stale("cycles", set(KNOWN_CYCLES) - cycles)


_PROBE = """
import importlib, importlib.abc, json, sys
BLOCKED = set(json.loads(sys.argv[1]))
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"blocked by test_layers: {name}")
        return None
sys.meta_path.insert(0, Block())
failed = {}
for m in json.loads(sys.argv[2]):
    try:
        importlib.import_module(m)
    except ImportError as exc:
        failed[m] = str(exc)
leaked = sorted(n for n in sys.modules if n.split(".")[0] in BLOCKED)
print(json.dumps({"failed": failed, "leaked": leaked}))
"""


def test_core_modules_import_without_ros_torch_or_pymavlink():
    core = sorted(m for m in MODULES if layer(m) == "core")
    assert len(core) > 15
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(BLOCKED), json.dumps(core + list(ROS_FREE_RUNNER))],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["leaked"] == []
    unexpected = {m: why for m, why in result["failed"].items() if m not in KNOWN_BLOCKED}
    assert not unexpected, f"modules that need a blocked package: {unexpected}"
    _stale("blocked imports", set(KNOWN_BLOCKED) - set(result["failed"]))


def test_the_probe_can_fail():
    """The blocking finder really blocks: a node module cannot be imported under it."""
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(BLOCKED), json.dumps(["drone_energy.swarm.monitor"])],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert "drone_energy.swarm.monitor" in json.loads(proc.stdout.strip().splitlines()[-1])["failed"]
