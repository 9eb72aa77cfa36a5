//! The messages of one output sample, as the bag records them and the ROS
//! node publishes them: one place decides the layout for both.

use super::msgs::*;
use super::topics::*;
use crate::telemetry::Sample;

/// Every per-sample message of the twin's topic layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub clock: Clock,
    pub wrench: WrenchStamped,
    pub arm: ArmState,
    pub joints: JointState,
    pub odom: Odometry,
    pub imu: Imu,
}

impl Frame {
    pub fn of(s: &Sample) -> Self {
        let ns = s.stamp_ns;
        Frame {
            clock: Clock {
                clock: Time::from_nanos(ns),
            },
            wrench: WrenchStamped {
                header: Header::new(ns, HEAD_FRAME),
                wrench: Wrench {
                    force: Vector3::z(s.ground_force_n),
                    torque: Vector3::default(),
                },
            },
            arm: ArmState {
                header: Header::new(ns, HEAD_FRAME),
                compression_m: s.compression_m,
                spring_force_n: s.spring_force_n,
                engaged: s.engaged,
            },
            joints: JointState {
                header: Header::new(ns, BUS_FRAME),
                name: vec![SPRING_JOINT.to_string()],
                position: vec![s.compression_m],
                velocity: vec![s.compression_rate_mps],
                effort: vec![s.spring_force_n],
            },
            odom: Odometry {
                header: Header::new(ns, SURFACE_FRAME),
                child_frame_id: BUS_FRAME.into(),
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Vector3::z(s.bus_z_m),
                        orientation: Quaternion::default(),
                    },
                    covariance: [0.0; 36],
                },
                twist: TwistWithCovariance {
                    twist: Twist {
                        linear: Vector3::z(s.bus_vz_mps),
                        angular: Vector3::default(),
                    },
                    covariance: [0.0; 36],
                },
            },
            imu: Imu {
                header: Header::new(ns, BUS_FRAME),
                orientation: Quaternion::default(),
                orientation_covariance: [0.0; 9],
                angular_velocity: Vector3::default(),
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration: Vector3::z(s.bus_specific_force_z_mps2),
                linear_acceleration_covariance: [0.0; 9],
            },
        }
    }
}
