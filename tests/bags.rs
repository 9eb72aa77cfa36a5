//! Bags: what the twin writes reads back exactly; bags from other tools
//! read; damaged bags give what was complete and say what was lost.

mod common;

use std::path::Path;
use twin::record::{read_bag, BagWriter};
use twin::scenario::Scenario;
use twin::session::{run, Collect, Observer, RunControl};

fn record(path: &Path) -> Vec<twin::telemetry::Sample> {
    let s = Scenario::default_embedded();
    let mut bag = BagWriter::create(path).unwrap();
    let mut col = Collect::default();
    {
        let mut obs: Vec<&mut dyn Observer> = vec![&mut bag, &mut col];
        run(&s, &mut obs, &RunControl::default()).unwrap();
    }
    drop(bag);
    col.0
}

#[test]
fn a_recorded_run_reads_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.mcap");
    let samples = record(&p);
    let d = read_bag(&p).unwrap();
    assert_eq!(d.profile, "ros2");
    assert!(d.library.starts_with("twin "), "{}", d.library);
    assert!(d.damage.is_none());
    assert_eq!(d.wrench.len(), samples.len());
    for (k, s) in samples.iter().enumerate() {
        assert_eq!(d.wrench[k], (s.stamp_ns as f64 * 1e-9, s.ground_force_n));
        assert_eq!(d.arm[k].compression_m, s.compression_m);
        assert_eq!(d.arm[k].spring_force_n, s.spring_force_n);
        assert_eq!(d.arm[k].engaged, s.engaged);
        assert_eq!(d.odom[k].1, s.bus_z_m);
        assert_eq!(d.odom[k].2, s.bus_vz_mps);
        assert_eq!(d.imu[k].1, s.bus_specific_force_z_mps2);
    }
    let topics: Vec<(&str, &str, u64)> = d
        .topics
        .iter()
        .map(|t| (t.topic.as_str(), t.msg_type.as_str(), t.count))
        .collect();
    let n = samples.len() as u64;
    for want in [
        ("/tag/wrench", "geometry_msgs/msg/WrenchStamped", n),
        ("/tag/arm_state", "twin_msgs/msg/ArmState", n),
        ("/joint_states", "sensor_msgs/msg/JointState", n),
        ("/spacecraft/odom", "nav_msgs/msg/Odometry", n),
        ("/spacecraft/imu", "sensor_msgs/msg/Imu", n),
        ("/clock", "rosgraph_msgs/msg/Clock", n),
        ("/robot_description", "std_msgs/msg/String", 1),
        ("/twin/scenario", "std_msgs/msg/String", 1),
        ("/tf", "tf2_msgs/msg/TFMessage", n),
        ("/tf_static", "tf2_msgs/msg/TFMessage", 1),
    ] {
        assert!(topics.contains(&want), "{want:?} not in {topics:?}");
    }
    assert_eq!(
        d.robot_description.as_deref(),
        Some(twin::lander::OSIRIS_REX_URDF)
    );
    let sc: serde_json::Value = serde_json::from_str(d.scenario.as_deref().unwrap()).unwrap();
    assert_eq!(sc["name"], "bennu-nightingale");
}

