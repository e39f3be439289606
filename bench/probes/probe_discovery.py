"""How long a process joining the running dog waits for its first joint_states (DDS discovery of a late joiner).

Start the dog first (ros_ws/run_dog.sh; with `FASTRTPS_DEFAULT_PROFILES_FILE=` set empty the nodes keep Fast DDS's
defaults instead of sim_bridge/dds/fastdds_profiles.xml), then: .venv/bin/python bench/probes/probe_discovery.py [--tries 8] [--namespace dog]
"""

import argparse
import subprocess
import sys

CHILD = r"""
import sys, time
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from dog_common.ros_common import STATE_QOS
rclpy.init()
node = Node("discovery_probe", namespace=sys.argv[1])
got = []
node.create_subscription(JointState, "joint_states", lambda m: got.append(time.perf_counter()), STATE_QOS)
start = time.perf_counter()
while not got and time.perf_counter() - start < 10.0:
    rclpy.spin_once(node, timeout_sec=0.01)
print(f"{got[0] - start:.2f}" if got else "none in 10 s")
node.destroy_node()
rclpy.shutdown()
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tries", type=int, default=8)
    parser.add_argument("--namespace", default="dog")
    args = parser.parse_args()
    for _ in range(args.tries):
        out = subprocess.run([sys.executable, "-c", CHILD, args.namespace], capture_output=True, text=True).stdout
        print(f"first joint_states after {out.strip()} s", flush=True)


if __name__ == "__main__":
    main()
