"""What `ros2 run drone_energy <exe>` relies on, in a colcon install and in the venv.

`ros2 run PKG EXE` finds PKG's prefix through the ament index on
AMENT_PREFIX_PATH and executes PREFIX/lib/PKG/EXE. The colcon test builds the
package from a copy of the sources with colcon-core + colcon-ros into a
temporary install prefix, sources its setup.bash, and checks the index, the
executables and that the installed belief_node starts and answers.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_packages_with_prefixes
from rclpy.qos import QoSProfile
from ros_probe import BELIEF_READER_QOS, RosProbe
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, Float64MultiArray

from msg_adapters.battery import fill_battery_state

REPO = Path(__file__).resolve().parent.parent
SOURCES = ["setup.py", "setup.cfg", "package.xml", "resource", "config", "drone_energy", "msg_adapters", "sim"]
EXECUTABLES = ["belief_node", "sim_node"]


def _sourced_env(setup_bash: Path) -> dict[str, str]:
    out = subprocess.run(["bash", "-c", f". {setup_bash} && env -0"], capture_output=True, check=True,
                         env=os.environ.copy())
    return dict(line.split("=", 1) for line in out.stdout.decode().split("\0") if "=" in line)


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = ws / "src" / "drone_energy"
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    colcon = Path(sys.prefix) / "bin" / "colcon"
    env = {**os.environ, "PATH": f"{Path(sys.prefix) / 'bin'}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run([str(colcon), "build", "--base-paths", "src", "--build-base", "build",
                           "--install-base", "install", "--event-handlers", "console_direct-"],
                          cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return ws / "install"


def test_colcon_install_has_the_ros2_run_layout_and_the_node_answers(colcon_install, procs, wait_until, tmp_path):
    env = _sourced_env(colcon_install / "setup.bash")
    prefix = colcon_install / "drone_energy"
    assert env["AMENT_PREFIX_PATH"].split(os.pathsep)[0] == str(prefix)
    # the ament index (what ros2 run and ros2 pkg list read) lists the package at this prefix
    lookup = subprocess.run(
        [sys.executable, "-c", "from ament_index_python.packages import get_package_prefix as g; "
         "import drone_energy, drone_energy.config as m; print(g('drone_energy')); print(drone_energy.__file__); "
         "print(m.DEFAULT_CONFIG)"],
        env=env, cwd=tmp_path, capture_output=True, text=True, check=True)
    pkg_prefix, module, config = lookup.stdout.split()
    assert pkg_prefix == str(prefix)
    assert module.startswith(str(prefix)) and config.startswith(str(prefix / "share" / "drone_energy"))
    for name in EXECUTABLES:
        path = prefix / "lib" / "drone_energy" / name
        assert path.is_file() and os.access(path, os.X_OK), path
    params_file = prefix / "share" / "drone_energy" / "config" / "belief_node.yaml"
    assert params_file.is_file()

    node = procs.start([str(prefix / "lib" / "drone_energy" / "belief_node"), "--ros-args", "-r", "__ns:=/drone_7",
                        "--params-file", str(params_file), "-p", "battery_qos:=default", "-p", "policy:=static:30,80"],
                       env=env, cwd=tmp_path)
    probe = RosProbe(wait_until)
    try:
        pub = probe.node.create_publisher(BatteryState, "/drone_7/battery_state", QoSProfile(depth=10))
        beliefs = probe.collect(Float64MultiArray, "/drone_7/belief", BELIEF_READER_QOS)
        cmds = probe.collect(Float32, "/drone_7/recharge_cmd")
        probe.wait(lambda: pub.get_subscription_count() and probe.node.count_publishers("/drone_7/recharge_cmd"),
                   30, "the installed belief_node")
        msg = BatteryState()
        fill_battery_state(msg, time.time_ns(), 0.10, float("nan"))  # belief 18 % < 30: charge up to 80
        pub.publish(msg)
        probe.wait(lambda: cmds and beliefs, 20, "recharge_cmd and belief")
        assert cmds[0].data > 50.0
    finally:
        probe.close()
    assert procs.stop(node, signal.SIGINT) == 0


def test_venv_is_an_ament_prefix_with_lib_executables():
    """scripts/setup.sh (drone_energy.ros_layout) makes the pip install look like an ament prefix."""
    assert Path(get_packages_with_prefixes()["drone_energy"]) == Path(sys.prefix)
    assert Path(get_package_prefix("drone_energy")) == Path(sys.prefix)
    for name in EXECUTABLES:
        path = Path(sys.prefix) / "lib" / "drone_energy" / name
        assert path.is_file() and os.access(path, os.X_OK), f"{path}: run python -m drone_energy.ros_layout"
    assert (Path(sys.prefix) / "share" / "drone_energy" / "config" / "belief_node.yaml").is_file()