/// tests/fixtures/foreign_mcap_ros2.mcap was written by Foxglove's
/// mcap-ros2-support (tests/fixtures/make_foreign_bag.py), with a topic of an
/// unknown type the twin must skip.
#[test]
fn reads_a_bag_written_by_mcap_ros2_support() {
    let d = read_bag(Path::new("tests/fixtures/foreign_mcap_ros2.mcap")).unwrap();
    assert!(d.damage.is_none(), "{:?}", d.damage);
    assert_eq!(d.wrench.len(), 50);
    assert_eq!(d.arm.len(), 50);
    assert_eq!(d.odom.len(), 50);
    assert_eq!(d.imu.len(), 50);
    for i in 0..50 {
        let t = (1.0f64 + 0.1 * i as f64) * 1e9;
        let t = t.round() * 1e-9;
        let fi = i as f64;
        assert!((d.wrench[i].0 - t).abs() < 1e-9);
        assert_eq!(d.wrench[i].1, 10.0 + fi);
        assert_eq!(d.arm[i].compression_m, 0.001 * fi);
        assert_eq!(d.arm[i].engaged, i >= 25);
        assert_eq!(d.arm[i].spring_force_n, if i >= 25 { 67.0 } else { 0.0 });
        assert_eq!(d.odom[i].1, 2.0 - 0.01 * fi);
        assert_eq!(d.odom[i].2, -0.1 + 0.002 * fi);
        assert_eq!(d.imu[i].1, 0.01 * fi);
    }
    let unknown = d
        .topics
        .iter()
        .find(|t| t.topic == "/extra/unknown")
        .expect("counted");
    assert_eq!(
        (unknown.count, unknown.decoded, unknown.msg_type.as_str()),
        (50, 0, "acme_msgs/msg/Blob")
    );
}

#[test]
fn a_truncated_bag_gives_its_complete_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.mcap");
    let samples = record(&p);
    let bytes = std::fs::read(&p).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let d = read_bag(&cut).unwrap();
    let why = d.damage.expect("damage reported");
    assert!(why.contains("complete messages"), "{why}");
    assert!(
        d.wrench.len() > samples.len() / 3 && d.wrench.len() < samples.len(),
        "{}",
        d.wrench.len()
    );
    // what was kept is exact
    for (k, w) in d.wrench.iter().enumerate() {
        assert_eq!(w.1, samples[k].ground_force_n);
    }
}

#[test]
fn a_corrupt_chunk_is_not_used() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.mcap");
    let samples = record(&p);
    let mut bytes = std::fs::read(&p).unwrap();
    // walk the records (magic, then opcode u8 + length u64 + body) to the third chunk
    let (mut pos, mut chunks) = (8usize, 0);
    let target = loop {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            chunks += 1;
            if chunks == 3 {
                break pos + 9 + len / 2;
            }
        }
        pos += 9 + len;
    };
    bytes[target] ^= 0xff;
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let d = read_bag(&bad).unwrap();
    assert!(d.damage.is_some());
    assert!(d.wrench.len() < samples.len());
    for (k, w) in d.wrench.iter().enumerate() {
        assert_eq!(
            w.1, samples[k].ground_force_n,
            "no corrupt value is handed out"
        );
    }
}

#[test]
fn not_a_bag_is_named() {
    let e = read_bag(Path::new("Cargo.toml")).unwrap_err().to_string();
    assert!(
        e.contains("Cargo.toml") && e.contains("not an MCAP file"),
        "{e}"
    );
    let e = read_bag(Path::new("no/such.mcap")).unwrap_err().to_string();
    assert!(e.contains("no/such.mcap"), "{e}");
}

/// tests/fixtures/wrong_schema.mcap (make_foreign_tag.py): the telemetry
/// topics carry std_msgs/msg/String. Decoding by the bag's schema finds no
/// telemetry fields and says which one is missing, per topic.
#[test]
fn a_wrong_schema_is_named_not_misread() {
    let d = read_bag(Path::new("tests/fixtures/wrong_schema.mcap")).unwrap();
    assert!(d.odom.is_empty() && d.imu.is_empty() && d.arm.is_empty());
    for t in &d.topics {
        let e = t.error.as_deref().unwrap_or("");
        assert!(
            t.decoded == 0 && e.contains("no numeric field `header.stamp.sec`"),
            "{t:?}"
        );
    }
}

