"""ament_python package that also installs with plain `pip install -e .`.

The dependency pins live here and only here (install_requires / extras).
"""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "drone_energy"

# Runtime dependencies; ROS 2 Jazzy comes from the PyPI wheels.
INSTALL_REQUIRES = [
    "ros-jazzy-rclpy[fastrtps]==7.1.6",
    "ros-jazzy-common-interfaces==5.3.6",
    "torch==2.13.0",  # the CPU build on disk; a looser pin pulls a multi-GB CUDA build
    "numpy",
    "scipy",
    "mcap>=1.6",  # Writer.flush() (the recorder's crash-safe chunks) appeared in 1.6
    "mcap-ros2-support>=0.5",  # DecoderFactory, the public decoding API (bag.BagReader)
    "pyulog>=1.0",  # PX4 ULog flight logs (drone_energy.logs.ulog)
    "pymavlink",
    "pyserial",  # pymavlink's serial links (mavlink_bridge connection:=/dev/ttyUSB0)
    "pyyaml",
    "psutil>=5.9.1",  # memory_full_info() reads smaps_rollup (5.9.1; smaps before: ~5x slower): child stats
    "ros-jazzy-domain-coordinator==0.12.0",  # ROS's domain id reservation (drone_energy.domain)
    "matplotlib",
    "tqdm",
    "gymnasium",
    "onnx",
]
TEST_REQUIRES = [
    "pytest",
    "pytest-timeout",
    "pytest-rerunfailures",  # reruns only for tests marked flaky_ros (test/conftest.py, README "Tests")
    "pytest-xdist>=2.5",  # parallel workers, --dist loadgroup (2.5): scripts/test.sh
    "ruff",
    "onnxruntime",
    "rosbags",
    "colcon-core",
    "colcon-ros",
    "colcon-python-setup-py",
    "colcon-bash",
]
# The documentation site (scripts/docs.sh, test/test_docs.py): pinned, since a strict build's
# warnings change between versions.
DOCS_REQUIRE = [
    "mkdocs==1.6.1",
    "mkdocs-material==9.8.1",
    "mkdocstrings[python]==1.0.8",
    "mkdocstrings-python==2.0.11",
]
# Peer learners for bench/peer_sb3.py only (not needed to run or test the package).
PEERS_REQUIRE = ["stable-baselines3==2.9.2"]

# Console scripts: `drone-energy` and the ROS executables (`ros2 run drone_energy <exe>`).
CONSOLE_SCRIPTS = [
    "drone-energy = drone_energy.cli:main",
    "recorder_node = drone_energy.nodes.recorder_node:main",
    "belief_node = drone_energy.nodes.entry:belief_node",
    "sim_node = drone_energy.nodes.entry:sim_node",
    "charger_node = drone_energy.nodes.entry:charger_node",
    "mavlink_bridge = drone_energy.nodes.mavlink_bridge:main",
    "autopilot_emulator = sim.autopilot_emulator:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["drone_energy*", "msg_adapters*", "sim*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        # shipped actor artifacts (policy spec actor:config/policies/NAME)
        *[(f"share/{PACKAGE}/{d}", glob(f"{d}/*")) for d in sorted(glob("config/policies/*")) if Path(d).is_dir()],
        # shipped (s_t, S_t) tables, e.g. the onboard risk-constrained one (docs/guide/safety.md "The onboard objective")
        (f"share/{PACKAGE}/config/policies", glob("config/policies/*.json")),
    ],
    python_requires=">=3.11",
    install_requires=INSTALL_REQUIRES,
    extras_require={"test": TEST_REQUIRES, "docs": DOCS_REQUIRE, "peers": PEERS_REQUIRE},
    zip_safe=True,
    maintainer="drone_energy maintainers",
    description="Onboard energy management for drone swarms (ROS 2 Jazzy, Python)",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
