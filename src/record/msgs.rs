//! ROS 2 message types as serde structs (fields in .msg order, CDR-encoded
//! little-endian with the 4-byte encapsulation header), and the ros2msg schema
//! text generated from the `.msg` files in `msgs/`.

use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

/// A message type with its full ROS 2 name (`pkg/msg/Type`).
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> {
    const TYPE: &'static str;
}

macro_rules! ros_type {
    ($t:ty, $name:literal) => {
        impl RosMessage for $t {
            const TYPE: &'static str = $name;
        }
    };
}

/// builtin_interfaces/msg/Time
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch of the run (non-negative).
    pub fn from_nanos(ns: i64) -> Self {
        Time {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
    /// To nanoseconds.
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

/// std_msgs/msg/Header
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl Header {
    pub fn new(ns: i64, frame: &str) -> Self {
        Header {
            stamp: Time::from_nanos(ns),
            frame_id: frame.to_string(),
        }
    }
}

/// geometry_msgs/msg/Vector3 (also the layout of Point)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Vector3 {
    pub fn z(z: f64) -> Self {
        Vector3 { x: 0.0, y: 0.0, z }
    }
    pub fn of(v: [f64; 3]) -> Self {
        Vector3 {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

impl Quaternion {
    /// From (x, y, z, w).
    pub fn of(q: [f64; 4]) -> Self {
        Quaternion {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        }
    }
    /// Exactly the identity (the vertical model's upright bus).
    pub fn is_identity(&self) -> bool {
        *self == Quaternion::default()
    }
    /// The z component of this rotation applied to `v` (a vector in the
    /// rotated frame, in the parent frame's terms); exactly `v.z` for the
    /// identity.
    /// A quaternion that is no rotation (zero or not finite, as converted
    /// bags sometimes carry) counts as the identity.
    pub fn rotate_z(&self, v: &Vector3) -> f64 {
        let n2 = self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w;
        if self.is_identity() || !(n2 > 0.0 && n2.is_finite()) {
            return v.z;
        }
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            self.w, self.x, self.y, self.z,
        ));
        (q * nalgebra::Vector3::new(v.x, v.y, v.z)).z
    }
}

/// geometry_msgs/msg/Point
pub type Point = Vector3;

/// geometry_msgs/msg/Quaternion
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// geometry_msgs/msg/Wrench
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Wrench {
    pub force: Vector3,
    pub torque: Vector3,
}

/// geometry_msgs/msg/TwistStamped
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}
ros_type!(TwistStamped, "geometry_msgs/msg/TwistStamped");

/// geometry_msgs/msg/WrenchStamped
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct WrenchStamped {
    pub header: Header,
    pub wrench: Wrench,
}
ros_type!(WrenchStamped, "geometry_msgs/msg/WrenchStamped");

/// twin_msgs/msg/ArmState
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ArmState {
    pub header: Header,
    pub compression_m: f64,
    pub spring_force_n: f64,
    pub engaged: bool,
}
ros_type!(ArmState, "twin_msgs/msg/ArmState");

/// geometry_msgs/msg/Pose
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/msg/PoseWithCovariance
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}

/// geometry_msgs/msg/Twist
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// geometry_msgs/msg/TwistWithCovariance
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}

/// nav_msgs/msg/Odometry
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
ros_type!(Odometry, "nav_msgs/msg/Odometry");

/// sensor_msgs/msg/Imu
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    pub header: Header,
    pub orientation: Quaternion,
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: Vector3,
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: Vector3,
    pub linear_acceleration_covariance: [f64; 9],
}
ros_type!(Imu, "sensor_msgs/msg/Imu");

/// sensor_msgs/msg/JointState
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}
ros_type!(JointState, "sensor_msgs/msg/JointState");

/// sensor_msgs/msg/PointField
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

impl PointField {
    pub const FLOAT32: u8 = 7;
}

/// sensor_msgs/msg/PointCloud2 (the DEM grains)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct PointCloud2 {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    pub is_dense: bool,
}
ros_type!(PointCloud2, "sensor_msgs/msg/PointCloud2");

/// geometry_msgs/msg/Transform
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/msg/TransformStamped: `child_frame_id`'s pose in
/// `header.frame_id`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// tf2_msgs/msg/TFMessage (`/tf`, `/tf_static`)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}
ros_type!(TfMessage, "tf2_msgs/msg/TFMessage");