/// A bag asked for as `DIR/` is a rosbag2 bag directory: the MCAP file in
/// it reads back as a plain bag does, and `metadata.yaml` lists every topic
/// with its type and message count, the total and the time span.
#[test]
fn a_bag_directory_has_rosbag2_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let bagdir = dir.path().join("session");
    let mut as_dir = bagdir.clone().into_os_string();
    as_dir.push("/");
    let samples = record(Path::new(&as_dir));
    let file = bagdir.join("session_0.mcap");
    assert!(file.is_file(), "{}", file.display());
    let d = read_bag(&bagdir).unwrap();
    assert_eq!(d.odom.len(), samples.len());
    assert_eq!(d.messages, read_bag(&file).unwrap().messages);
    let y = std::fs::read_to_string(bagdir.join("metadata.yaml")).unwrap();
    assert!(
        y.starts_with("rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n")
    );
    assert!(
        y.contains(&format!("  message_count: {}\n", d.messages)),
        "{y}"
    );
    for t in &d.topics {
        let entry = format!(
            "        name: \"{}\"\n        type: \"{}\"\n",
            t.topic, t.msg_type
        );
        let at = y
            .find(&entry)
            .unwrap_or_else(|| panic!("{entry} not in\n{y}"));
        let count = format!("      message_count: {}\n", t.count);
        assert!(y[at..].contains(&count), "{}: {count}", t.topic);
    }
    assert!(y.contains("    - \"session_0.mcap\"\n"), "{y}");
    // from the latched topics at 0 to the last sample
    let span = samples.last().unwrap().stamp_ns as u64;
    assert!(y.contains(&format!("    nanoseconds: {span}\n")), "{y}");
}

/// A bag of a touchdown that was reset (the node's `/twin/reset`): the
/// telemetry read is the last touchdown's, stamped after the last reset,
/// and the reset is reported.
#[test]
fn a_reset_bag_reads_as_its_last_touchdown() {
    use twin::session::{Live, Observer};
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("reset.mcap");
    let s = Scenario::default_embedded();
    let mut bag = BagWriter::create(&p).unwrap();
    bag.start(&s.header()).unwrap();
    let mut live = Live::new(&s).unwrap();
    let mut smp = live.sample();
    for _ in 0..50 {
        bag.sample(&smp).unwrap();
        smp = live.tick().unwrap();
    }
    let reset_ns = live.stamp_ns();
    bag.record_reset(reset_ns).unwrap();
    live.reset();
    let mut after = 0;
    for _ in 0..30 {
        smp = live.tick().unwrap();
        bag.sample(&smp).unwrap();
        after += 1;
    }
    bag.finish(&live.summary(false)).unwrap();
    drop(bag);
    let d = read_bag(&p).unwrap();
    assert_eq!(d.resets_s, vec![reset_ns as f64 * 1e-9]);
    assert_eq!(d.odom.len(), after, "only the samples after the reset");
    assert!(d.odom.iter().all(|o| o.0 > reset_ns as f64 * 1e-9));
    // the bus back at its start height right after the reset
    assert!(d.odom[0].1 > 1.5, "{:?}", d.odom[0]);
}

