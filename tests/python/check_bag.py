#!/usr/bin/env python3
"""Verify that an MCAP bag written by the twin decodes exactly, with third-party readers.

Usage:
    .venv/bin/python tests/python/check_bag.py BAG.mcap RUN.csv [--summary SUMMARY.json]

BAG is the .mcap file written by the twin, CSV the file from `twin run --csv`, SUMMARY the
JSON printed by `twin run --json`. Install the readers with
    python3 -m venv .venv && .venv/bin/pip install -r tests/python/requirements.txt

Checks (any failure -> exit 1, with every problem listed on stderr; OK report on stdout):
  * MCAP header profile "ros2"; every channel message_encoding "cdr"; every schema encoding
    "ros2msg"; every message starts with the CDR little-endian encapsulation 00 01 00 00.
  * Strict CRC pass: mcap StreamReader(validate_crcs=True) reads every record; chunk and data
    section CRCs must be present (non-zero), or the pass would prove nothing.
  * Every message of every topic decodes with mcap_ros2's DecoderFactory AND with rosbags'
    AnyReader (default typestore ROS 2 Jazzy); per-topic counts of both readers agree with
    the raw record count.
  * Required topics/types are present (see EXPECTED_TYPES); /robot_description and
    /twin/scenario hold exactly one std_msgs/String each, the first one URDF XML.
  * CSV row k == k-th message (log-time order) of each sampled topic, compared with == (the
    CSV floats are shortest round-trip strings, so float() gives back the exact f64), and
    message count of each sampled topic == number of CSV rows. Both decoders are compared.
  * log_time of every stamped message == its header stamp (Clock: its clock field).
  * With --summary: peak_force_n is never below the bag's max wrench force.z, and
    max_arm_compression_m lies within 2% above the bag's max compression (the summary is
    taken over every integration step, the bag at the output rate, and a force impulse can
    be shorter than the output interval).
Exit codes: 0 OK, 1 check failed, 2 usage error / file missing / readers not installed.
"""

import argparse
import csv
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

EXPECTED_TYPES = {
    "/tag/wrench": "geometry_msgs/msg/WrenchStamped",
    "/tag/arm_state": "twin_msgs/msg/ArmState",
    "/spacecraft/odom": "nav_msgs/msg/Odometry",
    "/spacecraft/imu": "sensor_msgs/msg/Imu",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/robot_description": "std_msgs/msg/String",
    "/twin/scenario": "std_msgs/msg/String",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}
# Topics with one message per CSV row.
SAMPLED = ["/tag/wrench", "/tag/arm_state", "/spacecraft/odom", "/spacecraft/imu", "/clock",
           "/joint_states", "/tf"]
SINGLETONS = ["/robot_description", "/twin/scenario", "/tf_static"]
CSV_COLUMNS = ["stamp_ns", "force_z_n", "compression_m", "spring_force_n", "engaged", "bus_z_m",
               "bus_vz_mps", "bus_specific_force_z_mps2", "compression_rate_mps"]
CDR_LE_HEADER = b"\x00\x01\x00\x00"
MAX_REPORTED_PER_KIND = 10


class Failures:
    """Collects problems; repeated kinds are capped so one systematic bug stays readable."""

    def __init__(self):
        self.items = []
        self.suppressed = defaultdict(int)
        self._per_kind = defaultdict(int)

    def add(self, msg, kind=None):
        kind = kind or msg
        self._per_kind[kind] += 1
        if self._per_kind[kind] > MAX_REPORTED_PER_KIND:
            self.suppressed[kind] += 1
        else:
            self.items.append(msg)

    def __bool__(self):
        return bool(self.items)


def stamp_ns(t):
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def check_time(fail, where, t):
    if not (0 <= int(t.nanosec) < 1_000_000_000):
        fail.add(f"{where}: nanosec {t.nanosec} out of range [0, 1e9)", kind=f"nanosec {where}")