/// rosgraph_msgs/msg/Clock
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Clock {
    pub clock: Time,
}
ros_type!(Clock, "rosgraph_msgs/msg/Clock");

/// std_msgs/msg/String
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StringMsg {
    pub data: String,
}
ros_type!(StringMsg, "std_msgs/msg/String");

/// std_msgs/msg/Empty (on the wire: the one placeholder byte rosidl adds)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Empty {
    pub structure_needs_at_least_one_member: u8,
}
ros_type!(Empty, "std_msgs/msg/Empty");

/// twin_msgs/msg/ApproachCommand
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ApproachCommand {
    pub header: Header,
    pub mode: u8,
    pub velocity_mps: Vector3,
    pub force_n: Vector3,
}
ros_type!(ApproachCommand, "twin_msgs/msg/ApproachCommand");

impl ApproachCommand {
    pub const MODE_VELOCITY: u8 = 0;
    pub const MODE_FORCE: u8 = 1;
    pub const MODE_COAST: u8 = 2;
}

/// twin_msgs/msg/RegolithEstimate
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RegolithEstimate {
    pub header: Header,
    pub packing_fraction_median: f64,
    pub packing_fraction_lo: f64,
    pub packing_fraction_hi: f64,
    pub friction_angle_deg_median: f64,
    pub friction_angle_deg_lo: f64,
    pub friction_angle_deg_hi: f64,
    pub cohesion_pa_median: f64,
    pub cohesion_pa_lo: f64,
    pub cohesion_pa_hi: f64,
    pub regime: String,
    pub drag_product_kg_m3_median: f64,
    pub drag_product_kg_m3_lo: f64,
    pub drag_product_kg_m3_hi: f64,
    pub packing_fraction_constraint: String,
    pub friction_angle_constraint: String,
    pub cohesion_constraint: String,
    pub drag_product_constraint: String,
    pub contact_time_s: f64,
    pub p_cohesion_zero: f64,
    pub converged: bool,
    pub max_split_rhat: f64,
    pub effective_samples: u32,
    pub is_final: bool,
    pub latency_s: f64,
}
ros_type!(RegolithEstimate, "twin_msgs/msg/RegolithEstimate");

// ------------------------------------------------------------ services
// (`twin node` lockstep; on the wire a request and a response, each a struct)

/// std_srvs/srv/SetBool request
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SetBoolRequest {
    pub data: bool,
}

/// std_srvs/srv/SetBool and std_srvs/srv/Trigger response
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SuccessResponse {
    pub success: bool,
    pub message: String,
}

/// twin_msgs/srv/Step request
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StepRequest {
    pub samples: u32,
}

/// twin_msgs/srv/RunUntil request
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RunUntilRequest {
    pub stamp: Time,
}

/// twin_msgs/srv/Step and twin_msgs/srv/RunUntil response
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StampedResponse {
    pub success: bool,
    pub message: String,
    pub stamp: Time,
}

/// CDR encoding error.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR: {0}")]
    Codec(String),
    #[error("CDR: message shorter than the 4-byte encapsulation header")]
    Short,
    #[error("CDR: encapsulation {0:02x?} is not plain little-endian CDR (00 01)")]
    Encapsulation([u8; 2]),
}

/// Serialise with the 4-byte encapsulation header `00 01 00 00` (CDR_LE).
pub fn to_cdr<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = vec![0u8, 1, 0, 0];
    out.extend(
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(msg)
            .map_err(|e| CdrError::Codec(e.to_string()))?,
    );
    Ok(out)
}

/// Deserialise a CDR message with its encapsulation header (LE or BE).
pub fn from_cdr<T: for<'de> Deserialize<'de>>(data: &[u8]) -> Result<T, CdrError> {
    if data.len() < 4 {
        return Err(CdrError::Short);
    }
    let body = &data[4..];
    let r = match [data[0], data[1]] {
        [0, 1] => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        [0, 0] => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        e => return Err(CdrError::Encapsulation(e)),
    };
    r.map(|(v, _)| v)
        .map_err(|e| CdrError::Codec(e.to_string()))
}

// ------------------------------------------------------------ schema texts

