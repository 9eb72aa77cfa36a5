use super::dynamic::{DynError, Schema, Value};
use super::msgs::*;
use super::topics::*;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

/// A bag-reading failure, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{file}: cannot read: {msg}")]
    Io { file: String, msg: String },
    #[error("{file}: not an MCAP file ({msg})")]
    NotMcap { file: String, msg: String },
}

/// One channel of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub topic: String,
    /// schema name, normalised to `pkg/msg/Type`
    pub msg_type: String,
    pub encoding: String,
    pub count: u64,
    /// messages decoded into telemetry (0 for topics the twin does not use)
    pub decoded: u64,
    /// the first decode error on this topic
    pub error: Option<String>,
}

/// A sample of the arm state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPoint {
    pub t: f64,
    pub compression_m: f64,
    pub spring_force_n: f64,
    pub engaged: bool,
}

/// What a bag holds, as telemetry. Times are header stamps in seconds,
/// each series sorted by time.
#[derive(Debug, Clone, Default)]
pub struct BagData {
    pub profile: String,
    pub library: String,
    pub topics: Vec<TopicInfo>,
    /// (t, vertical force on the head, N)
    pub wrench: Vec<(f64, f64)>,
    pub arm: Vec<ArmPoint>,
    /// (t, bus z, bus vz)
    pub odom: Vec<(f64, f64, f64)>,
    /// (t, specific force z)
    pub imu: Vec<(f64, f64)>,
    /// the bus attitude of the newest odometry (stamp, orientation): the
    /// twin's six-degree-of-freedom bags give the IMU's and the wrench's
    /// vectors in the bus and head frames, turned to vertical with it
    pub(crate) attitude: Option<(f64, Quaternion)>,
    /// wrench and IMU entries (index, stamp, vector in the head or bus
    /// frame) that came before their sample's odometry (the bag writes the
    /// wrench first; live topics come in any order): made vertical again
    /// when it comes
    pub(crate) pending_wrench: Vec<(usize, f64, Vector3)>,
    pub(crate) pending_imu: Vec<(usize, f64, Vector3)>,
    pub robot_description: Option<String>,
    pub scenario: Option<String>,
    pub messages: u64,
    /// why reading stopped early (truncated file, bad chunk), if it did
    pub damage: Option<String>,
    /// the log times of `/twin/reset` messages, s: the touchdown restarted
    /// there; the telemetry above is the last touchdown's only (stamps after
    /// the last reset)
    pub resets_s: Vec<f64>,
}

fn normalise(ty: &str) -> String {
    let p: Vec<&str> = ty.split('/').collect();
    match p[..] {
        [pkg, t] => format!("{pkg}/msg/{t}"),
        _ => ty.to_string(),
    }
}