# --------------------------------------------------------------------------------------------
# 1. Raw records + strict CRC pass


def raw_pass(bag, fail):
    from mcap.records import Channel, Chunk, DataEnd, Header, Message, Schema
    from mcap.stream_reader import StreamReader

    info = {"profile": None, "library": None, "channels": {}, "schemas": {},
            "raw_counts": defaultdict(int), "chunks": 0, "chunk_crc_zero": 0,
            "data_section_crc": None}
    try:
        with open(bag, "rb") as f:
            # Chunk records themselves: the reader skips CRC checks whose stored CRC is 0.
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    info["chunks"] += 1
                    if rec.uncompressed_crc == 0:
                        info["chunk_crc_zero"] += 1
        with open(bag, "rb") as f:
            # The strict pass: chunk CRCs and the data section CRC are validated.
            for r in StreamReader(f, validate_crcs=True).records:
                if isinstance(r, Header):
                    info["profile"], info["library"] = r.profile, r.library
                elif isinstance(r, Schema):
                    old = info["schemas"].get(r.id)
                    if old is not None and (old.name, old.encoding, old.data) != (
                            r.name, r.encoding, r.data):
                        fail.add(f"schema id {r.id} defined twice with different content")
                    info["schemas"][r.id] = r
                elif isinstance(r, Channel):
                    old = info["channels"].get(r.id)
                    if old is not None and (old.topic, old.schema_id, old.message_encoding) != (
                            r.topic, r.schema_id, r.message_encoding):
                        fail.add(f"channel id {r.id} defined twice with different content")
                    info["channels"][r.id] = r
                elif isinstance(r, Message):
                    ch = info["channels"].get(r.channel_id)
                    topic = ch.topic if ch else f"<unknown channel {r.channel_id}>"
                    if ch is None:
                        fail.add(f"message on channel id {r.channel_id} before/without its "
                                 "Channel record", kind="msg-no-channel")
                    info["raw_counts"][topic] += 1
                    if r.data[:4] != CDR_LE_HEADER:
                        fail.add(f"{topic}: message (log_time {r.log_time}) starts with "
                                 f"{r.data[:4].hex(' ')}, expected 00 01 00 00 (CDR LE)",
                                 kind=f"cdrhdr {topic}")
                elif isinstance(r, DataEnd):
                    info["data_section_crc"] = r.data_section_crc
    except Exception as e:  # CRCValidationError, EndOfFile, InvalidMagic, ...
        fail.add(f"strict CRC/record pass (mcap StreamReader, validate_crcs=True) failed: "
                 f"{short(e)}")
        info["aborted"] = True
        return info

    if info["profile"] != "ros2":
        fail.add(f"MCAP header profile is {info['profile']!r}, expected 'ros2'")
    for ch in info["channels"].values():
        if ch.message_encoding != "cdr":
            fail.add(f"{ch.topic}: channel message_encoding {ch.message_encoding!r}, expected 'cdr'")
        if ch.schema_id == 0 or ch.schema_id not in info["schemas"]:
            fail.add(f"{ch.topic}: channel has no schema (schema_id {ch.schema_id})")
    for s in info["schemas"].values():
        if s.encoding != "ros2msg":
            fail.add(f"schema {s.name}: encoding {s.encoding!r}, expected 'ros2msg'")
    if info["chunk_crc_zero"]:
        fail.add(f"{info['chunk_crc_zero']} of {info['chunks']} chunks have CRC 0 (not written), "
                 "so the CRC pass checks nothing; write chunk CRCs")
    if info["data_section_crc"] == 0:
        fail.add("DataEnd data_section_crc is 0 (not written); write the data section CRC")
    elif info["data_section_crc"] is None:
        fail.add("no DataEnd record found")
    return info


# --------------------------------------------------------------------------------------------
# 2./3. Decoding with both readers


