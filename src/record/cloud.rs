//! The DEM grains as `sensor_msgs/msg/PointCloud2` (`/dem/grains`): one
//! point per grain in the `surface` frame, fields `x`, `y`, `z` (m),
//! `radius` (m) and `speed` (m/s), each FLOAT32 little-endian, 20 bytes a
//! point, unordered (height 1). Foxglove's and RViz's point cloud displays
//! read it as it is (colour by `speed`). The engine's f64 values are
//! rounded to f32 here: a tenth of a micrometre at a metre, for viewing;
//! the bag's telemetry keeps full precision.

use super::msgs::{Header, PointCloud2, PointField};
use super::topics::SURFACE_FRAME;
use crate::telemetry::Grains;

/// The fields of a grain point, in order.
pub const FIELDS: [&str; 5] = ["x", "y", "z", "radius", "speed"];

/// The cloud of `g` stamped `stamp_ns`.
pub fn grain_cloud(stamp_ns: i64, g: &Grains<'_>) -> PointCloud2 {
    let n = g.pos.len();
    let step = 4 * FIELDS.len();
    let mut data = Vec::with_capacity(n * step);
    for k in 0..n {
        let x = g.pos[k] - g.origin;
        for v in [x.x, x.y, x.z, g.radius[k], g.vel[k].norm()] {
            data.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    PointCloud2 {
        header: Header::new(stamp_ns, SURFACE_FRAME),
        height: 1,
        width: n as u32,
        fields: FIELDS
            .iter()
            .enumerate()
            .map(|(i, name)| PointField {
                name: name.to_string(),
                offset: 4 * i as u32,
                datatype: PointField::FLOAT32,
                count: 1,
            })
            .collect(),
        is_bigendian: false,
        point_step: step as u32,
        row_step: (n * step) as u32,
        data,
        is_dense: true,
    }
}

/// When the next cloud is due, at `hz` from the run's start: the first
/// output sample at or after each multiple of 1/hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudRate {
    every_ns: i64,
    next_ns: i64,
}

impl CloudRate {
    /// None for a rate of 0 (no clouds).
    pub fn new(hz: f64) -> Option<Self> {
        (hz > 0.0 && hz.is_finite()).then(|| CloudRate {
            every_ns: ((1e9 / hz).round() as i64).max(1),
            next_ns: 0,
        })
    }
    pub fn due(&self, stamp_ns: i64) -> bool {
        stamp_ns >= self.next_ns
    }
    /// A cloud stamped `stamp_ns` was sent: the next at the multiple after it.
    pub fn sent(&mut self, stamp_ns: i64) {
        self.next_ns = (stamp_ns.div_euclid(self.every_ns) + 1) * self.every_ns;
    }
    pub fn next_ns(&self) -> i64 {
        self.next_ns
    }
    pub fn set_next_ns(&mut self, ns: i64) {
        self.next_ns = ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    #[test]
    fn a_cloud_holds_each_grain_in_the_surface_frame() {
        let pos = [Vec3::new(1.0, 2.0, 0.5), Vec3::new(1.5, 2.0, 0.25)];
        let vel = [Vec3::new(0.0, 3.0, 4.0), Vec3::zeros()];
        let radius = [0.01, 0.02];
        let g = Grains {
            origin: Vec3::new(1.0, 2.0, 0.5),
            pos: &pos,
            vel: &vel,
            radius: &radius,
        };
        let c = grain_cloud(1_500_000_000, &g);
        assert_eq!(
            (c.width, c.height, c.point_step, c.row_step),
            (2, 1, 20, 40)
        );
        assert_eq!(c.data.len(), 40);
        assert_eq!(c.header.frame_id, "surface");
        let f = |b: &[u8], k: usize| f32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap());
        let p0: Vec<f32> = (0..5).map(|k| f(&c.data[..20], k)).collect();
        let p1: Vec<f32> = (0..5).map(|k| f(&c.data[20..], k)).collect();
        assert_eq!(p0, [0.0, 0.0, 0.0, 0.01, 5.0]);
        assert_eq!(p1, [0.5, 0.0, -0.25, 0.02, 0.0]);
        let names: Vec<_> = c.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, FIELDS);
        // it survives CDR both ways
        let back: PointCloud2 =
            super::super::msgs::from_cdr(&super::super::msgs::to_cdr(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn the_rate_takes_the_first_sample_at_or_after_each_period() {
        let mut r = CloudRate::new(5.0).unwrap();
        let mut sent = vec![];
        for k in 0..100 {
            let ns = k * 30_000_000; // samples every 30 ms
            if r.due(ns) {
                r.sent(ns);
                sent.push(ns / 1_000_000);
            }
        }
        assert_eq!(
            sent,
            [0, 210, 420, 600, 810, 1020, 1200, 1410, 1620, 1800, 2010, 2220, 2400, 2610, 2820]
        );
        assert!(CloudRate::new(0.0).is_none());
    }
}