/// The MCAP file of a bag path: the path itself, or for a rosbag2 bag
/// directory the one `.mcap` file in it.
pub fn bag_file(path: &Path) -> Result<std::path::PathBuf, BagError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let io = |msg: String| BagError::Io {
        file: path.display().to_string(),
        msg,
    };
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(path)
        .map_err(|e| io(e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    match files.len() {
        0 => Err(io(
            "a directory with no .mcap file (not a rosbag2 MCAP bag)".into(),
        )),
        1 => Ok(files.remove(0)),
        n => Err(io(format!(
            "{n} .mcap files: a bag split over several files is not read here (name one file)"
        ))),
    }
}

/// Read the header record: (profile, library).
fn header(file: &str, bytes: &[u8]) -> Result<(String, String), BagError> {
    let bad = |m: &str| BagError::NotMcap {
        file: file.into(),
        msg: m.into(),
    };
    if bytes.len() < 8 || &bytes[..8] != b"\x89MCAP0\r\n" {
        return Err(bad("no MCAP magic at the start"));
    }
    let rec = &bytes[8..];
    if rec.len() < 9 || rec[0] != 0x01 {
        return Err(bad("no header record after the magic"));
    }
    let body = &rec[9..];
    let s = |b: &[u8]| -> Option<(String, usize)> {
        let n = u32::from_le_bytes(b.get(..4)?.try_into().ok()?) as usize;
        Some((
            String::from_utf8_lossy(b.get(4..4 + n)?).into_owned(),
            4 + n,
        ))
    };
    let (profile, used) = s(body).ok_or_else(|| bad("short header record"))?;
    let (library, _) = s(&body[used..]).unwrap_or_default();
    Ok((profile, library))
}

/// Read every complete message of a rosbag2-style MCAP file. Messages are
/// decoded by the `ros2msg` schema in the bag ([`super::dynamic`]: fields by
/// name), or by the twin's own layouts when a channel has none. Chunk CRCs are
/// checked before any message of a chunk is used; a truncated or damaged file
/// gives what was complete and says what was lost in `damage`. Unknown topics
/// and schemas are counted and skipped.
pub fn read_bag(path: &Path) -> Result<BagData, BagError> {
    let path = &bag_file(path)?;
    let file = path.display().to_string();
    let mut f = std::fs::File::open(path).map_err(|e| BagError::Io {
        file: file.clone(),
        msg: e.to_string(),
    })?;
    let mut bytes = vec![];
    f.read_to_end(&mut bytes).map_err(|e| BagError::Io {
        file: file.clone(),
        msg: e.to_string(),
    })?;
    let (profile, library) = header(&file, &bytes)?;
    let opts = mcap::sans_io::LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_skip_end_magic(false);
    let reader = mcap::io::MessageReader::new_with_options(&bytes[..], opts);
    let mut data = BagData {
        profile,
        library,
        ..Default::default()
    };
    let mut topics: BTreeMap<u16, TopicInfo> = BTreeMap::new();
    let mut schemas: BTreeMap<u16, Result<Schema, DynError>> = BTreeMap::new();
    for m in reader {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                data.damage = Some(format!(
                    "reading stopped after {} complete messages: {e}",
                    data.messages
                ));
                break;
            }
        };
        data.messages += 1;
        let ch = &m.channel;
        if ch.topic == RESET {
            data.resets_s.push(m.log_time as f64 * 1e-9);
        }
        let ty = ch
            .schema
            .as_ref()
            .map(|s| normalise(&s.name))
            .unwrap_or_default();
        let info = topics.entry(ch.id).or_insert_with(|| TopicInfo {
            topic: ch.topic.clone(),
            msg_type: ty.clone(),
            encoding: ch.message_encoding.clone(),
            count: 0,
            decoded: 0,
            error: None,
        });
        info.count += 1;
        if ch.message_encoding != "cdr" {
            continue;
        }
        // decode by the bag's own schema when it has one (ros2msg), else by
        // the twin's layout for the type name
        let dynamic =
            match ch.schema.as_ref().filter(|s| s.encoding == "ros2msg") {
                Some(sc) => Some(schemas.entry(sc.id).or_insert_with(|| {
                    Schema::parse(&sc.name, &String::from_utf8_lossy(&sc.data))
                })),
                None => None,
            };
        let r: Result<bool, String> = match dynamic {
            Some(Ok(schema)) => decode_by_schema(schema, &ch.topic, &m.data, &mut data),
            Some(Err(e)) if is_telemetry(&ch.topic) => Err(e.to_string()),
            _ => decode_typed(&ch.topic, &ty, &m.data, &mut data).map_err(|e| e.to_string()),
        };
        match r {
            Ok(true) => info.decoded += 1,
            Ok(false) => {}
            Err(e) => {
                info.error.get_or_insert(e);
            }
        }
    }
    // a touchdown restarted: its telemetry is the last one's
    if let Some(r) = data.resets_s.iter().copied().reduce(f64::max) {
        data.wrench.retain(|p| p.0 > r);
        data.arm.retain(|p| p.t > r);
        data.odom.retain(|p| p.0 > r);
        data.imu.retain(|p| p.0 > r);
    }
    data.wrench.sort_by(|a, b| a.0.total_cmp(&b.0));
    data.arm.sort_by(|a, b| a.t.total_cmp(&b.t));
    data.odom.sort_by(|a, b| a.0.total_cmp(&b.0));
    data.imu.sort_by(|a, b| a.0.total_cmp(&b.0));
    data.done_reading();
    data.topics = topics.into_values().collect();
    Ok(data)
}

/// A channel of a bag as it was recorded, for playing it back.
#[derive(Debug, Clone, PartialEq)]
pub struct RawChannel {
    pub topic: String,
    /// schema name, normalised to `pkg/msg/Type` (empty without a schema)
    pub msg_type: String,
    pub encoding: String,
    /// from the channel's `offered_qos_profiles` (rosbag2's YAML); reliable
    /// and volatile when the bag does not say
    pub reliable: bool,
    pub transient_local: bool,
}