def decode_mcap_ros2(bag, fail):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    per_topic = defaultdict(list)  # topic -> [(log_time, publish_time, msg)]
    types = {}
    try:
        with open(bag, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, ch, m, msg in reader.iter_decoded_messages(log_time_order=True):
                per_topic[ch.topic].append((m.log_time, m.publish_time, msg))
                types.setdefault(ch.topic, set()).add(schema.name if schema else None)
    except Exception as e:
        fail.add(f"mcap_ros2 DecoderFactory failed after {sum(map(len, per_topic.values()))} "
                 f"messages: {short(e)}")
    for v in per_topic.values():
        v.sort(key=lambda x: x[0])  # stable: ties keep file order
    return per_topic, types


def decode_rosbags(bag, fail):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    per_topic = defaultdict(list)  # topic -> [(log_time, None, msg)]
    types = {}
    try:
        with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as ar:
            for c in ar.connections:
                types.setdefault(c.topic, set()).add(c.msgtype)
            for c, t, raw in ar.messages():
                per_topic[c.topic].append((t, None, ar.deserialize(raw, c.msgtype)))
    except Exception as e:
        fail.add(f"rosbags AnyReader failed after {sum(map(len, per_topic.values()))} "
                 f"messages: {short(e)}")
    for v in per_topic.values():
        v.sort(key=lambda x: x[0])
    return per_topic, types


# --------------------------------------------------------------------------------------------
# 4. CSV


def read_csv(path, fail):
    rows = []
    with open(path, newline="") as f:
        rd = csv.reader(f)
        header = next(rd, None)
        if header is None:
            fail.add(f"{path}: empty file, expected a header line")
            return rows
        header = [h.strip() for h in header]
        if header[:len(CSV_COLUMNS)] != CSV_COLUMNS:
            fail.add(f"{path}: header is {','.join(header)!r}, expected it to start with {','.join(CSV_COLUMNS)!r}")
            return rows
        ncols = len(header)  # extra columns after the checked ones are allowed
        for lineno, rec in enumerate(rd, start=2):
            if not rec:
                continue
            if len(rec) != ncols:
                fail.add(f"{path}:{lineno}: {len(rec)} fields, expected {ncols}",
                         kind="csv-fields")
                continue
            d = dict(zip(CSV_COLUMNS, (s.strip() for s in rec)))
            try:
                row = {"line": lineno, "stamp_ns": int(d["stamp_ns"])}
                if d["engaged"] not in ("0", "1"):
                    raise ValueError(f"engaged must be 0 or 1, got {d['engaged']!r}")
                row["engaged"] = d["engaged"] == "1"
                for k in CSV_COLUMNS:
                    if k not in ("stamp_ns", "engaged"):
                        v = float(d[k])
                        if not math.isfinite(v):
                            raise ValueError(f"{k} is not finite ({d[k]!r})")
                        row[k] = v
            except ValueError as e:
                fail.add(f"{path}:{lineno}: {e}", kind="csv-parse")
                continue
            rows.append(row)
    if not rows:
        fail.add(f"{path}: no usable data rows")
    for a, b in zip(rows, rows[1:]):
        if b["stamp_ns"] <= a["stamp_ns"]:
            fail.add(f"{path}:{b['line']}: stamp_ns {b['stamp_ns']} not after previous "
                     f"{a['stamp_ns']}", kind="csv-order")
    return rows


# --------------------------------------------------------------------------------------------
# 5. Exact comparison


def check_header(fail, who, topic, k, msg, log_time, frame, row):
    where = f"[{who}] {topic} #{k}"
    check_time(fail, where, msg.header.stamp)
    st = stamp_ns(msg.header.stamp)
    if st != log_time:
        fail.add(f"{where}: log_time {log_time} != header stamp {st}", kind=f"logtime {who} {topic}")
    if row is not None and st != row["stamp_ns"]:
        fail.add(f"{where}: header stamp {st} != CSV stamp_ns {row['stamp_ns']} (line "
                 f"{row['line']})", kind=f"stamp {who} {topic}")
    if frame is not None and msg.header.frame_id != frame:
        fail.add(f"{where}: frame_id {msg.header.frame_id!r}, expected {frame!r}",
                 kind=f"frame {who} {topic}")


def eq(fail, who, topic, k, field, got, row, col):
    exp = row[col]
    if isinstance(exp, bool):
        ok = isinstance(got, (bool,)) or type(got).__name__ == "bool_"
        ok = ok and bool(got) == exp
    else:
        ok = float(got) == exp
    if not ok:
        fail.add(f"[{who}] {topic} #{k}: {field} = {got!r} != CSV {col} = {exp!r} "
                 f"(line {row['line']})", kind=f"value {who} {topic} {field}")


# the bus attitude (x, y, z, w) of each sample's odometry, by log time: the DEM's
# six-degree-of-freedom bags give the wrench (head frame, the bus's axes), the IMU (bus
# frame) and odometry's twist (child frame) as vectors in the bus frame; their vertical
# components, turned by the attitude, are the CSV's. An upright bus (the reduced-order
# model, identity) is compared with ==; a turned one to 1e-12 of the vector's size
ATTITUDE = {}


def vertical(q, v):
    """The z component of rotation q (x, y, z, w) applied to v; v.z itself for the identity."""
    x, y, z, w = q
    if (x, y, z, w) == (0.0, 0.0, 0.0, 1.0):
        return v.z
    # third row of the rotation matrix
    return (2 * (x * z - y * w)) * v.x + (2 * (y * z + x * w)) * v.y + (1 - 2 * (x * x + y * y)) * v.z


def eq_turned(fail, who, topic, k, field, q, v, row, col):
    got = vertical(q, v)
    if q == (0.0, 0.0, 0.0, 1.0):
        return eq(fail, who, topic, k, field, got, row, col)
    size = math.sqrt(v.x * v.x + v.y * v.y + v.z * v.z)
    if abs(got - row[col]) > 1e-12 * (1.0 + size):
        fail.add(f"[{who}] {topic} #{k}: {field} turned upright = {got!r} != CSV {col} = "
                 f"{row[col]!r} (line {row['line']})", kind=f"value {who} {topic} {field}")


def _chk_wrench(fail, who, t, k, lt, m, row):
    check_header(fail, who, t, k, m, lt, "tagsam_head", row)
    if row:
        q = ATTITUDE.get((who, lt), (0.0, 0.0, 0.0, 1.0))
        eq_turned(fail, who, t, k, "wrench.force", q, m.wrench.force, row, "force_z_n")


def _chk_arm_state(fail, who, t, k, lt, m, row):
    check_header(fail, who, t, k, m, lt, None, row)
    if row:
        eq(fail, who, t, k, "compression_m", m.compression_m, row, "compression_m")
        eq(fail, who, t, k, "spring_force_n", m.spring_force_n, row, "spring_force_n")
        eq(fail, who, t, k, "engaged", m.engaged, row, "engaged")


def _chk_odom(fail, who, t, k, lt, m, row):
    check_header(fail, who, t, k, m, lt, "surface", row)
    if m.child_frame_id != "spacecraft_bus":
        fail.add(f"[{who}] {t} #{k}: child_frame_id {m.child_frame_id!r}, expected 'spacecraft_bus'",
                 kind=f"child {who}")
    if row:
        eq(fail, who, t, k, "pose.pose.position.z", m.pose.pose.position.z, row, "bus_z_m")
        o = m.pose.pose.orientation
        eq_turned(fail, who, t, k, "twist.twist.linear", (o.x, o.y, o.z, o.w), m.twist.twist.linear,
                  row, "bus_vz_mps")


def _chk_imu(fail, who, t, k, lt, m, row):
    check_header(fail, who, t, k, m, lt, "spacecraft_bus", row)
    if row:
        q = ATTITUDE.get((who, lt), (0.0, 0.0, 0.0, 1.0))
        eq_turned(fail, who, t, k, "linear_acceleration", q, m.linear_acceleration, row,
                  "bus_specific_force_z_mps2")


def _chk_clock(fail, who, t, k, lt, m, row):
    where = f"[{who}] {t} #{k}"
    check_time(fail, where, m.clock)
    st = stamp_ns(m.clock)
    if st != lt:
        fail.add(f"{where}: log_time {lt} != clock {st}", kind=f"logtime {who} {t}")
    if row and st != row["stamp_ns"]:
        fail.add(f"{where}: clock {st} != CSV stamp_ns {row['stamp_ns']} (line {row['line']})",
                 kind=f"stamp {who} {t}")


def _chk_joint_states(fail, who, t, k, lt, m, row):
    check_header(fail, who, t, k, m, lt, None, row)
    names = list(m.name)
    if names != ["tagsam_compression"]:
        fail.add(f"[{who}] {t} #{k}: name {names!r}, expected ['tagsam_compression']",
                 kind=f"jsname {who}")
    sizes = {a: len(getattr(m, a)) for a in ("position", "velocity", "effort")}
    for a, n in sizes.items():
        if n != 1:
            fail.add(f"[{who}] {t} #{k}: {a} has {n} entries, expected 1", kind=f"jslen {who} {a}")
    if row and all(sizes.values()):
        eq(fail, who, t, k, "position[0]", m.position[0], row, "compression_m")
        eq(fail, who, t, k, "velocity[0]", m.velocity[0], row, "compression_rate_mps")
        eq(fail, who, t, k, "effort[0]", m.effort[0], row, "spring_force_n")


def _chk_tf(fail, who, t, k, lt, m, row):
    where = f"[{who}] {t} #{k}"
    edges = [(x.header.frame_id, x.child_frame_id) for x in m.transforms]
    if edges != [("surface", "spacecraft_bus"), ("tagsam_arm", "tagsam_head")]:
        fail.add(f"{where}: transforms {edges}, expected surface -> spacecraft_bus, "
                 f"tagsam_arm -> tagsam_head", kind=f"tfedges {who}")
        return
    for x in m.transforms:
        check_header(fail, who, t, k, x, lt, None, row)
    if row:
        eq(fail, who, t, k, "bus translation.z", m.transforms[0].transform.translation.z, row,
           "bus_z_m")
        # the head on the spring joint: its origin (z -1.0 below the arm) plus the compression
        # (to rounding: -1.0 + c is not exact)
        z = m.transforms[1].transform.translation.z
        if abs(z - (-1.0 + row["compression_m"])) > 1e-15:
            fail.add(f"{where}: head translation.z {z!r} != -1.0 + CSV compression_m "
                     f"{row['compression_m']!r} (line {row['line']})", kind=f"tfhead {who}")


CHECKERS = {
    "/tag/wrench": _chk_wrench,
    "/tag/arm_state": _chk_arm_state,
    "/spacecraft/odom": _chk_odom,
    "/spacecraft/imu": _chk_imu,
    "/clock": _chk_clock,
    "/joint_states": _chk_joint_states,
    "/tf": _chk_tf,
}
assert list(CHECKERS) == SAMPLED


def compare(fail, who, per_topic, types, rows):
    """Row k of the CSV against message k (log-time order) of every sampled topic."""
    n = len(rows)
    for lt, _pt, m in per_topic.get("/spacecraft/odom", []):
        o = m.pose.pose.orientation
        ATTITUDE[(who, lt)] = (o.x, o.y, o.z, o.w)
    for topic in SAMPLED:
        msgs = per_topic.get(topic, [])
        if len(msgs) != n:
            fail.add(f"[{who}] {topic}: {len(msgs)} messages, CSV has {n} rows")
        if types.get(topic, {EXPECTED_TYPES[topic]}) != {EXPECTED_TYPES[topic]}:
            continue  # wrong type, already reported; its fields would not match
        for k, (lt, _pt, msg) in enumerate(msgs):
            try:
                CHECKERS[topic](fail, who, topic, k, lt, msg, rows[k] if k < n else None)
            except Exception as e:  # a field missing or of the wrong shape
                fail.add(f"[{who}] {topic} #{k}: cannot read fields: {short(e)}",
                         kind=f"fields {who} {topic}")


def short(e, limit=300):
    s = f"{type(e).__name__}: {e}".replace("\n", " ")
    return s if len(s) <= limit else s[:limit] + " ..."


def check_singletons(fail, who, per_topic):
    for t in SINGLETONS:
        msgs = per_topic.get(t, [])
        if len(msgs) != 1:
            fail.add(f"[{who}] {t}: {len(msgs)} messages, expected exactly 1")
    rd = per_topic.get("/robot_description", [])
    if rd:
        data = getattr(rd[0][2], "data", None)
        if not isinstance(data, str):
            fail.add(f"[{who}] /robot_description: no string field 'data'")
        elif not (data.lstrip().startswith("<?xml") or "<robot" in data):
            fail.add(f"[{who}] /robot_description: data does not look like URDF "
                     f"(starts {data[:40]!r})")
    st = per_topic.get("/tf_static", [])
    if st:
        # the URDF's arm mount (osiris_rex.urdf: 0.5 m under the bus centre), stamped at 0
        edges = {(x.header.frame_id, x.child_frame_id): x for x in st[0][2].transforms}
        mount = edges.get(("spacecraft_bus", "tagsam_arm"))
        if mount is None:
            fail.add(f"[{who}] /tf_static: no spacecraft_bus -> tagsam_arm in {sorted(edges)}")
        elif (mount.transform.translation.z != -0.5 or mount.transform.rotation.w != 1.0
              or stamp_ns(mount.header.stamp) != 0):
            fail.add(f"[{who}] /tf_static: the arm mount is {mount.transform}, stamped "
                     f"{stamp_ns(mount.header.stamp)}; the URDF's is z -0.5, unrotated, at 0")


# --------------------------------------------------------------------------------------------


def main(argv=None):
    ap = argparse.ArgumentParser(
        description="CI verifier: a bag written by the twin decodes exactly with the Python "
                    "MCAP/ROS 2 readers (mcap + mcap-ros2-support, rosbags) and matches the "
                    "twin's CSV log.",
        epilog="Exit status: 0 all checks passed, 1 a check failed, 2 usage error.")
    ap.add_argument("bag", metavar="BAG", help="MCAP file written by the twin")
    ap.add_argument("csv", metavar="CSV", help="CSV written by `twin run --csv`")
    ap.add_argument("--summary", metavar="SUMMARY_JSON",
                    help="JSON printed by `twin run --json` (checks peak_force_n, "
                         "max_arm_compression_m)")
    args = ap.parse_args(argv)

    for p in [args.bag, args.csv] + ([args.summary] if args.summary else []):
        if not Path(p).is_file():
            ap.error(f"no such file: {p}")
    try:
        import mcap  # noqa: F401
        import mcap_ros2  # noqa: F401
        import rosbags  # noqa: F401
    except ImportError as e:
        print(f"check_bag: {e}; install tests/python/requirements.txt", file=sys.stderr)
        return 2

    fail = Failures()
    info = raw_pass(args.bag, fail)
    m_topics, m_types = decode_mcap_ros2(args.bag, fail)
    r_topics, r_types = decode_rosbags(args.bag, fail)

    # counts: raw records vs both decoders, on every topic
    all_topics = sorted(set(info["raw_counts"]) | set(m_topics) | set(r_topics))
    for t in all_topics if not info.get("aborted") else []:
        raw, a, b = info["raw_counts"].get(t, 0), len(m_topics.get(t, [])), len(r_topics.get(t, []))
        if not (raw == a == b):
            fail.add(f"{t}: message counts differ: raw records {raw}, mcap_ros2 {a}, rosbags {b}")

    # required topics and their types
    chan_types = defaultdict(set)
    for ch in info["channels"].values():
        s = info["schemas"].get(ch.schema_id)
        chan_types[ch.topic].add(s.name if s else None)
    for t, typ in EXPECTED_TYPES.items():
        if t not in chan_types:
            fail.add(f"required topic {t} ({typ}) missing from the bag")
            continue
        for who, tt in (("schema", chan_types), ("mcap_ros2", m_types), ("rosbags", r_types)):
            got = tt.get(t)
            if got is not None and got != {typ}:
                fail.add(f"[{who}] {t}: type {sorted(map(str, got))}, expected {typ}")

    before = len(fail.items)
    rows = read_csv(args.csv, fail)
    csv_ok = len(fail.items) == before
    if not csv_ok:
        fail.add(f"{args.csv} is unusable, so the row-by-row comparison was skipped")
    for who, per_topic, types in (("mcap_ros2", m_topics, m_types), ("rosbags", r_topics, r_types)):
        if per_topic:
            if csv_ok:
                compare(fail, who, per_topic, types, rows)
            check_singletons(fail, who, per_topic)

    try:
        forces = [m.wrench.force.z for _, _, m in m_topics.get("/tag/wrench", [])]
    except AttributeError:
        forces = []  # wrong type, already reported
    try:
        comps = [m.compression_m for _, _, m in m_topics.get("/tag/arm_state", [])]
    except AttributeError:
        comps = []
    peak = max(forces) if forces else None
    max_c = max(comps) if comps else None
    if args.summary:
        try:
            summary = json.loads(Path(args.summary).read_text())
        except ValueError as e:
            fail.add(f"{args.summary}: not valid JSON: {e}")
            summary = {}
        if not isinstance(summary, dict):
            fail.add(f"{args.summary}: expected a JSON object")
            summary = {}
        for key, val, what in (("peak_force_n", peak, "max /tag/wrench force.z"),
                               ("max_arm_compression_m", max_c, "max /tag/arm_state compression_m")):
            if key not in summary:
                fail.add(f"{args.summary}: key {key!r} missing")
            elif val is None:
                fail.add(f"{args.summary}: cannot check {key}: no messages for {what}")
            elif isinstance(summary[key], bool) or not isinstance(summary[key], (int, float)):
                fail.add(f"{args.summary}: {key} = {summary[key]!r} is not a number")
            else:
                # The summary is taken over every integration step, the bag at the output
                # rate: the bag's maximum can only be lower, and by little.
                # Force peaks can be impulses shorter than the output interval, so only
                # "never below" is checked for them; compression is smooth: within 2%.
                s = float(summary[key])
                upper = float("inf") if key == "peak_force_n" else val * 1.02 + 1e-12
                if not (val <= s <= upper):
                    fail.add(f"{args.summary}: {key} = {s!r} is not within [{val!r}, {upper!r}] "
                             f"(bag max of {what} = {val!r})")

    if fail:
        print(f"check_bag: FAILED: {args.bag}", file=sys.stderr)
        for msg in fail.items:
            print(f"  - {msg}", file=sys.stderr)
        for kind, n in fail.suppressed.items():
            print(f"  ... and {n} more like: {kind}", file=sys.stderr)
        return 1

    stamps = [r["stamp_ns"] for r in rows]
    extra = [t for t in all_topics if t not in EXPECTED_TYPES]
    print(f"check_bag: OK: {args.bag}")
    print(f"  library {info['library']!r}, profile ros2, {info['chunks']} chunks, CRCs valid")
    print(f"  {len(rows)} CSV rows, stamps {stamps[0]}..{stamps[-1]} ns; both decoders exact")
    print("  " + ", ".join(f"{t} {len(m_topics[t])}" for t in all_topics))
    if extra:
        print(f"  extra topics (not checked beyond decoding): {', '.join(extra)}")
    print(f"  peak force_z {peak!r} N, max compression {max_c!r} m"
          + (" (summary matches)" if args.summary else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