#[test]
fn a_dem_bag_carries_the_grains_in_the_surface_frame() {
    use twin::record::msgs::{from_cdr, PointCloud2};
    let dir = tempfile::tempdir().unwrap();
    let sc = Scenario::from_file(&common::tiny_dem(dir.path())).unwrap();
    assert_eq!(sc.dem.as_ref().unwrap().grains_hz, 100.0);
    let path = dir.path().join("grains.mcap");
    // behind the scenario's sensors, as `twin run` writes it
    let mut bag = sc.sensed(BagWriter::create(&path).unwrap());
    let mut col = Collect::default();
    let summary = {
        let mut obs: Vec<&mut dyn Observer> = vec![&mut bag, &mut col];
        run(&sc, &mut obs, &RunControl::default()).unwrap()
    };
    drop(bag);
    let raw = twin::record::read_raw(&path).unwrap();
    let c = raw
        .channels
        .iter()
        .position(|c| c.topic == "/dem/grains")
        .expect("a /dem/grains channel");
    assert_eq!(raw.channels[c].msg_type, "sensor_msgs/msg/PointCloud2");
    let clouds: Vec<(u64, PointCloud2)> = raw
        .messages
        .iter()
        .filter(|m| m.0 == c)
        .map(|m| (m.1, from_cdr(&m.2).unwrap()))
        .collect();
    // samples every 2 ms, a cloud at 0, 10, ..., 60 ms
    let at: Vec<u64> = clouds.iter().map(|c| c.0 / 1_000_000).collect();
    assert_eq!(at, [0, 10, 20, 30, 40, 50, 60]);
    let n = summary.grains.expect("a DEM summary counts its grains") as usize;
    let contact = summary.contact_time_s.expect("the head reaches the grains");
    let mut moved = 0.0f32;
    for (t, m) in &clouds {
        assert_eq!(m.header.frame_id, "surface");
        assert_eq!(
            (m.width as usize, m.point_step, m.data.len()),
            (n, 20, 20 * n)
        );
        let p: Vec<[f32; 5]> = m
            .data
            .chunks_exact(20)
            .map(|b| {
                std::array::from_fn(|k| f32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap()))
            })
            .collect();
        // the bed's top on the mean surface (z = 0), its grains r = 1 cm
        let top = p.iter().map(|q| q[2] + q[3]).fold(f32::MIN, f32::max);
        assert!(top.abs() < 0.03, "bed top at {top} m");
        assert!(p.iter().all(|q| q[3] == 0.01));
        // centred under the bus: the box is 0.36 m wide
        let (xs, ys): (Vec<f32>, Vec<f32>) = p.iter().map(|q| (q[0], q[1])).unzip();
        let span = |v: &[f32]| {
            (
                v.iter().cloned().fold(f32::MAX, f32::min),
                v.iter().cloned().fold(f32::MIN, f32::max),
            )
        };
        for (lo, hi) in [span(&xs), span(&ys)] {
            assert!(
                lo > -0.19 && hi < 0.19 && lo < -0.15 && hi > 0.15,
                "{lo}..{hi}"
            );
        }
        let fastest = p.iter().map(|q| q[4]).fold(0.0, f32::max);
        if *t == 0 {
            assert_eq!(fastest, 0.0, "the bed is at rest before contact");
        }
        if *t as f64 > contact * 1e9 {
            moved = moved.max(fastest);
        }
    }
    assert!(
        moved > 0.01,
        "grains move after contact (fastest {moved} m/s)"
    );
}

