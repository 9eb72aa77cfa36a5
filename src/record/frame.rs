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

/// A sensor_msgs/Imu covariance for a quantity not measured.
const NO_ESTIMATE: [f64; 9] = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

impl Frame {
    /// The six-degree-of-freedom channels where the sample has them (the
    /// DEM touchdown): the bus's pose (x, y, attitude) and its twist in the
    /// child frame (nav_msgs: `spacecraft_bus`), the IMU's angular rate
    /// (exact: covariance 0) and specific force in the bus frame, the
    /// wrench's force and torque (about the head's centre of mass) in the
    /// head frame.
    fn with_rigid(mut self, s: &Sample) -> Self {
        if let Some(r) = &s.rigid {
            self.wrench.wrench.force = Vector3::of(r.head_force_n);
            self.wrench.wrench.torque = Vector3::of(r.head_torque_nm);
            let pose = &mut self.odom.pose.pose;
            pose.position.x = r.bus_xy_m[0];
            pose.position.y = r.bus_xy_m[1];
            pose.orientation = Quaternion::of(r.attitude);
            self.odom.twist.twist.linear = Vector3::of(r.bus_velocity_body_mps);
            self.odom.twist.twist.angular = Vector3::of(r.bus_angular_velocity_body_rps);
            self.imu.angular_velocity = Vector3::of(r.bus_angular_velocity_body_rps);
            self.imu.angular_velocity_covariance = [0.0; 9];
            self.imu.linear_acceleration = Vector3::of(r.specific_force_body_mps2);
        }
        self
    }

    /// The covariances of measured values (REP 145, the model's vertical
    /// channels): the pose's and the twist's z variance from the position
    /// and velocity noise, the IMU's z acceleration variance from its noise
    /// (its bias, a constant, is not in a covariance). Truth (no sensors)
    /// keeps zeros: it is exact. The IMU's orientation and angular rate are
    /// never measured (element 0 of their covariances is -1).
    pub fn with_noise(mut self, noise: Option<&crate::telemetry::Measured>) -> Self {
        if let Some(n) = noise {
            // row-major 6x6 over (x, y, z, rot x, rot y, rot z): z is 2
            self.odom.pose.covariance[2 * 6 + 2] = n.position_noise_m * n.position_noise_m;
            self.odom.twist.covariance[2 * 6 + 2] = n.velocity_noise_mps * n.velocity_noise_mps;
            // row-major 3x3
            self.imu.linear_acceleration_covariance[2 * 3 + 2] =
                n.accel_noise_mps2 * n.accel_noise_mps2;
        }
        self
    }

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
                // the model's IMU gives neither an orientation nor an
                // angular rate: element 0 of their covariances is -1, as
                // sensor_msgs/Imu asks for "no estimate" (not 0: exact)
                orientation: Quaternion::default(),
                orientation_covariance: NO_ESTIMATE,
                angular_velocity: Vector3::default(),
                angular_velocity_covariance: NO_ESTIMATE,
                linear_acceleration: Vector3::z(s.bus_specific_force_z_mps2),
                linear_acceleration_covariance: [0.0; 9],
            },
        }
        .with_rigid(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::Measured;

    #[test]
    fn measured_values_carry_their_noise_as_covariance() {
        let s = Sample::example(0.5);
        let truth = Frame::of(&s).with_noise(None);
        assert_eq!(truth, Frame::of(&s), "truth is exact: zero covariances");
        // the flight-like levels (sensors::Sensors::FLIGHT): 1 cm, 1 mm/s, 2 mm/s^2
        let flight = Measured {
            flight_like: true,
            position_noise_m: 0.01,
            velocity_noise_mps: 1e-3,
            accel_noise_mps2: 2e-3,
        };
        let f = Frame::of(&s).with_noise(Some(&flight));
        let (p, t) = (&f.odom.pose.covariance, &f.odom.twist.covariance);
        assert_eq!(p[14], 0.01 * 0.01);
        assert_eq!(t[14], 1e-3 * 1e-3);
        assert_eq!(f.imu.linear_acceleration_covariance[8], 2e-3 * 2e-3);
        // nothing else: the model is vertical
        let mut others = p.iter().chain(t).enumerate().filter(|(k, _)| k % 36 != 14);
        assert!(others.all(|(_, v)| *v == 0.0));
        assert_eq!(
            f.imu.linear_acceleration_covariance.iter().sum::<f64>(),
            4e-6
        );
        // what the IMU does not measure says so, with or without noise
        for g in [&truth, &f] {
            assert_eq!(g.imu.orientation_covariance, NO_ESTIMATE);
            assert_eq!(g.imu.angular_velocity_covariance, NO_ESTIMATE);
        }
    }
}
