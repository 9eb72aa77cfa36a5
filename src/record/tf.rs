//! The lander's tf tree, as the bags record it and the node publishes it:
//! `/tf_static` for the joints that do not move (the URDF's fixed joints),
//! `/tf` for what does: the bus in the world frame (`surface`, from the bus
//! pose of odometry) and the spring joint (from the arm compression).
//!
//! Frames are the URDF's links (a URDF whose bus and head links are not
//! `spacecraft_bus` and `tagsam_head`, the names the messages use, gets no
//! tf: a warning says so); the world frame `surface` (z = 0 on the
//! mean surface, z up) plays REP 105's `odom` role: fixed to the asteroid,
//! the bus pose in it continuous. There is no `map` above it: the twin is
//! its own truth (a flight-like bag's tf follows its noisy odometry, as the
//! odometry does).

use super::msgs::{Header, Quaternion, TfMessage, Transform, TransformStamped, Vector3};
use super::topics::SURFACE_FRAME;
use crate::telemetry::Sample;
use nalgebra::{UnitQuaternion, Vector3 as V3};

/// A joint's place in its parent link: the URDF `<origin>`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pose {
    xyz: V3<f64>,
    rot: UnitQuaternion<f64>,
}

impl Pose {
    fn of(o: &urdf_rs::Pose) -> Self {
        let (x, r) = (o.xyz.0, o.rpy.0);
        Pose {
            xyz: V3::new(x[0], x[1], x[2]),
            // URDF's rpy: roll about x, pitch about y, yaw about z, fixed
            // axes (R = Rz Ry Rx), nalgebra's from_euler_angles
            rot: UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        }
    }

    fn transform(&self) -> Transform {
        let q = self.rot.quaternion();
        Transform {
            translation: Vector3 {
                x: self.xyz.x,
                y: self.xyz.y,
                z: self.xyz.z,
            },
            rotation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
}

/// A joint as tf sees it: parent link, child link, origin.
#[derive(Debug, Clone, PartialEq)]
struct Edge {
    parent: String,
    child: String,
    origin: Pose,
}

/// The frame tree of a lander URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct TfTree {
    /// the link no joint has as its child: the bus
    root: String,
    /// every joint but the spring, at its origin (a non-fixed one other
    /// than the spring has no state in the twin: it stays at position 0)
    statics: Vec<Edge>,
    /// the spring joint and its axis (unit, in the joint frame)
    spring: Edge,
    axis: V3<f64>,
}

/// A URDF the tree cannot be made from.
#[derive(Debug, thiserror::Error)]
#[error("URDF: {0}")]
pub struct TfError(pub String);

impl TfTree {
    /// The tree of a URDF whose prismatic spring joint is `spring_joint`
    /// (the lander model has checked the rest).
    pub fn from_urdf(text: &str, spring_joint: &str) -> Result<Self, TfError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| TfError(e.to_string()))?;
        let children: Vec<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !children.contains(l))
            .collect();
        let [root] = roots[..] else {
            return Err(TfError(format!(
                "a tf tree needs exactly one root link (the bus); this URDF has {}: {roots:?}",
                roots.len()
            )));
        };
        let edge = |j: &urdf_rs::Joint| Edge {
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            origin: Pose::of(&j.origin),
        };
        let spring = robot
            .joints
            .iter()
            .find(|j| j.name == spring_joint)
            .ok_or_else(|| TfError(format!("no joint named `{spring_joint}` (the spring)")))?;
        // the messages' frames are the twin's names for these links
        use super::topics::{BUS_FRAME, HEAD_FRAME};
        if root != BUS_FRAME || spring.child.link != HEAD_FRAME {
            return Err(TfError(format!(
                "its bus and head links are `{root}` and `{}`, the twin's messages name them `{BUS_FRAME}` and `{HEAD_FRAME}`: rename the links for a tf tree",
                spring.child.link
            )));
        }
        let a = spring.axis.xyz.0;
        let axis = V3::new(a[0], a[1], a[2]);
        if !(axis.norm() > 0.0) {
            return Err(TfError(format!(
                "joint `{spring_joint}`: <axis xyz> is zero"
            )));
        }
        Ok(TfTree {
            root: root.to_string(),
            statics: robot
                .joints
                .iter()
                .filter(|j| j.name != spring_joint)
                .map(edge)
                .collect(),
            spring: edge(spring),
            axis: axis.normalize(),
        })
    }

    /// The bus link (the tree's root): odometry's child frame.
    pub fn root(&self) -> &str {
        &self.root
    }

    /// The head link (the spring joint's child).
    pub fn head(&self) -> &str {
        &self.spring.child
    }

    /// `/tf_static`: every joint but the spring, stamped at the start.
    pub fn static_message(&self) -> TfMessage {
        TfMessage {
            transforms: self
                .statics
                .iter()
                .map(|e| stamped(0, &e.parent, &e.child, e.origin.transform()))
                .collect(),
        }
    }

    /// `/tf` for a sample: the bus in the world frame (its pose as
    /// odometry gives it: height `bus_z_m`, upright, or in six degrees of
    /// freedom where the sample has them) and the head on the spring joint
    /// at position `compression_m` along its axis.
    pub fn moving_message(&self, s: &Sample) -> TfMessage {
        let ns = s.stamp_ns;
        let bus = match &s.rigid {
            None => Transform {
                translation: Vector3::z(s.bus_z_m),
                rotation: Quaternion::default(),
            },
            Some(r) => Transform {
                translation: Vector3::of([r.bus_xy_m[0], r.bus_xy_m[1], s.bus_z_m]),
                rotation: Quaternion::of(r.attitude),
            },
        };
        let o = &self.spring.origin;
        let head = Pose {
            xyz: o.xyz + o.rot * (self.axis * s.compression_m),
            rot: o.rot,
        };
        TfMessage {
            transforms: vec![
                stamped(ns, SURFACE_FRAME, &self.root, bus),
                stamped(
                    ns,
                    &self.spring.parent,
                    &self.spring.child,
                    head.transform(),
                ),
            ],
        }
    }
}