/// Every `.msg` file the twin knows, by full type name.
pub const MSG_FILES: &[(&str, &str)] = &[
    (
        "twin_msgs/msg/ArmState",
        include_str!("../../msgs/msg/ArmState.msg"),
    ),
    (
        "twin_msgs/msg/ApproachCommand",
        include_str!("../../msgs/msg/ApproachCommand.msg"),
    ),
    (
        "twin_msgs/msg/RegolithEstimate",
        include_str!("../../msgs/msg/RegolithEstimate.msg"),
    ),
    (
        "builtin_interfaces/msg/Time",
        include_str!("../../msgs/std/builtin_interfaces/msg/Time.msg"),
    ),
    (
        "std_msgs/msg/Header",
        include_str!("../../msgs/std/std_msgs/msg/Header.msg"),
    ),
    (
        "std_msgs/msg/String",
        include_str!("../../msgs/std/std_msgs/msg/String.msg"),
    ),
    (
        "std_msgs/msg/Empty",
        include_str!("../../msgs/std/std_msgs/msg/Empty.msg"),
    ),
    (
        "geometry_msgs/msg/Vector3",
        include_str!("../../msgs/std/geometry_msgs/msg/Vector3.msg"),
    ),
    (
        "geometry_msgs/msg/Point",
        include_str!("../../msgs/std/geometry_msgs/msg/Point.msg"),
    ),
    (
        "geometry_msgs/msg/Quaternion",
        include_str!("../../msgs/std/geometry_msgs/msg/Quaternion.msg"),
    ),
    (
        "geometry_msgs/msg/Wrench",
        include_str!("../../msgs/std/geometry_msgs/msg/Wrench.msg"),
    ),
    (
        "geometry_msgs/msg/TwistStamped",
        include_str!("../../msgs/std/geometry_msgs/msg/TwistStamped.msg"),
    ),
    (
        "geometry_msgs/msg/WrenchStamped",
        include_str!("../../msgs/std/geometry_msgs/msg/WrenchStamped.msg"),
    ),
    (
        "geometry_msgs/msg/Pose",
        include_str!("../../msgs/std/geometry_msgs/msg/Pose.msg"),
    ),
    (
        "geometry_msgs/msg/PoseWithCovariance",
        include_str!("../../msgs/std/geometry_msgs/msg/PoseWithCovariance.msg"),
    ),
    (
        "geometry_msgs/msg/Twist",
        include_str!("../../msgs/std/geometry_msgs/msg/Twist.msg"),
    ),
    (
        "geometry_msgs/msg/TwistWithCovariance",
        include_str!("../../msgs/std/geometry_msgs/msg/TwistWithCovariance.msg"),
    ),
    (
        "geometry_msgs/msg/Transform",
        include_str!("../../msgs/std/geometry_msgs/msg/Transform.msg"),
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        include_str!("../../msgs/std/geometry_msgs/msg/TransformStamped.msg"),
    ),
    (
        "tf2_msgs/msg/TFMessage",
        include_str!("../../msgs/std/tf2_msgs/msg/TFMessage.msg"),
    ),
    (
        "nav_msgs/msg/Odometry",
        include_str!("../../msgs/std/nav_msgs/msg/Odometry.msg"),
    ),
    (
        "sensor_msgs/msg/Imu",
        include_str!("../../msgs/std/sensor_msgs/msg/Imu.msg"),
    ),
    (
        "sensor_msgs/msg/JointState",
        include_str!("../../msgs/std/sensor_msgs/msg/JointState.msg"),
    ),
    (
        "sensor_msgs/msg/PointField",
        include_str!("../../msgs/std/sensor_msgs/msg/PointField.msg"),
    ),
    (
        "sensor_msgs/msg/PointCloud2",
        include_str!("../../msgs/std/sensor_msgs/msg/PointCloud2.msg"),
    ),
    (
        "rosgraph_msgs/msg/Clock",
        include_str!("../../msgs/std/rosgraph_msgs/msg/Clock.msg"),
    ),
];

/// A schema-generation problem.
#[derive(Debug, thiserror::Error)]
#[error("msgs: {0}")]
pub struct SchemaError(pub String);

fn msg_text(name: &str) -> Result<&'static str, SchemaError> {
    MSG_FILES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .ok_or_else(|| SchemaError(format!("no definition for `{name}` in msgs/")))
}

/// The complex (non-primitive) field types of a definition, as full names
/// (the same .msg parser that decodes bags by their schemas).
fn dependencies(name: &str, text: &str) -> Result<Vec<String>, SchemaError> {
    super::dynamic::message_dependencies(name, text).map_err(|e| SchemaError(e.to_string()))
}

