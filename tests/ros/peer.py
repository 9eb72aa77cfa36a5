#!/usr/bin/env python3
"""A real DDS peer for `twin node`: Eclipse Cyclone DDS (PyPI `cyclonedds`), no ROS.

Run by tests/ros/interop.sh inside a private network namespace. Modes:

  peer.py test --domain D --rate HZ --out result.json
      subscribes /tag/wrench, /tag/arm_state, /clock, /spacecraft/odom and
      /spacecraft/imu, decodes them, and drives the node through /twin/reset and
      /tag/approach_cmd; asserts counts and effects; measures the publish rate,
      the real-time factor and the command-to-effect latency. Exit 1 on failure.
  peer.py flood --domain D --hz 10000 --seconds 5
      writes ApproachCommands at HZ for SECONDS (one in ten bad), then prints
      how many it wrote.
  peer.py estimates --domain D --truth-d D_KG_M3 --out result.json
      `twin estimate` beside `twin node`: the live estimates and the final one on
      /twin/regolith_estimate (at least 5 live, narrowing, the truth inside the final
      interval, a late reader gets the final).
  peer.py lockstep --domain D --rate HZ
      `twin node --paused`: /clock stands still; /twin/step 10 gives exactly 10 samples;
      bad requests are refused naming the field; /twin/run_until, /twin/set_running and
      the /twin/reset service do what they say.
  peer.py play-odom --domain D --bag BAG
      `twin replay BAG --play --clock`: the bag's odometry values arrive, /clock has its times.
  peer.py one-estimate --domain D
      join late and print the latched estimate (`twin replay --publish`) as JSON.
  peer.py check-bag BAG --report node.json
      the node's bag: every topic present, commands and resets recorded.

Types are IDL-equivalent dataclasses named as ROS 2 RMWs name them
(`pkg::msg::dds_::Type_`); QoS as the node offers (interop-notes B.2).
"""

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field

import cyclonedds.idl.types as t
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.internal import InvalidSample
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
class ArmState(IdlStruct, typename="twin_msgs::msg::dds_::ArmState_"):
    header: Header = field(default_factory=Header)
    compression_m: t.float64 = 0.0
    spring_force_n: t.float64 = 0.0
    engaged: bool = False


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time = field(default_factory=Time)


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: t.array[t.float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: t.array[t.float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header = field(default_factory=Header)
    orientation: Quaternion = field(default_factory=Quaternion)
    orientation_covariance: t.array[t.float64, 9] = field(default_factory=lambda: [0.0] * 9)
    angular_velocity: Vector3 = field(default_factory=Vector3)
    angular_velocity_covariance: t.array[t.float64, 9] = field(default_factory=lambda: [0.0] * 9)
    linear_acceleration: Vector3 = field(default_factory=Vector3)
    linear_acceleration_covariance: t.array[t.float64, 9] = field(default_factory=lambda: [0.0] * 9)


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: t.sequence[TransformStamped] = field(default_factory=list)


@dataclass
class ApproachCommand(IdlStruct, typename="twin_msgs::msg::dds_::ApproachCommand_"):
    header: Header = field(default_factory=Header)
    mode: t.uint8 = 0
    velocity_mps: Vector3 = field(default_factory=Vector3)
    force_n: Vector3 = field(default_factory=Vector3)


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


@dataclass
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: Time = field(default_factory=Time)
    level: t.uint8 = 0
    name: str = ""
    msg: str = ""
    file: str = ""
    function: str = ""
    line: t.uint32 = 0


@dataclass
class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
    name: str = ""
    offset: t.uint32 = 0
    datatype: t.uint8 = 0
    count: t.uint32 = 0


@dataclass
class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
    header: Header = field(default_factory=Header)
    height: t.uint32 = 0
    width: t.uint32 = 0
    fields: t.sequence[PointField] = field(default_factory=list)
    is_bigendian: bool = False
    point_step: t.uint32 = 0
    row_step: t.uint32 = 0
    data: t.sequence[t.uint8] = field(default_factory=list)
    is_dense: bool = False


@dataclass
class Empty(IdlStruct, typename="std_msgs::msg::dds_::Empty_"):
    structure_needs_at_least_one_member: t.uint8 = 0


@dataclass
class RegolithEstimate(IdlStruct, typename="twin_msgs::msg::dds_::RegolithEstimate_"):
    header: Header = field(default_factory=Header)
    packing_fraction_median: t.float64 = 0.0
    packing_fraction_lo: t.float64 = 0.0
    packing_fraction_hi: t.float64 = 0.0
    friction_angle_deg_median: t.float64 = 0.0
    friction_angle_deg_lo: t.float64 = 0.0
    friction_angle_deg_hi: t.float64 = 0.0
    cohesion_pa_median: t.float64 = 0.0
    cohesion_pa_lo: t.float64 = 0.0
    cohesion_pa_hi: t.float64 = 0.0
    regime: str = ""
    drag_product_kg_m3_median: t.float64 = 0.0
    drag_product_kg_m3_lo: t.float64 = 0.0
    drag_product_kg_m3_hi: t.float64 = 0.0
    packing_fraction_constraint: str = ""
    friction_angle_constraint: str = ""
    cohesion_constraint: str = ""
    drag_product_constraint: str = ""
    contact_time_s: t.float64 = 0.0
    p_cohesion_zero: t.float64 = 0.0
    converged: bool = False
    max_split_rhat: t.float64 = 0.0
    effective_samples: t.uint32 = 0
    is_final: bool = False
    latency_s: t.float64 = 0.0


@dataclass
class SetBool_Request(IdlStruct, typename="std_srvs::srv::dds_::SetBool_Request_"):
    data: bool = False


@dataclass
class SetBool_Response(IdlStruct, typename="std_srvs::srv::dds_::SetBool_Response_"):
    success: bool = False
    message: str = ""


@dataclass
class Trigger_Request(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Request_"):
    structure_needs_at_least_one_member: t.uint8 = 0


@dataclass
class Trigger_Response(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Response_"):
    success: bool = False
    message: str = ""


@dataclass
class Step_Request(IdlStruct, typename="twin_msgs::srv::dds_::Step_Request_"):
    samples: t.uint32 = 0


@dataclass
class Step_Response(IdlStruct, typename="twin_msgs::srv::dds_::Step_Response_"):
    success: bool = False
    message: str = ""
    stamp: Time = field(default_factory=Time)


@dataclass
class RunUntil_Request(IdlStruct, typename="twin_msgs::srv::dds_::RunUntil_Request_"):
    stamp: Time = field(default_factory=Time)


@dataclass
class RunUntil_Response(IdlStruct, typename="twin_msgs::srv::dds_::RunUntil_Response_"):
    success: bool = False
    message: str = ""
    stamp: Time = field(default_factory=Time)


MODE_VELOCITY, MODE_FORCE, MODE_COAST = 0, 1, 2

RELIABLE = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)
# a deep reader queue: at 1 kHz Python polls in bursts
RELIABLE_READER = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(2000),
)
LATCHED = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1),
)
ROSOUT_READER = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1000),
)
CLOCK_QOS = Qos(
    Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1)
)