/// A bag's messages as recorded: (channel index, log time ns, bytes), in
/// log-time order (stable for equal times).
#[derive(Debug, Clone, Default)]
pub struct RawBag {
    pub channels: Vec<RawChannel>,
    pub messages: Vec<(usize, u64, Vec<u8>)>,
    /// why reading stopped early, if it did
    pub damage: Option<String>,
}

/// The reliability and durability a rosbag2 `offered_qos_profiles` YAML
/// states (numbers as rosbag2 writes them, 1 reliable / 2 best effort,
/// 1 transient local / 2 volatile, or the names); None for a key it lacks.
fn qos_of(yaml: &str) -> (Option<bool>, Option<bool>) {
    let value = |key: &str| {
        yaml.lines()
            .filter_map(|l| l.trim().trim_start_matches("- ").split_once(':'))
            .find(|(k, _)| k.trim() == key)
            .map(|(_, v)| v.trim().to_ascii_lowercase())
    };
    let reliable = value("reliability").and_then(|v| match v.as_str() {
        "1" | "reliable" => Some(true),
        "2" | "best_effort" => Some(false),
        _ => None,
    });
    let latched = value("durability").and_then(|v| match v.as_str() {
        "1" | "transient_local" => Some(true),
        "2" | "volatile" => Some(false),
        _ => None,
    });
    (reliable, latched)
}

/// Every complete message of a bag, undecoded, with its channel's topic,
/// type and QoS (`twin replay --play`). Chunk CRCs are checked as in
/// [`read_bag`]; a damaged file gives what was complete.
pub fn read_raw(path: &Path) -> Result<RawBag, BagError> {
    let path = &bag_file(path)?;
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| BagError::Io {
        file: file.clone(),
        msg: e.to_string(),
    })?;
    header(&file, &bytes)?;
    let opts = mcap::sans_io::LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_skip_end_magic(false);
    let reader = mcap::io::MessageReader::new_with_options(&bytes[..], opts);
    let mut bag = RawBag::default();
    let mut index: BTreeMap<u16, usize> = BTreeMap::new();
    for m in reader {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                bag.damage = Some(format!(
                    "reading stopped after {} complete messages: {e}",
                    bag.messages.len()
                ));
                break;
            }
        };
        let ch = &m.channel;
        let k = *index.entry(ch.id).or_insert_with(|| {
            let (reliable, latched) = ch
                .metadata
                .get("offered_qos_profiles")
                .map(|y| qos_of(y))
                .unwrap_or((None, None));
            bag.channels.push(RawChannel {
                topic: ch.topic.clone(),
                msg_type: ch
                    .schema
                    .as_ref()
                    .map(|s| normalise(&s.name))
                    .unwrap_or_default(),
                encoding: ch.message_encoding.clone(),
                reliable: reliable.unwrap_or(true),
                transient_local: latched.unwrap_or(false),
            });
            bag.channels.len() - 1
        });
        bag.messages.push((k, m.log_time, m.data.into_owned()));
    }
    bag.messages.sort_by_key(|m| m.1);
    Ok(bag)
}

fn is_telemetry(topic: &str) -> bool {
    matches!(
        topic,
        WRENCH | ARM_STATE | ODOM | IMU | ROBOT_DESCRIPTION | SCENARIO
    )
}