#[test]
fn a_dem_bag_has_the_bus_in_six_degrees_of_freedom_and_reads_back_vertical() {
    use nalgebra::{Quaternion as Q, UnitQuaternion, Vector3 as V};
    use twin::record::msgs::{from_cdr, Imu, Odometry, TfMessage, WrenchStamped};
    let dir = tempfile::tempdir().unwrap();
    // the tiny DEM scenario without its sensor noise (a measured sample is
    // vertical only: the noise model is)
    let text = std::fs::read_to_string(common::tiny_dem(dir.path())).unwrap();
    let text = text.split("[sensors]").next().unwrap().to_string();
    let path = dir.path().join("tiny6.toml");
    std::fs::write(&path, text).unwrap();
    let sc = Scenario::from_file(&path).unwrap();
    let bag_path = dir.path().join("six.mcap");
    let mut bag = BagWriter::create(&bag_path).unwrap();
    let mut col = Collect::default();
    {
        let mut obs: Vec<&mut dyn Observer> = vec![&mut bag, &mut col];
        run(&sc, &mut obs, &RunControl::default()).unwrap();
    }
    drop(bag);
    let truth = col.0;
    let close = |a: f64, b: f64, size: f64| (a - b).abs() <= 1e-12 * (1.0 + size);
    // read back: the vertical channels are the model's, to rounding
    let d = read_bag(&bag_path).unwrap();
    assert_eq!(d.odom.len(), truth.len());
    for (k, s) in truth.iter().enumerate() {
        let r = s
            .rigid
            .expect("the DEM touchdown has six degrees of freedom");
        let size = |v: [f64; 3]| V::from(v).norm();
        assert_eq!(d.odom[k].1, s.bus_z_m);
        assert!(
            close(d.odom[k].2, s.bus_vz_mps, size(r.bus_velocity_body_mps)),
            "odom vz #{k}"
        );
        assert!(
            close(d.wrench[k].1, s.ground_force_n, size(r.head_force_n)),
            "wrench #{k}: {} vs {} (t {} / {}), force {:?}, att {:?}",
            d.wrench[k].1,
            s.ground_force_n,
            d.wrench[k].0,
            s.t,
            r.head_force_n,
            r.attitude
        );
        assert!(
            close(
                d.imu[k].1,
                s.bus_specific_force_z_mps2,
                size(r.specific_force_body_mps2)
            ),
            "imu #{k}"
        );
    }
    // the bus turns under the grains' load (else the test would prove nothing)
    let att = |s: &twin::telemetry::Sample| {
        let a = s.rigid.unwrap().attitude;
        UnitQuaternion::from_quaternion(Q::new(a[3], a[0], a[1], a[2]))
    };
    let tilt = truth.iter().map(|s| att(s).angle()).fold(0.0, f64::max);
    assert!(tilt > 1e-7, "the bus stays upright to {tilt} rad");
    // the attitude's rate is the angular velocity in the bus frame: between
    // samples, q(t)^-1 q(t + dt) is the rotation by the mean rate times dt
    let dt = truth[1].t - truth[0].t;
    let (mut moved, mut miss) = (0.0, 0.0);
    for w in truth.windows(2) {
        let turn = (att(&w[0]).inverse() * att(&w[1])).scaled_axis();
        let w0 = V::from(w[0].rigid.unwrap().bus_angular_velocity_body_rps);
        let w1 = V::from(w[1].rigid.unwrap().bus_angular_velocity_body_rps);
        moved += turn.norm();
        miss += (turn - (w0 + w1) * (0.5 * dt)).norm();
    }
    eprintln!("tilt {tilt:.3e} rad; turned {moved:.3e} rad in all, off the rate by {miss:.3e}");
    assert!(
        moved > 0.0 && miss < 0.05 * moved,
        "turned {moved} rad, off the rate by {miss}"
    );
    // the messages: odometry's pose and child-frame twist, the IMU's rate
    // (exact), /tf's bus pose = odometry's
    let raw = twin::record::read_raw(&bag_path).unwrap();
    let ch = |t: &str| raw.channels.iter().position(|c| c.topic == t).unwrap();
    let of = |c: usize| raw.messages.iter().filter(move |m| m.0 == c).map(|m| &m.2);
    let odom: Vec<Odometry> = of(ch("/spacecraft/odom"))
        .map(|b| from_cdr(b).unwrap())
        .collect();
    let imu: Vec<Imu> = of(ch("/spacecraft/imu"))
        .map(|b| from_cdr(b).unwrap())
        .collect();
    let tf: Vec<TfMessage> = of(ch("/tf")).map(|b| from_cdr(b).unwrap()).collect();
    let wrench: Vec<WrenchStamped> = of(ch("/tag/wrench"))
        .map(|b| from_cdr(b).unwrap())
        .collect();
    let last = truth.len() - 1;
    let r = truth[last].rigid.unwrap();
    let o = &odom[last];
    assert_eq!(o.pose.pose.orientation.w, r.attitude[3]);
    assert_eq!(o.pose.pose.position.x, r.bus_xy_m[0]);
    assert_eq!(o.twist.twist.linear.x, r.bus_velocity_body_mps[0]);
    assert_eq!(o.twist.twist.angular, imu[last].angular_velocity);
    assert_eq!(imu[last].angular_velocity_covariance, [0.0; 9]);
    assert_eq!(imu[last].orientation_covariance[0], -1.0);
    assert_eq!(
        tf[last].transforms[0].transform.rotation,
        o.pose.pose.orientation
    );
    assert_eq!(
        tf[last].transforms[0].transform.translation.x,
        o.pose.pose.position.x
    );
    assert_eq!(wrench[last].wrench.torque.y, r.head_torque_nm[1]);
    assert!(wrench
        .iter()
        .any(|w| w.wrench.torque.x != 0.0 && w.wrench.force.x != 0.0));
}
