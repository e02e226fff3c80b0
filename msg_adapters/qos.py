"""QoS of the simulator's output topics, shared by the sim_node and the readers that must see step 0.

Fast DDS drops a sample that reaches a *volatile* reader before the reader has
matched the writer (discovery is asymmetric: the writer may already count the
reader as matched and send to it). A recorder that joins at the last moment
then misses a mission's first message. The sim's topics are therefore
TRANSIENT_LOCAL: a transient-local reader receives the writer's kept history
when it matches, so nothing published before the match is lost. Volatile
readers (the belief_node's sensor-data subscription, any MAVROS-style tool)
stay compatible and see no difference.

Commands (`recharge_cmd`) stay volatile on purpose: a late joiner must never act
on a stale recharge order.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: sim_node -> <ns>/battery_state: the noisy gauge (a resent reading is a new sample).
SIM_BATTERY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: sim_node -> <ns>/true_level: ground truth, one per step; a late reader gets the last 50 steps.
TRUTH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: A one-off "go" (std_msgs/Empty, the sim's `start_topic`): reliable and kept, so a late reader still gets it.
START_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: belief_node -> <ns>/belief: the belief and decision of each step, kept like the sim's topics so that a
#: reader that matches the writer late (the swarm monitor, a recorder) still gets the first steps (a monitor
#: missed a drone's step 0 and 1 this way, 1 run in about 10). Depth 50 as before; volatile readers (the sim,
#: `ros2 topic echo`) stay compatible.
BELIEF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: The sim's topics by name (the part after the namespace), for readers that subscribe before the sim exists.
SIM_TOPIC_QOS = {"battery_state": SIM_BATTERY_QOS, "true_level": TRUTH_QOS}