/// The ros2msg schema of `name`: its definition, then every dependency
/// (depth first, once each) after a line of 80 `=` and `MSG: pkg/msg/Type`.
pub fn schema_text(name: &str) -> Result<String, SchemaError> {
    let mut out = msg_text(name)?.trim_end().to_string();
    out.push('\n');
    let mut seen = vec![name.to_string()];
    let mut stack: Vec<String> = dependencies(name, msg_text(name)?)?
        .into_iter()
        .rev()
        .collect();
    while let Some(dep) = stack.pop() {
        if seen.contains(&dep) {
            continue;
        }
        let text = msg_text(&dep)?;
        out.push_str(&"=".repeat(80));
        out.push_str(&format!("\nMSG: {dep}\n"));
        out.push_str(text.trim_end());
        out.push('\n');
        for d in dependencies(&dep, text)?.into_iter().rev() {
            stack.push(d);
        }
        seen.push(dep);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_turned_vector_comes_upright() {
        let v = Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        };
        assert_eq!(Quaternion::default().rotate_z(&v), 3.0);
        // no rotation at all (converted bags): the vector as it is
        let zero = Quaternion::of([0.0; 4]);
        assert_eq!(zero.rotate_z(&v), 3.0);
        // a quarter turn about x takes y to z
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = Quaternion::of([h, 0.0, 0.0, h]);
        assert!((q.rotate_z(&v) - 2.0).abs() < 1e-15);
        // and about y takes x to -z
        let q = Quaternion::of([0.0, h, 0.0, h]);
        assert!((q.rotate_z(&v) + 1.0).abs() < 1e-15);
    }

    #[test]
    fn every_definition_resolves() {
        for (name, _) in MSG_FILES {
            schema_text(name).unwrap();
        }
        let s = schema_text("nav_msgs/msg/Odometry").unwrap();
        for dep in [
            "std_msgs/msg/Header",
            "builtin_interfaces/msg/Time",
            "geometry_msgs/msg/PoseWithCovariance",
            "geometry_msgs/msg/Pose",
            "geometry_msgs/msg/Point",
            "geometry_msgs/msg/Quaternion",
            "geometry_msgs/msg/TwistWithCovariance",
            "geometry_msgs/msg/Twist",
            "geometry_msgs/msg/Vector3",
        ] {
            assert_eq!(
                s.matches(&format!("MSG: {dep}\n")).count(),
                1,
                "{dep} in\n{s}"
            );
        }
        // constants are not dependencies
        let a = schema_text("twin_msgs/msg/ApproachCommand").unwrap();
        assert!(
            a.contains("uint8 MODE_VELOCITY=0") && a.contains("MSG: geometry_msgs/msg/Vector3")
        );
    }

    #[test]
    fn arm_state_field_order_is_the_published_one() {
        let t = msg_text("twin_msgs/msg/ArmState").unwrap();
        let fields: Vec<&str> = t
            .lines()
            .map(|l| l.split('#').next().unwrap().trim())
            .filter(|l| !l.is_empty())
            .collect();
        assert_eq!(
            fields,
            [
                "std_msgs/Header header",
                "float64 compression_m",
                "float64 spring_force_n",
                "bool engaged"
            ]
        );
    }

    #[test]
    fn cdr_layout_matches_hand_encoding() {
        // ArmState: header(stamp sec, nanosec, frame_id "a"), then f64 aligned to 8 (relative to body start)
        let m = ArmState {
            header: Header::new(1_500_000_000, "a"),
            compression_m: 0.25,
            spring_force_n: 67.0,
            engaged: true,
        };
        let b = to_cdr(&m).unwrap();
        let mut e = vec![0u8, 1, 0, 0];
        e.extend(1i32.to_le_bytes());
        e.extend(500_000_000u32.to_le_bytes());
        e.extend(2u32.to_le_bytes());
        e.extend(b"a\0");
        e.extend([0u8; 2]); // pad 14 -> 16
        e.extend(0.25f64.to_le_bytes());
        e.extend(67.0f64.to_le_bytes());
        e.push(1);
        assert_eq!(b, e);
        let back: ArmState = from_cdr(&b).unwrap();
        assert_eq!(back, m);
    }
}
