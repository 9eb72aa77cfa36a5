#!/usr/bin/env python3
"""The DEM grains of a twin bag (`/dem/grains`, sensor_msgs/msg/PointCloud2) and its tf,
read with Foxglove's MCAP reader (mcap-ros2-support) and with rosbags (Jazzy type store).

    check_grains.py BAG.mcap SUMMARY.json HZ [LAYOUT.json]

Checks (any failure: exit 1):
  * both readers decode every cloud, with the same stamps and the same bytes;
  * one cloud at the first sample at or after each multiple of 1/HZ (the bag's own sample
    stamps decide which), the first at t = 0;
  * every cloud: frame `surface`, height 1, width = the summary's grain count, fields x, y, z,
    radius, speed as FLOAT32 at offsets 0, 4, 8, 12, 16, point_step 20, row_step 20 N, dense,
    little-endian;
  * the grains sit in the tf tree's world frame: the bed's top (highest z + r) within three
    largest radii of z = 0 (the mean surface), the bed centred under the bus (|median x|,
    |median y| < 5 cm); composing /tf_static and /tf from `surface` to `tagsam_head` puts the
    head above the grains under it at t = 0; the run touches down (the summary's contact
    time) and grains move (some speed > 1 mm/s) in a cloud after contact;
  * with LAYOUT (the repo's Foxglove layout, foxglove/touchdown.json): every topic its 3D
    panel shows and every message path its plots draw is in the bag and decodes to a number
    (the user script's output topic aside), its user script reads a topic of the bag.
"""
import json
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

bag, summary, hz = Path(sys.argv[1]), json.load(open(sys.argv[2])), float(sys.argv[3])
layout = json.load(open(sys.argv[4])) if len(sys.argv) > 4 else None
FIELDS = ["x", "y", "z", "radius", "speed"]

fox, stamps, tf, tf_static = [], [], [], []
last = {}  # topic -> its last decoded message
with open(bag, "rb") as fh:
    for schema, ch, m, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
        last[ch.topic] = msg
        if ch.topic == "/dem/grains":
            assert schema.name == "sensor_msgs/msg/PointCloud2", schema.name
            fox.append((m.log_time, msg))
        elif ch.topic == "/spacecraft/odom":
            stamps.append(m.log_time)
        elif ch.topic == "/tf":
            tf.append((m.log_time, msg))
        elif ch.topic == "/tf_static":
            tf_static.append(msg)
ros = []
with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as ar:
    for c, t, raw in ar.messages(connections=[c for c in ar.connections if c.topic == "/dem/grains"]):
        ros.append((t, ar.deserialize(raw, c.msgtype)))
assert fox, "no /dem/grains in the bag"
assert [t for t, _ in fox] == [t for t, _ in ros], "the readers disagree on the clouds' times"

# which samples carry a cloud: the first at or after each multiple of 1/hz
every = round(1e9 / hz)
want, nxt = [], 0
for t in sorted(stamps):
    if t >= nxt:
        want.append(t)
        nxt = (t // every + 1) * every
got = [t for t, _ in fox]
assert got == want, f"clouds at {got}, expected {want}"

n = summary["grains"]
clouds = []
for (t, a), (_, b) in zip(fox, ros):
    assert bytes(a.data) == bytes(b.data.tobytes()), f"cloud at {t}: the readers' bytes differ"
    for m in (a, b):
        assert m.header.frame_id == "surface", m.header.frame_id
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
        assert (m.height, m.width, m.point_step, m.row_step) == (1, n, 20, 20 * n), (m.height, m.width)
        assert [(f.name, f.offset, f.datatype, f.count) for f in m.fields] == [
            (name, 4 * i, 7, 1) for i, name in enumerate(FIELDS)], m.fields
        assert not m.is_bigendian and m.is_dense
    p = np.frombuffer(bytes(a.data), dtype="<f4").reshape(n, 5)
    assert np.isfinite(p).all(), f"cloud at {t}: not finite"
    clouds.append((t, p))

# the tree: surface -> spacecraft_bus (/tf) and the chain down to tagsam_head
def quat(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])