/// Take what the twin uses from a message decoded by its own schema: fields
/// by name, whatever their order or numeric type. A missing field is an
/// error naming it.
fn decode_by_schema(
    schema: &Schema,
    topic: &str,
    bytes: &[u8],
    data: &mut BagData,
) -> Result<bool, String> {
    if !is_telemetry(topic) {
        return Ok(false);
    }
    let v = schema.decode(bytes).map_err(|e| e.to_string())?;
    let num = |path: &str| -> Result<f64, String> {
        v.get(path)
            .and_then(Value::as_f64)
            .ok_or_else(|| format!("the schema has no numeric field `{path}`"))
    };
    // as the typed path does: integer nanoseconds, then seconds
    let stamp = || -> Result<f64, String> {
        let ns =
            num("header.stamp.sec")? as i64 * 1_000_000_000 + num("header.stamp.nanosec")? as i64;
        Ok(ns as f64 * 1e-9)
    };
    let text = || -> Result<String, String> {
        v.get("data")
            .and_then(Value::as_str)
            .map(str::to_string)
            .ok_or_else(|| "the schema has no string field `data`".to_string())
    };
    let header = || -> Result<Header, String> {
        Ok(Header {
            stamp: Time {
                sec: num("header.stamp.sec")? as i32,
                nanosec: num("header.stamp.nanosec")? as u32,
            },
            frame_id: String::new(),
        })
    };
    // a vector's z, and its x and y where the schema has them (the twin's
    // six-degree-of-freedom bags: BagData turns them upright)
    let vector = |path: &str| -> Result<Vector3, String> {
        let or0 = |c: &str| num(&format!("{path}.{c}")).unwrap_or(0.0);
        Ok(Vector3 {
            x: or0("x"),
            y: or0("y"),
            z: num(&format!("{path}.z"))?,
        })
    };
    match topic {
        WRENCH => data.add_wrench(&WrenchStamped {
            header: header()?,
            wrench: Wrench {
                force: vector("wrench.force")?,
                torque: Vector3::default(),
            },
        }),
        ARM_STATE => data.arm.push(ArmPoint {
            t: stamp()?,
            compression_m: num("compression_m")?,
            spring_force_n: num("spring_force_n").unwrap_or(0.0),
            engaged: v.get("engaged").and_then(Value::as_bool).unwrap_or(false),
        }),
        ODOM => {
            let q = |c: &str, d: f64| num(&format!("pose.pose.orientation.{c}")).unwrap_or(d);
            let o = Odometry {
                header: header()?,
                child_frame_id: String::new(),
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Vector3::z(num("pose.pose.position.z")?),
                        orientation: Quaternion {
                            x: q("x", 0.0),
                            y: q("y", 0.0),
                            z: q("z", 0.0),
                            w: q("w", 1.0),
                        },
                    },
                    covariance: [0.0; 36],
                },
                twist: TwistWithCovariance {
                    twist: Twist {
                        linear: vector("twist.twist.linear")?,
                        angular: Vector3::default(),
                    },
                    covariance: [0.0; 36],
                },
            };
            data.add_odom(&o)
        }
        IMU => {
            let i = Imu {
                header: header()?,
                orientation: Quaternion::default(),
                orientation_covariance: [0.0; 9],
                angular_velocity: Vector3::default(),
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration: vector("linear_acceleration")?,
                linear_acceleration_covariance: [0.0; 9],
            };
            data.add_imu(&i)
        }
        ROBOT_DESCRIPTION => data.robot_description = Some(text()?),
        SCENARIO => data.scenario = Some(text()?),
        _ => return Ok(false),
    }
    Ok(true)
}

/// The twin's compiled-in layouts, for channels without a ros2msg schema.
fn decode_typed(topic: &str, ty: &str, bytes: &[u8], data: &mut BagData) -> Result<bool, CdrError> {
    Ok(match (topic, ty) {
        (WRENCH, "geometry_msgs/msg/WrenchStamped") => {
            data.add_wrench(&from_cdr(bytes)?);
            true
        }
        (ARM_STATE, "twin_msgs/msg/ArmState") => {
            data.add_arm(&from_cdr(bytes)?);
            true
        }
        (ODOM, "nav_msgs/msg/Odometry") => {
            data.add_odom(&from_cdr(bytes)?);
            true
        }
        (IMU, "sensor_msgs/msg/Imu") => {
            data.add_imu(&from_cdr(bytes)?);
            true
        }
        (ROBOT_DESCRIPTION, "std_msgs/msg/String") => {
            data.robot_description = Some(from_cdr::<StringMsg>(bytes)?.data);
            true
        }
        (SCENARIO, "std_msgs/msg/String") => {
            data.scenario = Some(from_cdr::<StringMsg>(bytes)?.data);
            true
        }
        _ => false,
    })
}

