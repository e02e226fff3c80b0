"""A minimal real rclpy participant for the supervisor tests.

Usage: rclpy_participant.py NAME PEERS — publishes and subscribes `/supervisor_test`,
prints READY once it sees PEERS publishers on it (itself included), then spins
until SIGINT/SIGTERM and exits 0.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float32


def main() -> int:
    name, peers = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node(name)
    node.create_publisher(Float32, "/supervisor_test", 10)
    node.create_subscription(Float32, "/supervisor_test", lambda msg: None, 10)
    announced = False

    def check() -> None:
        nonlocal announced
        if not announced and node.count_publishers("/supervisor_test") >= peers:
            print("READY", flush=True)
            announced = True

    node.create_timer(0.05, check)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