class Failed(Exception):
    pass


def take(reader, n):
    """The data samples `reader` has (up to `n`): a writer that goes away
    (a player at the end of its bag) leaves an InvalidSample, which carries
    its instance's state and no message."""
    return [m for m in reader.take(N=n) if not isinstance(m, InvalidSample)]


def check(cond, msg):
    if not cond:
        raise Failed(msg)


def ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Peer:
    """Readers on the node's topics; `poll()` moves what arrived into lists of (wall, msg)."""

    def __init__(self, domain):
        self.dp = DomainParticipant(domain)
        self.readers = {}
        self.got = {}
        for name, ty, qos in [
            ("wrench", WrenchStamped, RELIABLE_READER),
            ("arm", ArmState, RELIABLE_READER),
            ("odom", Odometry, RELIABLE_READER),
            ("imu", Imu, RELIABLE_READER),
            ("clock", Clock, CLOCK_QOS),
            ("description", String, LATCHED),
            ("tf", TFMessage, RELIABLE_READER),
            ("rosout", Log, ROSOUT_READER),
        ]:
            topic = {
                "wrench": "rt/tag/wrench",
                "arm": "rt/tag/arm_state",
                "odom": "rt/spacecraft/odom",
                "imu": "rt/spacecraft/imu",
                "clock": "rt/clock",
                "description": "rt/robot_description",
                "tf": "rt/tf",
                "rosout": "rt/rosout",
            }[name]
            self.readers[name] = DataReader(self.dp, Topic(self.dp, topic, ty, qos=qos), qos=qos)
            self.got[name] = []
        self.cmd = DataWriter(
            self.dp, Topic(self.dp, "rt/tag/approach_cmd", ApproachCommand, qos=RELIABLE), qos=RELIABLE
        )
        self.reset = DataWriter(
            self.dp, Topic(self.dp, "rt/twin/reset", Empty, qos=RELIABLE), qos=RELIABLE
        )
        self.cmd_vel = DataWriter(
            self.dp, Topic(self.dp, "rt/spacecraft/cmd_vel", TwistStamped, qos=RELIABLE), qos=RELIABLE
        )
        self.cmd_thrust = DataWriter(
            self.dp, Topic(self.dp, "rt/spacecraft/cmd_thrust", WrenchStamped, qos=RELIABLE), qos=RELIABLE
        )

    def poll(self):
        now = time.monotonic()
        n = 0
        for name, r in self.readers.items():
            for m in take(r, 5000):
                self.got[name].append((now, m))
                n += 1
        return n

    def wait(self, what, cond, timeout):
        """Poll until cond() is true; fail naming `what` after `timeout` s."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.poll()
            v = cond()
            if v:
                return v
            time.sleep(0.0002)
        raise Failed(f"timed out after {timeout} s waiting for {what}")

    def send(self, mode, vz=0.0, fz=0.0, vx=0.0):
        self.cmd.write(
            ApproachCommand(
                mode=mode, velocity_mps=Vector3(x=vx, z=vz), force_n=Vector3(z=fz)
            )
        )
        return time.monotonic()


def check_tf(p):
    """/tf_static reaches a late-joining reader; composing /tf gives the head height that
    odometry and the arm state imply; every frame_id seen is a frame of the tree."""
    # a reader made now, long after the node published /tf_static: only transient local delivers it
    late = DataReader(p.dp, Topic(p.dp, "rt/tf_static", TFMessage, qos=LATCHED), qos=LATCHED)
    got = []
    p.wait("/tf_static for a late joiner (transient local)", lambda: got.extend(take(late, 10)) or got, 5)
    p.got["tf_static"] = [(time.monotonic(), m) for m in got]
    p.wait("/tf", lambda: len(p.got["tf"]) >= 50, 5)
    st = p.got["tf_static"][0][1].transforms
    edges = {(x.header.frame_id, x.child_frame_id): x.transform for x in st}
    check(("spacecraft_bus", "tagsam_arm") in edges, f"/tf_static lacks the arm mount: {list(edges)}")
    tree = {"surface"} | {a for a, _ in edges} | {b for _, b in edges}
    for _, m in p.got["tf"]:
        for x in m.transforms:
            tree |= {x.header.frame_id, x.child_frame_id}
    check(tree == {"surface", "spacecraft_bus", "tagsam_arm", "tagsam_head"}, f"tf frames: {sorted(tree)}")
    seen = {m.header.frame_id for k in ("wrench", "arm", "odom", "imu") for _, m in p.got[k]}
    seen |= {m.child_frame_id for _, m in p.got["odom"]}
    check(seen <= tree, f"frame_ids outside the tf tree: {sorted(seen - tree)}")
    odom = {ns(m.header.stamp): m for _, m in p.got["odom"]}
    arm = {ns(m.header.stamp): m for _, m in p.got["arm"]}
    mount = edges[("spacecraft_bus", "tagsam_arm")].translation.z
    n = 0
    for _, m in p.got["tf"]:
        t0 = ns(m.transforms[0].header.stamp)
        if t0 not in odom or t0 not in arm:
            continue
        d = {(x.header.frame_id, x.child_frame_id): x.transform for x in m.transforms}
        z = d[("surface", "spacecraft_bus")].translation.z + mount + d[("tagsam_arm", "tagsam_head")].translation.z
        # the arm mount from /tf_static, the arm's 1.0 m from the URDF (osiris_rex.urdf)
        want = odom[t0].pose.pose.position.z + mount - 1.0 + arm[t0].compression_m
        check(abs(z - want) <= 1e-9, f"tf head height {z} against odometry and arm state {want} at {t0}")
        n += 1
    check(n >= 20, f"only {n} /tf messages matched odometry and arm state by stamp")


def discovery(args):
    """Print {topic: [types]} of every rt/ endpoint discovery reports, as JSON. The built-in
    topics need cyclonedds' BuiltinDataReader (a plain DataReader on them crashes in take():
    realloc(): invalid old size), in a participant of its own."""
    from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsPublication,
                                    BuiltinTopicDcpsSubscription)

    dp = DomainParticipant(args.domain)
    readers = [BuiltinDataReader(dp, t) for t in (BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription)]
    types, ends = {}, 0
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        for r in readers:
            for x in take(r, 1000):
                ends += 1
                if x.topic_name.startswith("rt/"):
                    types.setdefault(x.topic_name, set()).add(x.type_name)
        time.sleep(0.05)
    print(json.dumps({"endpoints": ends, "types": {t: sorted(v) for t, v in sorted(types.items())}}))


def check_one_type_per_topic(p, domain):
    """Every rt/ topic has one type among all the endpoints discovery reports (the node's and
    this peer's): rt/clock only rosgraph_msgs/Clock (ros2-client's Spinner would add a
    builtin_interfaces/Time reader)."""
    d = subprocess.Popen([sys.executable, __file__, "discovery", "--domain", str(domain)],
                         stdout=subprocess.PIPE, text=True)
    while d.poll() is None:
        p.poll()  # keep draining the node's topics meanwhile
        time.sleep(0.01)
    out, _ = d.communicate()
    check(d.returncode == 0, f"the discovery reader exited {d.returncode}")
    rep = json.loads(out)
    types = rep["types"]
    check("rt/tf" in types and "rt/tag/approach_cmd" in types, f"discovery saw too little: {sorted(types)}")
    check(types.get("rt/clock") == ["rosgraph_msgs::msg::dds_::Clock_"], f"rt/clock types: {types.get('rt/clock')}")
    multi = {t: v for t, v in types.items() if len(v) > 1}
    check(not multi, f"topics with more than one type: {multi}")
    return {"endpoints": rep["endpoints"], "topics": len(types)}


def test(args):
    p = Peer(args.domain)
    rate = args.rate
    res = {}

    # 1. the node's topics arrive and decode
    p.wait("200 /tag/wrench messages", lambda: len(p.got["wrench"]) >= 200, 30)
    p.wait("/tag/arm_state and /clock", lambda: len(p.got["arm"]) >= 100 and len(p.got["clock"]) >= 50, 10)
    # published once when the node started, before this reader matched: transient local delivers it
    p.wait("/robot_description (transient local)", lambda: p.got["description"], 5)
    check(len(p.got["description"]) == 1 and "<robot" in p.got["description"][0][1].data
          and "tagsam_compression" in p.got["description"][0][1].data, "/robot_description is not the URDF")
    w = [m for _, m in p.got["wrench"]]
    check(all(m.header.frame_id == "tagsam_head" for m in w), "wrench frame_id is not tagsam_head")
    st = [ns(m.header.stamp) for m in w]
    check(all(b > a for a, b in zip(st, st[1:])), "wrench stamps not strictly increasing")
    gaps = {b - a for a, b in zip(st, st[1:])}
    check(gaps == {round(1e9 / rate)}, f"wrench stamps not every {1e3 / rate} ms: {sorted(gaps)[:5]}")
    a = [m for _, m in p.got["arm"]]
    check(all(m.header.frame_id == "tagsam_head" and m.compression_m >= 0.0 for m in a), "arm_state fields")
    check_tf(p)
    res["discovery"] = check_one_type_per_topic(p, args.domain)
    ck = [ns(m.clock) for _, m in p.got["clock"]]
    check(all(b > a for a, b in zip(ck, ck[1:])), "/clock not increasing")
    p.wait("the node's /tag/approach_cmd and /twin/reset readers to match",
           lambda: p.cmd.get_matched_subscriptions() and p.reset.get_matched_subscriptions(), 5)
    time.sleep(0.3)  # interop-notes B.4.1: let both sides finish matching

    # 2. reset: the touchdown restarts (bus back up at the start height), the clock goes on
    p.poll()
    z_before = p.got["odom"][-1][1].pose.pose.position.z
    clock_before = ns(p.got["clock"][-1][1].clock)
    n_odom = len(p.got["odom"])
    p.reset.write(Empty())
    first_reset = p.wait("the reset to lift the bus back to its start height",
                         lambda: next((m for _, m in p.got["odom"][n_odom:]
                                       if m.pose.pose.position.z > z_before + 0.01), None), 5)
    reset_ns = ns(first_reset.header.stamp)
    check(ns(p.got["clock"][-1][1].clock) > clock_before, "/clock went backwards at the reset")

    # 3. contact after the reset (by stamp: each topic's queue is drained at its own moment,
    #    so wrench samples from before the reset may still arrive), then a velocity command
    def contact():
        return next((ns(m.header.stamp) for _, m in p.got["wrench"]
                     if ns(m.header.stamp) > reset_ns and m.wrench.force.z > 0), None)

    contact_ns = p.wait("contact (wrench force > 0) after the reset", contact, 10)
    time.sleep(0.3)
    p.poll()
    vz_before = p.got["odom"][-1][1].twist.twist.linear.z
    f_before = p.got["wrench"][-1][1].wrench.force.z
    check(vz_before < -0.05, f"bus should be descending before the command: vz {vz_before}")
    check(f_before > 0.0, f"head should be pushed by the regolith before the command: {f_before} N")
    n_o, n_w = len(p.got["odom"]), len(p.got["wrench"])
    p.send(MODE_VELOCITY, vz=0.1, vx=0.02)  # lateral part ignored, with a warning
    up = p.wait("/spacecraft/odom to show the commanded climb (vz >= 0.05 m/s)",
                lambda: next((m for _, m in p.got["odom"][n_o:] if m.twist.twist.linear.z >= 0.05), None), 15)
    first_up = next(m for _, m in p.got["odom"][n_o:] if m.twist.twist.linear.z > 0)
    check(ns(first_up.header.stamp) < contact_ns + 5.9e9,
          "the climb began no earlier than the scheduled back-away: the command had no effect")
    p.wait("the wrench to drop to 0 (head lifted out of the regolith's push) for 50 samples",
           lambda: len(p.got["wrench"]) - n_w > 50 and all(m.wrench.force.z == 0.0 for _, m in p.got["wrench"][-50:]), 10)
    res["velocity_step"] = {
        "vz_before_mps": vz_before, "force_before_n": f_before,
        "vz_after_mps": up.twist.twist.linear.z,
        "climb_started_after_contact_s": (ns(first_up.header.stamp) - contact_ns) * 1e-9,
    }

    # 4. command-to-effect latency: thrust steps in force mode, seen in /spacecraft/imu
    #    (specific force = thrust / mass while the head is free of the ground)
    p.send(MODE_FORCE, fz=20.0)
    time.sleep(0.3)
    p.poll()
    v20 = p.got["imu"][-1][1].linear_acceleration.z
    check(v20 > 0, f"imu specific force {v20} under 20 N thrust")
    mass = 20.0 / v20
    lat = []
    for i in range(args.latency_samples):
        f = 40.0 if i % 2 == 0 else 20.0
        expect, prev = f / mass, (60.0 - f) / mass
        n_i = len(p.got["imu"])
        t_send = p.send(MODE_FORCE, fz=f)

        def seen():
            for wall, m in p.got["imu"][n_i:]:
                if abs(m.linear_acceleration.z - expect) < 0.25 * abs(expect - prev):
                    return wall
            return None

        t_seen = p.wait(f"thrust step {i} in /spacecraft/imu", seen, 5)
        lat.append(t_seen - t_send)
        time.sleep(0.01)
    lat.sort()
    res["latency_ms"] = {
        "n": len(lat), "median": 1e3 * statistics.median(lat),
        "p99": 1e3 * lat[min(len(lat) - 1, math.ceil(0.99 * len(lat)) - 1)], "max": 1e3 * lat[-1],
    }
    # 4b. the standard commands: a WrenchStamped thrust shows in the IMU, a TwistStamped
    #     velocity hold in odometry
    p.wait("the node's /spacecraft/cmd_vel and /spacecraft/cmd_thrust readers to match",
           lambda: p.cmd_vel.get_matched_subscriptions() and p.cmd_thrust.get_matched_subscriptions(), 5)
    n_i = len(p.got["imu"])
    p.cmd_thrust.write(WrenchStamped(wrench=Wrench(force=Vector3(z=30.0))))
    a30 = p.wait("a WrenchStamped 30 N thrust in /spacecraft/imu",
                 lambda: next((m.linear_acceleration.z for _, m in p.got["imu"][n_i:]
                               if abs(m.linear_acceleration.z - 30.0 / mass) < 0.05 * 30.0 / mass), None), 5)
    n_o = len(p.got["odom"])
    p.cmd_vel.write(TwistStamped(twist=Twist(linear=Vector3(z=0.25))))
    v25 = p.wait("a TwistStamped 0.25 m/s velocity hold in /spacecraft/odom",
                 lambda: next((m.twist.twist.linear.z for _, m in p.got["odom"][n_o:]
                               if abs(m.twist.twist.linear.z - 0.25) < 0.01), None), 15)
    res["standard_commands"] = {"thrust_30n_specific_force_mps2": a30, "velocity_hold_mps": v25}
    p.send(MODE_COAST)

    # 5. bad commands: rejected, the node keeps publishing
    for c in [ApproachCommand(mode=MODE_VELOCITY, velocity_mps=Vector3(z=float("nan"))),
              ApproachCommand(mode=7),
              ApproachCommand(mode=MODE_FORCE, force_n=Vector3(z=1e9)),
              ApproachCommand(mode=MODE_FORCE, force_n=Vector3(x=float("inf")))]:
        p.cmd.write(c)
    p.cmd_vel.write(TwistStamped(twist=Twist(linear=Vector3(z=float("nan")))))
    p.cmd_thrust.write(WrenchStamped(wrench=Wrench(force=Vector3(z=1e9))))
    n_w = len(p.got["wrench"])
    p.wait("wrench to keep flowing after bad commands", lambda: len(p.got["wrench"]) - n_w >= rate // 2, 5)

    # 6. steady publishing: rate and real-time factor over a quiet window
    for r in p.readers.values():
        r.take(N=100000)
    for k in p.got:
        p.got[k] = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < args.window:
        p.poll()
        time.sleep(0.001)
    res["steady"] = st = window_stats(p, rate, time.monotonic() - t0)
    check(st["wrench_missing_in_sequence"] == 0, f"reliable /tag/wrench lost samples: {st}")
    if args.rtf > 0:
        # the node must keep up: rate and simulated time against the peer's own clock
        check(st["wrench_rate_hz"] >= 0.9 * rate * args.rtf, f"publishing fell behind {rate} Hz: {st}")
        check(abs(st["real_time_factor"] / args.rtf - 1) < 0.05, f"real-time factor off: {st}")

    # 7. flood: 10 kHz of commands for 5 s from a second participant; the node must keep publishing
    for k in p.got:
        p.got[k] = []
    flood = subprocess.Popen([sys.executable, __file__, "flood", "--domain", str(args.domain),
                              "--hz", str(args.flood_hz), "--seconds", str(args.flood_seconds)],
                             stdout=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while flood.poll() is None and time.monotonic() - t0 < args.flood_seconds + 30:
        p.poll()
        time.sleep(0.001)
    check(flood.poll() is not None, "flood writer did not finish")
    out, _ = flood.communicate(timeout=10)
    check(flood.returncode == 0, f"flood writer failed ({flood.returncode})")
    res["flood"] = json.loads(out)
    res["flood"]["during"] = window_stats(p, rate, time.monotonic() - t0)
    check(res["flood"]["during"]["wrench"] >= 0.5 * rate * args.flood_seconds,
          f"publishing collapsed during the flood: {res['flood']['during']}")
    n_w = len(p.got["wrench"])
    p.wait("wrench after the flood", lambda: len(p.got["wrench"]) - n_w >= rate // 2, 5)

    # 7. the node's log on /rosout: its warnings about the flood's bad commands among them
    logs = [m for _, m in p.got["rosout"]]
    check(logs and all(m.name == "tag.touchdown_twin" and m.level in (10, 20, 30, 40, 50) for m in logs),
          f"/rosout: {len(logs)} records, names {sorted({m.name for m in logs})}")
    warned = [m for m in logs if m.level == 30 and "/tag/approach_cmd" in m.msg and "is" in m.msg]
    check(warned, f"/rosout: no warning about a rejected command among {len(logs)} records")
    res["rosout"] = {"records": len(logs), "warnings": len(warned), "example": warned[0].msg[:120],
                     "file": warned[0].file}

    print(json.dumps(res, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(res, f, indent=1)


def window_stats(p, rate, wall):
    w = p.got["wrench"]
    st = [ns(m.header.stamp) for _, m in w]
    missing = sum(round((b - a) * rate / 1e9) - 1 for a, b in zip(st, st[1:]))
    ck = [ns(m.clock) for _, m in p.got["clock"]]
    sim = (ck[-1] - ck[0]) * 1e-9 if len(ck) > 1 else 0.0
    span = (p.got["clock"][-1][0] - p.got["clock"][0][0]) if len(ck) > 1 else 0.0
    return {
        "wall_s": wall, "wrench": len(w), "arm": len(p.got["arm"]), "odom": len(p.got["odom"]),
        "imu": len(p.got["imu"]), "clock": len(ck),
        "wrench_rate_hz": len(w) / wall, "wrench_missing_in_sequence": missing,
        "real_time_factor": sim / span if span > 0 else 0.0,
    }


def flood(args):
    dp = DomainParticipant(args.domain)
    w = DataWriter(dp, Topic(dp, "rt/tag/approach_cmd", ApproachCommand, qos=RELIABLE), qos=RELIABLE)
    end = time.monotonic() + 10
    while not w.get_matched_subscriptions():
        if time.monotonic() > end:
            print("flood: the node's reader never matched", file=sys.stderr)
            sys.exit(1)
        time.sleep(0.01)
    time.sleep(0.3)
    good = ApproachCommand(mode=MODE_VELOCITY, velocity_mps=Vector3(z=0.1))
    bad = ApproachCommand(mode=9)
    period = 1.0 / args.hz
    n = int(args.hz * args.seconds)
    t0 = time.monotonic()
    bads = 0
    for i in range(n):
        due = t0 + i * period
        while time.monotonic() < due:
            pass
        if i % 10 == 9:
            w.write(bad)
            bads += 1
        else:
            w.write(good)
    wall = time.monotonic() - t0
    print(json.dumps({"sent": n, "bad": bads, "wall_s": wall, "hz": n / wall}))


def check_bag(args):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rep = json.load(open(args.report))
    counts, cmds, stamps = {}, [], []
    with open(args.bag, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        check(r.get_header().profile == "ros2", "bag profile")
        for schema, ch, m, msg in r.iter_decoded_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
            if ch.topic == "/tag/approach_cmd":
                check(schema.name == "twin_msgs/msg/ApproachCommand", schema.name)
                cmds.append(msg)
            if ch.topic == "/clock":
                stamps.append(m.log_time)
    check(counts.get("/tf_static") == 1, f"/tf_static: {counts.get('/tf_static')} in the bag")
    for t in ["/tag/wrench", "/tag/arm_state", "/joint_states", "/spacecraft/odom", "/spacecraft/imu", "/clock", "/tf"]:
        check(counts.get(t) == rep["samples"], f"{t}: {counts.get(t)} in the bag, {rep['samples']} published")
    check(all(b > a for a, b in zip(stamps, stamps[1:])), "bag /clock log times not increasing across the reset")
    recorded = sum(counts.get(t, 0) for t in ["/tag/approach_cmd", "/spacecraft/cmd_vel", "/spacecraft/cmd_thrust"])
    check(recorded == rep["commands_applied"],
          f"commands: {recorded} in the bag, {rep['commands_applied']} applied")
    check(counts.get("/spacecraft/cmd_vel", 0) >= 1 and counts.get("/spacecraft/cmd_thrust", 0) >= 1,
          "the TwistStamped and WrenchStamped commands are not in the bag")
    check(rep["commands_applied"] <= rep["commands_accepted"] - rep["commands_dropped"], "applied > accepted")
    check(counts.get("/twin/reset") == rep["resets"] == 1, f"/twin/reset: {counts.get('/twin/reset')}")
    check(any(c.mode == MODE_VELOCITY and c.velocity_mps.z == 0.1 for c in cmds), "the velocity command")
    check(all(math.isfinite(c.velocity_mps.z) and c.mode <= 2 for c in cmds), "a rejected command was recorded")
    print(json.dumps({"bag": args.bag, "counts": counts}))


ESTIMATE_READER = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(100),
)
# what a ROS 2 subscriber with transient local, depth 1 asks for
LATE_READER = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1),
)
REGIMES = {"loose", "dense-frictional", "cohesive"}
CONSTRAINTS = {"constrained", "weakly constrained", "not constrained", "upper bound only"}


def estimate_dict(m):
    import dataclasses
    return {f.name: (ns(m.header.stamp) if f.name == "header" else getattr(m, f.name))
            for f in dataclasses.fields(m)}


def estimates(args):
    """`twin estimate` beside `twin node`: read /twin/regolith_estimate until the final
    estimate; check the live ticks and the final; a late reader gets the final (transient
    local); one type on the topic."""
    dp = DomainParticipant(args.domain)
    topic = Topic(dp, "rt/twin/regolith_estimate", RegolithEstimate, qos=LATCHED)
    r = DataReader(dp, topic, qos=ESTIMATE_READER)
    got, end = [], time.monotonic() + args.timeout
    while time.monotonic() < end and not any(m.is_final for m in got):
        got += take(r, 100)
        time.sleep(0.02)
    check(got, "no estimate on /twin/regolith_estimate")
    check(got[-1].is_final, f"no final estimate within {args.timeout} s ({len(got)} live)")
    live, final = got[:-1], got[-1]
    check(not any(m.is_final for m in live), "a final estimate before the last message")
    check(len(live) >= 5, f"{len(live)} live estimates, expected at least 5")
    st = [ns(m.header.stamp) for m in got]
    # live ticks on ever more data; the final may use the same data as the last tick
    check(all(b > a for a, b in zip(st[:-1], st[1:-1])) and st[-1] >= st[-2],
          f"estimate stamps not increasing: {st}")
    for m in got:
        check(m.header.frame_id == "surface", f"frame_id {m.header.frame_id!r}")
        check(m.regime in REGIMES, f"regime {m.regime!r}")
        for c in (m.packing_fraction_constraint, m.friction_angle_constraint, m.cohesion_constraint,
                  m.drag_product_constraint):
            check(c in CONSTRAINTS, f"constraint {c!r}")
        for q in ("packing_fraction", "friction_angle_deg", "cohesion_pa", "drag_product_kg_m3"):
            lo, med, hi = (getattr(m, f"{q}_{k}") for k in ("lo", "median", "hi"))
            check(all(math.isfinite(x) for x in (lo, med, hi)) and lo <= med <= hi,
                  f"{q}: {lo} {med} {hi}")
        check(m.max_split_rhat >= 1.0 and m.effective_samples > 0, "diagnostics")
        check(m.latency_s >= 0.0, "latency")
    first_w = live[0].drag_product_kg_m3_hi - live[0].drag_product_kg_m3_lo
    final_w = final.drag_product_kg_m3_hi - final.drag_product_kg_m3_lo
    check(final_w < first_w, f"the D interval did not narrow: first {first_w:.1f}, final {final_w:.1f} kg/m^3")
    d = args.truth_d
    check(final.drag_product_kg_m3_lo <= d <= final.drag_product_kg_m3_hi,
          f"true D {d:.1f} outside the final interval [{final.drag_product_kg_m3_lo:.1f}, {final.drag_product_kg_m3_hi:.1f}]")
    lat = sorted(m.latency_s for m in live)
    # the ~1 s a live tick aims at depends on the machine's load (a timed figure, quoted in
    # the README from this test's report); here only that the ticks keep up at all
    check(statistics.median(lat) <= 2.0, f"median live latency {statistics.median(lat):.2f} s > 2 s")
    # a reader that joins after the final gets it (transient local, keep last 1). RustDDS 0.15
    # trims a writer's history to its depth only at a write, and then only the changes every
    # matched reader has acknowledged (rtps/writer.rs, remove_all_acked_changes_but_keep_depth),
    # so a reader joining after the last write may be sent several of the live estimates before
    # the final: as many as were not yet acknowledged at the final's write, which under load
    # (the CI's 2 cores) has been 3. A ROS 2 subscriber with depth 1, as here, keeps the newest;
    # whatever it takes must be published estimates in order, ending with the final.
    late_dp = DomainParticipant(args.domain)
    late = DataReader(late_dp, Topic(late_dp, "rt/twin/regolith_estimate", RegolithEstimate, qos=LATCHED),
                      qos=LATE_READER)
    seen, end = [], time.monotonic() + 10
    while time.monotonic() < end and not any(m.is_final for m in seen):
        seen += take(late, 10)
        time.sleep(0.05)
    seen_st = [ns(m.header.stamp) for m in seen]
    check(seen and seen[-1].is_final and seen_st[-1] == st[-1]
          and all(s in st for s in seen_st) and seen_st == sorted(seen_st),
          f"a late reader got {len(seen)} estimates, not the final last: "
          f"{[(s, m.is_final) for s, m in zip(seen_st, seen)]}")
    d2 = subprocess.run([sys.executable, __file__, "discovery", "--domain", str(args.domain)],
                        capture_output=True, text=True, check=True)
    types = json.loads(d2.stdout)["types"].get("rt/twin/regolith_estimate")
    check(types == ["twin_msgs::msg::dds_::RegolithEstimate_"], f"rt/twin/regolith_estimate types: {types}")
    out = {"live": len(live), "late_reader_took": len(seen), "latency_s": {"median": statistics.median(lat), "max": lat[-1]},
           "first_d_width": first_w, "final_d_width": final_w, "truth_d": d,
           "estimates": [estimate_dict(m) for m in got]}
    if args.out:
        json.dump(out, open(args.out, "w"), indent=1)
    print(json.dumps({k: v for k, v in out.items() if k != "estimates"}))


def one_estimate(args):
    """Join late and print the latched estimate on /twin/regolith_estimate as JSON."""
    dp = DomainParticipant(args.domain)
    r = DataReader(dp, Topic(dp, "rt/twin/regolith_estimate", RegolithEstimate, qos=LATCHED),
                   qos=ESTIMATE_READER)
    got, end = [], time.monotonic() + args.timeout
    while time.monotonic() < end and not got:
        got = take(r, 10)
        time.sleep(0.05)
    check(got, f"no estimate on /twin/regolith_estimate within {args.timeout} s")
    print(json.dumps(estimate_dict(got[-1])))


def grains(args):
    """`twin node` on a DEM scenario: at least --clouds clouds on /dem/grains (PointCloud2 in
    `surface`, x y z radius speed as FLOAT32), --grains points each (0: as many as the first
    has), stamps the first sample at or after each multiple of 1/--hz, the bed's top at z = 0."""
    import struct
    dp = DomainParticipant(args.domain)
    r = DataReader(dp, Topic(dp, "rt/dem/grains", PointCloud2), qos=RELIABLE_READER)
    got, end = [], time.monotonic() + args.timeout
    while time.monotonic() < end and len(got) < args.clouds:
        got += take(r, 10)
        time.sleep(0.02)
    check(len(got) >= args.clouds, f"/dem/grains: {len(got)} clouds within {args.timeout} s")
    every = round(1e9 / args.hz)
    n = args.grains or got[0].width
    check(n >= 100, f"/dem/grains: {n} grains")
    stamps = [ns(m.header.stamp) for m in got]
    check(stamps == sorted(stamps), f"/dem/grains: stamps out of order {stamps}")
    for m in got:
        check(m.header.frame_id == "surface", f"/dem/grains frame {m.header.frame_id!r}")
        check((m.height, m.width, m.point_step, m.row_step) == (1, n, 20, 20 * n),
              f"/dem/grains layout {(m.height, m.width, m.point_step, m.row_step)}")
        check([(f.name, f.offset, f.datatype) for f in m.fields]
              == [(n, 4 * i, 7) for i, n in enumerate(["x", "y", "z", "radius", "speed"])],
              f"/dem/grains fields {m.fields}")
        check(len(m.data) == 20 * n, f"/dem/grains: {len(m.data)} bytes")
        p = [struct.unpack_from("<5f", bytes(m.data), 20 * k) for k in range(n)]
        top = max(q[2] + q[3] for q in p)
        check(abs(top) < 0.05, f"/dem/grains: bed top at z = {top} m, not at the surface's 0")
    gaps = sorted({b - a for a, b in zip(stamps, stamps[1:])})
    check(all(g >= every * 0.999 for g in gaps), f"/dem/grains: clouds closer than 1/hz: {gaps}")
    # each the first sample at or after a multiple of the period (samples are >= 10x faster)
    off = [s % every for s in stamps]
    check(all(o < every // 10 for o in off), f"/dem/grains: stamps off the period's multiples by {off} ns")
    print(json.dumps({"clouds": len(got), "grains": n, "first_ns": stamps[0], "last_ns": stamps[-1]}))


class Service:
    """A ROS 2 service client over plain DDS (the "enhanced" RPC mapping ROS 2's default
    middleware uses: rq/NAMERequest and rr/NAMEReply, no header in the payload). One call at a
    time, so any reply is the answer."""

    def __init__(self, dp, name, req_t, resp_t):
        self.name = name
        self.w = DataWriter(dp, Topic(dp, f"rq{name}Request", req_t, qos=RELIABLE), qos=RELIABLE)
        self.r = DataReader(dp, Topic(dp, f"rr{name}Reply", resp_t, qos=RELIABLE), qos=RELIABLE_READER)

    def ready(self):
        return self.w.get_matched_subscriptions() and self.r.get_matched_publications()

    def call(self, req, timeout=30):
        self.r.take(N=100)
        self.w.write(req)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            got = take(self.r, 10)
            if got:
                return got[-1]
            time.sleep(0.005)
        raise Failed(f"{self.name}: no reply within {timeout} s")


def lockstep(args):
    """`twin node --paused`: time moves only through the services."""
    p = Peer(args.domain)
    dt = round(1e9 / args.rate)
    sv = {
        "run": Service(p.dp, "/twin/set_running", SetBool_Request, SetBool_Response),
        "step": Service(p.dp, "/twin/step", Step_Request, Step_Response),
        "until": Service(p.dp, "/twin/run_until", RunUntil_Request, RunUntil_Response),
        "reset": Service(p.dp, "/twin/reset", Trigger_Request, Trigger_Response),
    }
    p.wait("the node's /clock and its four services", lambda: p.got["clock"] and all(x.ready() for x in sv.values()), 20)
    time.sleep(0.3)  # interop-notes B.4.1
    res = {}

    def quiet(seconds):
        """Poll for `seconds`: the clock's stamps seen and the odometry that arrived (what was
        in flight before is drained first: topics are not ordered against service replies)."""
        time.sleep(0.3)
        p.poll()
        for k in p.got:
            p.got[k] = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            p.poll()
            time.sleep(0.01)
        return {ns(m.clock) for _, m in p.got["clock"]}, len(p.got["odom"])

    # 1. paused from the start: /clock repeats one time, nothing else moves
    clocks, odom = quiet(2.0)
    check(len(clocks) == 1 and odom == 0, f"paused: /clock stamps {sorted(clocks)}, {odom} odometry messages in 2 s")
    t0 = clocks.pop()
    res["paused_clock_ns"] = t0

    # 2. step 10: exactly 10 new samples, 1/rate apart, the reply at the last
    for k in p.got:
        p.got[k] = []
    r = sv["step"].call(Step_Request(samples=10))
    check(r.success and ns(r.stamp) == t0 + 10 * dt, f"step 10: {r}")
    time.sleep(0.3)
    p.poll()
    st = [ns(m.header.stamp) for _, m in p.got["odom"]]
    check(st == [t0 + k * dt for k in range(1, 11)], f"step 10 gave odometry stamps {st}")
    res["step"] = {"reply": r.message, "stamps": len(st)}

    # 3. bad requests: refused naming the field, the node goes on
    r = sv["step"].call(Step_Request(samples=0))
    check(not r.success and "`samples` is 0" in r.message, f"step 0: {r}")
    r = sv["until"].call(RunUntil_Request(stamp=Time(sec=0, nanosec=0)))
    check(not r.success and "`stamp` is 0 s, not after the simulation time" in r.message, f"run_until 0: {r}")
    res["refused"] = [r.message]

    # 4. run_until half a second on: there and paused
    now = t0 + 10 * dt
    target = now + 500_000_000
    r = sv["until"].call(RunUntil_Request(stamp=Time(sec=target // 1_000_000_000, nanosec=target % 1_000_000_000)))
    check(r.success and ns(r.stamp) == target, f"run_until +0.5 s: {r}")
    clocks, odom = quiet(1.0)
    check(clocks <= {target} and odom == 0, f"after run_until: clock {sorted(clocks)}, {odom} odometry")

    # 5. run, then pause: the clock moves, then stands still again
    r = sv["run"].call(SetBool_Request(data=True))
    check(r.success and "running" in r.message, f"set_running true: {r}")
    clocks, odom = quiet(1.0)
    check(len(clocks) > 10 and odom > 10, f"running: {len(clocks)} clock stamps, {odom} odometry in 1 s")
    r = sv["run"].call(SetBool_Request(data=False))
    check(r.success and "paused" in r.message, f"set_running false: {r}")
    time.sleep(0.2)
    clocks, odom = quiet(1.0)
    check(len(clocks) == 1 and odom == 0, f"paused again: clock {sorted(clocks)}, {odom} odometry")
    res["running_1s_samples"] = odom

    # 6. reset by service: the next step starts the touchdown again from its start height
    p.poll()
    r = sv["reset"].call(Trigger_Request())
    check(r.success and "restarted" in r.message, f"reset: {r}")
    for k in p.got:
        p.got[k] = []
    r = sv["step"].call(Step_Request(samples=1))
    time.sleep(0.3)
    p.poll()
    z = [m.pose.pose.position.z for _, m in p.got["odom"]]
    check(r.success and len(z) == 1 and z[0] > 1.0, f"after reset, step 1: bus z {z}")
    res["after_reset_z_m"] = z[0]
    print(json.dumps(res))


def play_odom(args):
    """`twin replay BAG --play --clock`: the bag's odometry arrives with its values, and /clock
    carries the bag's times (read the bag with Foxglove's reader and compare)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    want = []
    with open(args.bag, "rb") as f:
        for _, ch, m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/spacecraft/odom"]):
            want.append((ns(msg.header.stamp), msg.pose.pose.position.z, msg.twist.twist.linear.z))
    p = Peer(args.domain)
    p.wait("the player's odometry", lambda: p.got["odom"], args.timeout)
    end = time.monotonic() + args.timeout
    while time.monotonic() < end and len(p.got["odom"]) < len(want):
        p.poll()
        time.sleep(0.01)
    got = [(ns(m.header.stamp), m.pose.pose.position.z, m.twist.twist.linear.z) for _, m in p.got["odom"]]
    if got != want:
        # which: the first ones (sent before the reader matched) or some in between (a
        # reliable writer's history overrun by a slow reader)
        have = {g[0] for g in got}
        missing = [k for k, w in enumerate(want) if w[0] not in have]
        wanted = set(want)
        differ = sum(1 for g in got if g not in wanted)
        check(False, f"odometry: {len(got)} received of {len(want)} in the bag; missing the bag's "
                     f"messages {missing[:10]} (of {len(want)}, counted from 0), {differ} received with other values")
    clocks = [ns(m.clock) for _, m in p.got["clock"]]
    stamps = {w[0] for w in want}
    check(len(clocks) > 10 and all(c in stamps for c in clocks) and clocks == sorted(clocks),
          f"/clock: {len(clocks)} messages, not the bag's times in order")
    print(json.dumps({"odometry": len(got), "clock": len(clocks)}))


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("test")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--rate", type=int, default=1000)
    a.add_argument("--rtf", type=float, default=1.0, help="the node's --real-time-factor")
    a.add_argument("--out")
    a.add_argument("--window", type=float, default=5.0)
    a.add_argument("--latency-samples", type=int, default=100)
    a.add_argument("--flood-hz", type=float, default=10000)
    a.add_argument("--flood-seconds", type=float, default=5)
    a = sub.add_parser("flood")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--hz", type=float, default=10000)
    a.add_argument("--seconds", type=float, default=5)
    a = sub.add_parser("discovery")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--seconds", type=float, default=2.0)
    a = sub.add_parser("estimates")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--truth-d", type=float, required=True, help="the true drag product, kg/m^3")
    a.add_argument("--timeout", type=float, default=60)
    a.add_argument("--out")
    a = sub.add_parser("lockstep")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--rate", type=int, default=100)
    a = sub.add_parser("play-odom")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--bag", required=True)
    a.add_argument("--timeout", type=float, default=40)
    a = sub.add_parser("one-estimate")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--timeout", type=float, default=30)
    a = sub.add_parser("grains")
    a.add_argument("--domain", type=int, required=True)
    a.add_argument("--grains", type=int, default=0, help="points a cloud (0: as the first says)")
    a.add_argument("--hz", type=float, required=True)
    a.add_argument("--clouds", type=int, default=3)
    a.add_argument("--timeout", type=float, default=60)
    a = sub.add_parser("check-bag")
    a.add_argument("bag")
    a.add_argument("--report", required=True)
    args = ap.parse_args()
    try:
        {"test": test, "flood": flood, "discovery": discovery, "check-bag": check_bag,
         "estimates": estimates, "one-estimate": one_estimate, "lockstep": lockstep,
         "play-odom": play_odom, "grains": grains}[args.cmd](args)
    except Failed as e:
        print(f"FAIL: {e}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
