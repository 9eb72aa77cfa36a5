#!/usr/bin/env python3
"""A rosbag2 bag directory written by `twin run --out DIR/`, opened with rosbags' rosbag2
Reader (metadata.yaml + the MCAP): every topic's count as the metadata says, every message
iterated, odometry and the IMU decoded with the ROS 2 Jazzy type store and equal to what
Foxglove's MCAP reader decodes from the same file.

    check_rosbag2_dir.py DIR
"""
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

d = Path(sys.argv[1])
store = get_typestore(Stores.ROS2_JAZZY)
counts, odom, imu = {}, [], []
with Reader(d) as r:
    for c in r.connections:
        counts[c.topic] = 0
    for c, t, raw in r.messages():
        counts[c.topic] += 1
        if c.topic == "/spacecraft/odom":
            m = store.deserialize_cdr(raw, c.msgtype)
            odom.append((t, m.pose.pose.position.z, m.twist.twist.linear.z))
        if c.topic == "/spacecraft/imu":
            m = store.deserialize_cdr(raw, c.msgtype)
            imu.append((t, m.linear_acceleration.z, m.orientation_covariance[0]))
    for c in r.connections:
        assert counts[c.topic] == c.msgcount, f"{c.topic}: {counts[c.topic]} read, metadata {c.msgcount}"
    total = r.message_count
    assert sum(counts.values()) == total, (sum(counts.values()), total)
    assert odom and imu, counts
    assert all(x[2] == -1.0 for x in imu), "orientation_covariance[0] is not -1 (no estimate)"

(f,) = sorted(d.glob("*.mcap"))
fox = []
with open(f, "rb") as fh:
    for schema, ch, m, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/spacecraft/odom"]):
        fox.append((m.log_time, msg.pose.pose.position.z, msg.twist.twist.linear.z))
assert fox == odom, "rosbags and Foxglove's reader disagree on /spacecraft/odom"
print(f"rosbag2 dir {d}: {total} messages on {len(counts)} topics; "
      f"{len(odom)} odometry decoded the same by rosbags and mcap-ros2-support")
