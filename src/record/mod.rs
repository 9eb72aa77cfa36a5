//! MCAP bags in the rosbag2 convention: writing a run, reading any bag.
//!
//! Owns: the topic layout ([`topics`]), the writer ([`BagWriter`], an
//! [`Observer`](crate::telemetry::Observer)), the reader ([`read_bag`]) and the
//! message types and schema texts ([`msgs`]).
//! Profile `ros2`, `ros2msg` schemas generated from `msgs/`, `cdr` messages
//! with the 4-byte encapsulation header, zstd chunks with CRCs. The writer
//! closes a chunk and flushes the file every second of simulated time, so a
//! run killed mid-way leaves a bag whose complete chunks are readable.
//! What a bag records of its run comes in the run's header
//! ([`RunHeader`](crate::telemetry::RunHeader)): the scenario as text and
//! JSON, the lander's URDF, the grain-cloud rate, and whether the samples
//! are measured (the noise a bag's covariances state; the noise itself is
//! applied before the writer, by `sensors::Noisy`).
//! May use: `telemetry` (samples, the header, the observer trait), `state`
//! (checkpoints), `dem` and `math` (the VTK snapshots).

pub mod cloud;
pub mod dynamic;
mod frame;
pub mod msgs;
mod reader;
pub mod tf;
pub mod vtk;
mod writer;

pub use frame::Frame;
pub use reader::{
    read_bag, read_raw, stamp_s, ArmPoint, BagData, BagError, RawBag, RawChannel, TopicInfo,
};
pub use writer::{BagWriter, WriteError};

/// Topic names and types the twin writes.
pub mod topics {
    pub const WRENCH: &str = "/tag/wrench";
    pub const ARM_STATE: &str = "/tag/arm_state";
    pub const JOINT_STATES: &str = "/joint_states";
    pub const ODOM: &str = "/spacecraft/odom";
    pub const IMU: &str = "/spacecraft/imu";
    pub const CLOCK: &str = "/clock";
    pub const ROBOT_DESCRIPTION: &str = "/robot_description";
    /// tf2_msgs/TFMessage: the moving frames (the bus in `surface`, the spring joint)
    pub const TF: &str = "/tf";
    /// tf2_msgs/TFMessage, transient local: the fixed joints of the URDF
    pub const TF_STATIC: &str = "/tf_static";
    pub const SCENARIO: &str = "/twin/scenario";
    /// sensor_msgs/PointCloud2: the DEM grains in `surface` (record::cloud), at `[dem] grains_hz`
    pub const GRAINS: &str = "/dem/grains";
    /// GNC commands to the twin (`twin node` subscribes; its bags record the accepted ones)
    pub const APPROACH_CMD: &str = "/tag/approach_cmd";
    /// twin_msgs/RegolithEstimate, transient local: the live estimate (`twin estimate`)
    pub const REGOLITH_ESTIMATE: &str = "/twin/regolith_estimate";
    /// geometry_msgs/TwistStamped: hold the bus's vertical velocity (`twin node`)
    pub const CMD_VEL: &str = "/spacecraft/cmd_vel";
    /// geometry_msgs/WrenchStamped: the bus's vertical thrust (`twin node`)
    pub const CMD_THRUST: &str = "/spacecraft/cmd_thrust";
    /// std_msgs/Empty: restart the touchdown (`twin node`)
    pub const RESET: &str = "/twin/reset";
    /// frame of the wrench
    pub const HEAD_FRAME: &str = "tagsam_head";
    /// the world frame: surface at z = 0, z up (REP 105's `odom` role: record::tf)
    pub const SURFACE_FRAME: &str = "surface";
    /// the bus link of the URDF (odometry's child frame, the IMU's frame)
    pub const BUS_FRAME: &str = "spacecraft_bus";
    pub const SPRING_JOINT: &str = "tagsam_compression";
}

/// QoS profile YAML as rosbag2 writes it in `offered_qos_profiles`.
/// reliability: 1 reliable, 2 best effort; durability: 1 transient local, 2 volatile.
pub fn qos_yaml(reliable: bool, transient_local: bool) -> String {
    let inf = "\n    sec: 9223372036\n    nsec: 854775807";
    format!(
        "- history: 3\n  depth: 0\n  reliability: {}\n  durability: {}\n  deadline:{inf}\n  lifespan:{inf}\n  liveliness: 1\n  liveliness_lease_duration:{inf}\n  avoid_ros_namespace_conventions: false",
        if reliable { 1 } else { 2 },
        if transient_local { 1 } else { 2 }
    )
}