/// What the twin takes from each telemetry message (header stamps in
/// seconds): the one definition for a bag's typed messages and the live
/// ones `twin estimate` receives.
impl BagData {
    /// A wrench's vertical force: its force (in the head frame, whose axes
    /// are the bus's) turned by the bus attitude at its stamp; exactly
    /// `force.z` when the bus is upright (the vertical model's bags).
    pub fn add_wrench(&mut self, w: &WrenchStamped) {
        let t = stamp_s(&w.header);
        let f = w.wrench.force;
        let q = turn(
            self.attitude,
            t,
            (self.wrench.len(), f),
            &mut self.pending_wrench,
        );
        self.wrench.push((t, q.rotate_z(&f)));
    }
    pub fn add_arm(&mut self, a: &ArmState) {
        self.arm.push(ArmPoint {
            t: stamp_s(&a.header),
            compression_m: a.compression_m,
            spring_force_n: a.spring_force_n,
            engaged: a.engaged,
        });
    }
    /// Odometry's height and vertical velocity: the twist is in the child
    /// frame (nav_msgs), turned to `surface` by the pose's orientation.
    pub fn add_odom(&mut self, o: &Odometry) {
        let t = stamp_s(&o.header);
        let q = o.pose.pose.orientation;
        self.odom
            .push((t, o.pose.pose.position.z, q.rotate_z(&o.twist.twist.linear)));
        self.attitude = Some((t, q));
        resolve(&mut self.pending_wrench, &mut self.wrench, t, q);
        resolve(&mut self.pending_imu, &mut self.imu, t, q);
    }
    /// The IMU's vertical specific force: its acceleration (bus frame)
    /// turned by the attitude of the odometry of its stamp, as measured
    /// where there is none.
    pub fn add_imu(&mut self, i: &Imu) {
        let t = stamp_s(&i.header);
        let a = i.linear_acceleration;
        let q = turn(self.attitude, t, (self.imu.len(), a), &mut self.pending_imu);
        self.imu.push((t, q.rotate_z(&a)));
    }

    /// What only the reading needs, dropped once the series are final.
    fn done_reading(&mut self) {
        self.attitude = None;
        self.pending_wrench.clear();
        self.pending_imu.clear();
    }
}

/// The attitude to turn an entry stamped `t` with: its sample's odometry's;
/// before that has come, the newest (the entry kept in `pending` to be
/// turned again when it comes); the identity while there has been none.
fn turn(
    attitude: Option<(f64, Quaternion)>,
    t: f64,
    entry: (usize, Vector3),
    pending: &mut Vec<(usize, f64, Vector3)>,
) -> Quaternion {
    match attitude {
        Some((ta, q)) if ta == t => q,
        Some((_, q)) => {
            pending.push((entry.0, t, entry.1));
            q
        }
        None => Quaternion::default(),
    }
}

/// Odometry stamped `t` with attitude `q` came: the pending entries of that
/// stamp are turned with it; older ones (their odometry never came) keep
/// the attitude they had.
fn resolve(
    pending: &mut Vec<(usize, f64, Vector3)>,
    series: &mut [(f64, f64)],
    t: f64,
    q: Quaternion,
) {
    pending.retain(|&(k, te, v)| {
        if te == t {
            series[k].1 = q.rotate_z(&v);
        }
        te > t
    });
}

/// A header's stamp in seconds (integer nanoseconds first, as the schema
/// path reads it too).
pub fn stamp_s(h: &Header) -> f64 {
    h.stamp.to_nanos() as f64 * 1e-9
}

#[cfg(test)]
mod raw_tests {
    use super::*;

    #[test]
    fn qos_reads_rosbag2_numbers_and_names() {
        let y = super::super::qos_yaml(true, true);
        assert_eq!(qos_of(&y), (Some(true), Some(true)));
        let y = super::super::qos_yaml(false, false);
        assert_eq!(qos_of(&y), (Some(false), Some(false)));
        assert_eq!(
            qos_of(
                "- history: keep_last\n  reliability: best_effort\n  durability: transient_local"
            ),
            (Some(false), Some(true))
        );
        assert_eq!(qos_of(""), (None, None));
    }

    /// The shipped bag as recorded: every message, in time order, CDR
    /// little-endian, its latched topics marked.
    #[test]
    fn raw_read_of_the_shipped_bag() {
        let b = read_raw(Path::new("bags/tag.mcap")).unwrap();
        let d = read_bag(Path::new("bags/tag.mcap")).unwrap();
        assert_eq!(b.messages.len() as u64, d.messages);
        assert!(b.messages.windows(2).all(|w| w[0].1 <= w[1].1));
        assert!(b.messages.iter().all(|m| m.2[..2] == [0, 1]));
        let rd = b
            .channels
            .iter()
            .find(|c| c.topic == ROBOT_DESCRIPTION)
            .unwrap();
        assert!(rd.reliable && rd.transient_local && rd.msg_type == "std_msgs/msg/String");
        let odom = b.channels.iter().find(|c| c.topic == ODOM).unwrap();
        assert!(odom.reliable && !odom.transient_local);
    }
}