def edges(msgs):
    e = {}
    for m in msgs:
        for ts in m.transforms:
            tr = ts.transform.translation
            e[ts.child_frame_id] = (ts.header.frame_id, quat(ts.transform.rotation),
                                   np.array([tr.x, tr.y, tr.z]))
    return e

static = edges(tf_static)
def head_in_surface(t):
    moving = edges([m for lt, m in tf if lt == t])
    e = {**static, **moving}
    frame, R, x = "tagsam_head", np.eye(3), np.zeros(3)
    while frame != "surface":
        parent, Rp, xp = e[frame]
        R, x = Rp @ R, Rp @ x + xp
        frame = parent
    return x

r_max = max(float(p[:, 3].max()) for _, p in clouds)
t0, p0 = clouds[0]
assert t0 == 0, t0
top = float((p0[:, 2] + p0[:, 3]).max())
assert abs(top) < 3 * r_max, f"bed top at z = {top} m: not on the surface frame's z = 0"
mx, my = float(np.median(p0[:, 0])), float(np.median(p0[:, 1]))
assert abs(mx) < 0.05 and abs(my) < 0.05, f"bed centre at ({mx}, {my}) m: not under the bus"
head = head_in_surface(t0)
under = np.hypot(p0[:, 0] - head[0], p0[:, 1] - head[1]) < 0.1
assert under.any(), "no grains under the head"
below = float((p0[under, 2] + p0[under, 3]).max())
assert head[2] > below, f"head origin at z = {head[2]} m is not above the grains under it ({below} m)"
assert summary.get("contact_time_s") is not None, "no contact in the run: the check needs a touchdown"
after = [(t, p) for t, p in clouds if t > summary["contact_time_s"] * 1e9]
assert after, "no cloud after contact: use a higher rate or a longer run"
moved = max(float(p[:, 4].max()) for _, p in after)
assert moved > 1e-3, f"no grain moves after contact (max speed {moved} m/s)"
print(f"grains {bag}: {len(clouds)} clouds of {n} grains at {hz:g} Hz, the same with both readers; "
      f"bed top {top * 1e3:.1f} mm, centre ({mx * 1e3:.1f}, {my * 1e3:.1f}) mm; head origin "
      f"{head[2] * 1e3:.1f} mm above the surface, {(head[2] - below) * 1e3:.1f} mm above the grains "
      f"under it at t = 0; max speed after contact {moved} m/s")

if layout is not None:
    checked = []
    for pid, cfg in layout["configById"].items():
        if pid.startswith("3D!"):
            for topic in cfg["topics"]:
                if topic.startswith("/studio_script/"):
                    continue
                assert topic in last, f"layout {pid}: topic {topic} is not in the bag"
                checked.append(topic)
            for layer in cfg["layers"].values():
                if layer.get("sourceType") == "topic":
                    assert layer["topic"] in last, f"layout {pid}: URDF topic {layer['topic']} not in the bag"
                    checked.append(layer["topic"])
        if pid.startswith("Plot!"):
            for path in cfg["paths"]:
                topic, *fields = path["value"].split(".")
                assert topic in last, f"layout {pid}: topic {topic} is not in the bag"
                v = last[topic]
                for f in fields:
                    v = getattr(v, f)
                assert isinstance(v, float), f"layout {pid}: {path['value']} is {v!r}, not a number"
                checked.append(path["value"])
    for node in layout["userNodes"].values():
        src = node["sourceCode"]
        inputs = src.split("export const inputs = [", 1)[1].split("]", 1)[0]
        for topic in (t.strip().strip('"') for t in inputs.split(",")):
            assert topic in last, f"layout user script {node['name']}: input {topic} is not in the bag"
            checked.append(topic)
    print(f"layout: {len(checked)} topics and message paths found in the bag: {', '.join(checked)}")