fn stamped(ns: i64, parent: &str, child: &str, transform: Transform) -> TransformStamped {
    TransformStamped {
        header: Header::new(ns, parent),
        child_frame_id: child.to_string(),
        transform,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(stamp_ns: i64, bus_z_m: f64, compression_m: f64) -> Sample {
        Sample {
            t: stamp_ns as f64 * 1e-9,
            stamp_ns,
            ground_force_n: 0.0,
            compression_m,
            compression_rate_mps: 0.0,
            spring_force_n: 0.0,
            engaged: false,
            bus_z_m,
            bus_vz_mps: 0.0,
            bus_az_mps2: 0.0,
            bus_specific_force_z_mps2: 0.0,
            head_z_m: 0.0,
            head_vz_mps: 0.0,
            thrust_n: 0.0,
            rigid: None,
        }
    }

    fn tree() -> TfTree {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/osiris_rex.urdf"))
                .unwrap();
        TfTree::from_urdf(&text, "tagsam_compression").unwrap()
    }

    #[test]
    fn the_lander_tree_has_the_urdf_links() {
        let t = tree();
        assert_eq!(t.root(), "spacecraft_bus");
        assert_eq!(t.head(), "tagsam_head");
        let st = t.static_message();
        assert_eq!(st.transforms.len(), 1);
        let m = &st.transforms[0];
        assert_eq!(
            (m.header.frame_id.as_str(), m.child_frame_id.as_str()),
            ("spacecraft_bus", "tagsam_arm")
        );
        assert_eq!(m.transform.translation.z, -0.5);
        assert_eq!(m.transform.rotation, Quaternion::default());
    }

    /// Composing /tf gives the head's height that odometry and the arm
    /// state imply: bus z - 0.5 (arm mount) - 1.0 (arm) + compression.
    #[test]
    fn composing_tf_gives_the_head_height() {
        let t = tree();
        let s = sample(1_500_000_000, 1.734, 0.0625);
        let m = t.moving_message(&s);
        assert_eq!(m.transforms[0].header.frame_id, "surface");
        assert_eq!(m.transforms[0].child_frame_id, "spacecraft_bus");
        assert_eq!(m.transforms[0].header.stamp.sec, 1);
        assert_eq!(m.transforms[1].header.frame_id, "tagsam_arm");
        assert_eq!(m.transforms[1].child_frame_id, "tagsam_head");
        let st = t.static_message();
        let z = m.transforms[0].transform.translation.z
            + st.transforms[0].transform.translation.z
            + m.transforms[1].transform.translation.z;
        assert!((z - (1.734 - 0.5 - 1.0 + 0.0625)).abs() < 1e-12, "{z}");
    }

    /// A rotated joint origin: the rpy convention (fixed axes, R = Rz Ry
    /// Rx) and the axis taken in the joint frame.
    #[test]
    fn a_rotated_origin_moves_the_child_along_the_rotated_axis() {
        let urdf = r#"<robot name="r">
  <link name="spacecraft_bus"/><link name="tagsam_head"/>
  <joint name="s" type="prismatic"><parent link="spacecraft_bus"/><child link="tagsam_head"/>
    <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1" effort="1" velocity="1"/></joint>
</robot>"#;
        let t = TfTree::from_urdf(urdf, "s").unwrap();
        let s = sample(0, 0.0, 0.25);
        let tr = t.moving_message(&s).transforms[1].transform;
        // yaw 90 deg turns the joint's x axis onto the parent's y
        assert!((tr.translation.x - 1.0).abs() < 1e-12);
        assert!((tr.translation.y - 0.25).abs() < 1e-12);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((tr.rotation.z - h).abs() < 1e-12 && (tr.rotation.w - h).abs() < 1e-12);
        assert!(TfTree::from_urdf(urdf, "nope").is_err());
        let two_roots = urdf.replace(
            "<link name=\"tagsam_head\"/>",
            "<link name=\"tagsam_head\"/><link name=\"c\"/>",
        );
        let e = TfTree::from_urdf(&two_roots, "s").unwrap_err().to_string();
        assert!(e.contains("exactly one root"), "{e}");
        let renamed = urdf.replace("tagsam_head", "head");
        let e = TfTree::from_urdf(&renamed, "s").unwrap_err().to_string();
        assert!(e.contains("rename the links"), "{e}");
    }
}
