//! Time series of a touchdown: what the head feels, what the arm does, where
//! the bus is. Owns: the per-sample record ([`Sample`]), the run summary
//! ([`Summary`]) and plain-text renderings of both; what watches a run
//! ([`Observer`]) and what it is told when the run starts ([`RunHeader`]).
//! May use: `math`, `state`.

use crate::math::{Real, Vec3};
use crate::state::{StateReader, StateWriter};
use serde::Serialize;

/// Error type observers return.
pub type ObserverError = Box<dyn std::error::Error + Send + Sync>;

/// What an observer is told when a run starts: everything a recorder
/// writes besides the samples (the step loop makes it from the scenario).
#[derive(Debug, Clone, PartialEq)]
pub struct RunHeader {
    /// the scenario's name
    pub name: String,
    /// the text of the file it came from
    pub source: String,
    /// the resolved scenario, as pretty JSON
    pub resolved_json: String,
    /// output samples per simulated second
    pub output_rate_hz: Real,
    /// the run's seed
    pub seed: u64,
    /// a lander's URDF and the name of its spring joint (None: a free impactor)
    pub lander: Option<LanderText>,
    /// the grains' point-cloud rate of a model with grains, Hz (0: none)
    pub grains_hz: Option<Real>,
    /// what the samples are: exact (None) or measured with this noise
    /// (set by the sensor-noise adapter, `sensors::Noisy`)
    pub measured: Option<Measured>,
}

/// A lander's description as its URDF text gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct LanderText {
    pub urdf_text: String,
    pub spring_joint: String,
}

/// What measured samples declare: the noise (1 sigma per sample) that
/// message covariances state, and whether only what a spacecraft measures
/// is to be written (odometry, IMU, arm state: no truth beside them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    pub flight_like: bool,
    pub position_noise_m: Real,
    pub velocity_noise_mps: Real,
    pub accel_noise_mps2: Real,
}

impl RunHeader {
    /// Only what a spacecraft measures is to be written.
    pub fn flight_like(&self) -> bool {
        self.measured.is_some_and(|m| m.flight_like)
    }
}

/// Something that watches a run. Every method has a do-nothing default;
/// errors stop the run, and `finish` is always called and checked.
pub trait Observer {
    fn start(&mut self, _header: &RunHeader) -> Result<(), ObserverError> {
        Ok(())
    }
    fn sample(&mut self, _s: &Sample) -> Result<(), ObserverError> {
        Ok(())
    }
    /// Whether this observer takes the grains of the sample stamped
    /// `stamp_ns` (models with grains: a bag's or a node's point cloud rate).
    fn wants_grains(&self, _stamp_ns: i64) -> bool {
        false
    }
    /// The grains of the sample stamped `stamp_ns`, after its `sample`.
    fn grains(&mut self, _stamp_ns: i64, _g: &Grains<'_>) -> Result<(), ObserverError> {
        Ok(())
    }
    fn finish(&mut self, _summary: &Summary) -> Result<(), ObserverError> {
        Ok(())
    }
    /// Write what the observer needs to go on after a resume (checkpoints;
    /// by default nothing: an observer that keeps no state across samples).
    fn save_state(&mut self, _w: &mut StateWriter) -> Result<(), ObserverError> {
        Ok(())
    }
    /// Put back what [`Observer::save_state`] wrote; called after `start`.
    fn restore_state(&mut self, _r: &mut StateReader<'_>) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// An observer borrowed is an observer (adapters can wrap a borrowed one).
impl<T: Observer + ?Sized> Observer for &mut T {
    fn start(&mut self, h: &RunHeader) -> Result<(), ObserverError> {
        (**self).start(h)
    }
    fn sample(&mut self, s: &Sample) -> Result<(), ObserverError> {
        (**self).sample(s)
    }
    fn wants_grains(&self, stamp_ns: i64) -> bool {
        (**self).wants_grains(stamp_ns)
    }
    fn grains(&mut self, stamp_ns: i64, g: &Grains<'_>) -> Result<(), ObserverError> {
        (**self).grains(stamp_ns, g)
    }
    fn finish(&mut self, summary: &Summary) -> Result<(), ObserverError> {
        (**self).finish(summary)
    }
    fn save_state(&mut self, w: &mut StateWriter) -> Result<(), ObserverError> {
        (**self).save_state(w)
    }
    fn restore_state(&mut self, r: &mut StateReader<'_>) -> Result<(), ObserverError> {
        (**self).restore_state(r)
    }
}

/// One output sample, SI units, z up, surface at z = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// simulation time, s
    pub t: Real,
    /// the same time in integer nanoseconds (message stamps)
    pub stamp_ns: i64,
    /// vertical force of the regolith on the head (upward positive), N
    pub ground_force_n: Real,
    /// arm compression, m
    pub compression_m: Real,
    /// rate of compression, m/s
    pub compression_rate_mps: Real,
    /// compressive force through the arm, N
    pub spring_force_n: Real,
    /// the arm spring is engaged (stroking, or held off its 0 stop)
    pub engaged: bool,
    /// height of the bus centre of mass, m
    pub bus_z_m: Real,
    /// bus vertical velocity, m/s
    pub bus_vz_mps: Real,
    /// bus vertical acceleration, m/s^2
    pub bus_az_mps2: Real,
    /// what a bus accelerometer reads (specific force a - g), m/s^2
    pub bus_specific_force_z_mps2: Real,
    /// height of the head's lowest point, m (negative inside the bed)
    pub head_z_m: Real,
    /// head vertical velocity, m/s
    pub head_vz_mps: Real,
    /// thrust on the bus, N
    pub thrust_n: Real,
    /// the bus and the head's load in six degrees of freedom (models that
    /// have them: the DEM touchdown; None for the vertical reduced-order model)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rigid: Option<Rigid>,
}

/// The bus's state and the head's load in six degrees of freedom. The bus
/// frame is the URDF's bus link (upright at the start: identity attitude);
/// the head's frame has the bus's axes (the arm is rigid in the URDF's
/// tree, the spring joint prismatic along it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rigid {
    /// the bus's horizontal position in `surface` (its start above the
    /// bed's centre is x = y = 0), m; z is [`Sample::bus_z_m`]
    pub bus_xy_m: [Real; 2],
    /// the bus frame's attitude in `surface` (x, y, z, w)
    pub attitude: [Real; 4],
    /// the bus's velocity in the bus frame, m/s (nav_msgs' child-frame twist)
    pub bus_velocity_body_mps: [Real; 3],
    /// the bus's angular velocity in the bus frame, rad/s
    pub bus_angular_velocity_body_rps: [Real; 3],
    /// what a bus accelerometer reads (a - g) in the bus frame, m/s^2
    pub specific_force_body_mps2: [Real; 3],
    /// the regolith's force on the head in the head frame, N
    pub head_force_n: [Real; 3],
    /// the regolith's torque on the head about its centre of mass, in the
    /// head frame, N m
    pub head_torque_nm: [Real; 3],
}

/// The grains of a model with grains at one output sample: positions in
/// the model's coordinates, and where the `surface` frame's origin (the
/// bus's start above the mean surface, z = 0 on it) lies in them.
#[derive(Debug, Clone, Copy)]
pub struct Grains<'a> {
    pub origin: Vec3,
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub radius: &'a [Real],
}

impl Sample {
    /// Depth of the head's lowest point below the initial surface, m (0 above it).
    pub fn depth_m(&self) -> Real {
        (-self.head_z_m).max(0.0)
    }
}

#[cfg(test)]
impl Sample {
    /// A vertical sample at `t` (for tests): the bus at 1.6 m descending
    /// at 0.1 m/s, the head 0.1 m up, 1 N on it, the arm at 1 cm.
    pub(crate) fn example(t: Real) -> Sample {
        Sample {
            t,
            stamp_ns: (t * 1e9).round() as i64,
            ground_force_n: 1.0,
            compression_m: 0.01,
            compression_rate_mps: 0.0,
            spring_force_n: 0.0,
            engaged: false,
            bus_z_m: 1.6,
            bus_vz_mps: -0.1,
            bus_az_mps2: 0.0,
            bus_specific_force_z_mps2: 0.0,
            head_z_m: 0.1,
            head_vz_mps: -0.1,
            thrust_n: 0.0,
            rigid: None,
        }
    }
}

/// How the touchdown ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The head sank in without triggering the arm spring.
    Penetrated,
    /// The surface was strong enough to engage the arm spring (which may then push the bus back up).
    Resisted,
    /// The head left the surface moving upward before any back-away burn, without the spring engaging.
    Bounced,
    /// The impactor never reached the surface.
    NoContact,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Penetrated => "penetrated",
            Outcome::Resisted => "resisted",
            Outcome::Bounced => "bounced",
            Outcome::NoContact => "no_contact",
        }
    }
}

/// The numbers a run is judged by. Depths are of the head's lowest point
/// below the initial surface; times from t = 0 unless stated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub model: String,
    pub law: String,
    /// largest regolith force on the head, N
    pub peak_force_n: Real,
    /// when it occurred, s
    pub peak_force_time_s: Real,
    pub max_depth_m: Real,
    /// depth 1 s after first contact (None if the run ended before)
    pub depth_at_1s_m: Option<Real>,
    /// depth at the end of the run (0 once the head has left the surface)
    pub final_depth_m: Real,
    pub max_arm_compression_m: Real,
    /// total time the spring was engaged, s
    pub spring_engaged_s: Real,
    /// downward bus speed when the burn started (positive = descending)
    pub bus_speed_at_backaway_mps: Option<Real>,
    /// first contact, s
    pub contact_time_s: Option<Real>,
    /// back-away burn start, s
    pub backaway_time_s: Option<Real>,
    /// after first contact, when the bus's vertical velocity first turned
    /// upward (the touchdown's end of descent), s
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bus_reversal_time_s: Option<Real>,
    /// total time the head touched the ground (ROM: below the surface; DEM: grains on it), s
    pub contact_duration_s: Real,
    pub outcome: Outcome,
    /// integration step, s
    pub timestep_s: Real,
    pub steps: u64,
    pub samples: u64,
    /// simulated time, s
    pub simulated_s: Real,
    /// the run stopped early (Ctrl-C)
    pub interrupted: bool,
    /// the bag written, if any
    pub bag: Option<String>,
    /// DEM: the largest grain overlap over the smaller radius in the run
    /// (how soft the springs were; the run stops above the scenario's limit)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_overlap_fraction: Option<Real>,
    /// DEM: the grains in the bed
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grains: Option<u32>,
    /// DEM: the largest number of grain centres inside the head's volume
    /// (the convex hull of its collision surfaces) at an output sample
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grains_in_head: Option<u32>,
    /// DEM: their mass at that sample, kg
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_in_head_kg: Option<Real>,
    /// DEM: the grains' normal stiffness, N/m
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_n_n_per_m: Option<Real>,
    /// DEM: the sound speed of the typical grain at that stiffness (eq. 4), m/s
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sound_speed_mps: Option<Real>,
    /// DEM: what each collision element of the head carried
    #[serde(skip_serializing_if = "Option::is_none")]
    pub head_parts: Option<Vec<HeadPart>>,
}

/// The load one collision element of the head (a URDF `<collision>`)
/// carried over a DEM run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeadPart {
    /// the `<collision name>`
    pub name: String,
    /// largest upward grain force on it, N
    pub peak_force_z_n: Real,
    /// largest magnitude of the grain force on it, N
    pub peak_force_n: Real,
    /// largest number of grains touching it at once
    pub max_contacts: u32,
}

/// What a model with a head of grains reports beyond the common summary.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HeadReport {
    /// grains in the bed
    pub grains: u32,
    pub grains_in_head: u32,
    pub mass_in_head_kg: Real,
    pub parts: Vec<HeadPart>,
}

/// Column names of [`csv_row`], in order.
pub const CSV_HEADER: &str = "stamp_ns,force_z_n,compression_m,spring_force_n,engaged,bus_z_m,bus_vz_mps,bus_specific_force_z_mps2,compression_rate_mps,head_z_m,head_vz_mps,thrust_n";

/// One CSV line (no newline). Floats are written in Rust's shortest
/// round-trip form, so parsing them back gives the same f64.
pub fn csv_row(s: &Sample) -> String {
    format!(
        "{},{:?},{:?},{:?},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
        s.stamp_ns,
        s.ground_force_n,
        s.compression_m,
        s.spring_force_n,
        s.engaged as u8,
        s.bus_z_m,
        s.bus_vz_mps,
        s.bus_specific_force_z_mps2,
        s.compression_rate_mps,
        s.head_z_m,
        s.head_vz_mps,
        s.thrust_n
    )
}

fn opt(v: Option<Real>, scale: Real, unit: &str, prec: usize) -> String {
    v.map(|v| format!("{:.prec$} {unit}", v * scale))
        .unwrap_or_else(|| "-".into())
}

/// The human summary of a run.
pub fn render_summary(s: &Summary) -> String {
    let mut o = String::new();
    o.push_str(&format!(
        "scenario  {} (model {}, law {})\n",
        s.scenario, s.model, s.law
    ));
    o.push_str(&format!(
        "outcome   {}{}\n",
        s.outcome.as_str(),
        if s.interrupted { " (interrupted)" } else { "" }
    ));
    o.push_str(&format!(
        "contact   at {}, in contact for {:.2} s\n",
        opt(s.contact_time_s, 1.0, "s", 3),
        s.contact_duration_s
    ));
    o.push_str(&format!(
        "force     peak {:.2} N at {:.3} s\n",
        s.peak_force_n, s.peak_force_time_s
    ));
    o.push_str(&format!(
        "depth     max {:.1} cm, 1 s after contact {}, final {:.1} cm\n",
        s.max_depth_m * 100.0,
        opt(s.depth_at_1s_m, 100.0, "cm", 1),
        s.final_depth_m * 100.0
    ));
    o.push_str(&format!(
        "arm       max compression {:.1} cm, spring engaged {:.2} s\n",
        s.max_arm_compression_m * 100.0,
        s.spring_engaged_s
    ));
    match (s.backaway_time_s, s.bus_speed_at_backaway_mps) {
        (Some(t), Some(v)) => o.push_str(&format!(
            "back-away at {t:.3} s, when the bus was {} at {:.2} cm/s\n",
            if v >= 0.0 {
                "descending"
            } else {
                "already rising"
            },
            v.abs() * 100.0
        )),
        _ => o.push_str("back-away none\n"),
    }
    if let Some(t) = s.bus_reversal_time_s {
        o.push_str(&format!("bus       moving up from {t:.3} s\n"));
    }
    o.push_str(&format!(
        "numerics  {:.3} s simulated, dt {:.2e} s, {} steps, {} samples\n",
        s.simulated_s, s.timestep_s, s.steps, s.samples
    ));
    if let Some(o_max) = s.max_overlap_fraction {
        o.push_str(&format!(
            "grains    largest overlap {:.1}% of the smaller radius",
            o_max * 100.0
        ));
        if let (Some(k), Some(c)) = (s.k_n_n_per_m, s.sound_speed_mps) {
            o.push_str(&format!(" (k_n {k:.3e} N/m, sound speed {c:.1} m/s)"));
        }
        o.push('\n');
    }
    if let (Some(n), Some(m)) = (s.grains_in_head, s.mass_in_head_kg) {
        o.push_str(&format!(
            "head      at most {n} grains inside ({:.3} kg)",
            m
        ));
        if let Some(parts) = &s.head_parts {
            let loaded: Vec<String> = parts
                .iter()
                .filter(|p| p.max_contacts > 0)
                .map(|p| format!("{} {:.1} N", p.name, p.peak_force_z_n))
                .collect();
            if !loaded.is_empty() {
                o.push_str(&format!("; peak upward force: {}", loaded.join(", ")));
            }
        }
        o.push('\n');
    }
    if let Some(b) = &s.bag {
        o.push_str(&format!("bag       {b}\n"));
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips_exactly() {
        let s = Sample {
            t: 0.1,
            stamp_ns: 100_000_000,
            ground_force_n: 15.379_999_999_999_1,
            compression_m: 0.0,
            compression_rate_mps: -0.0,
            spring_force_n: 1.0 / 3.0,
            engaged: false,
            bus_z_m: 1.84,
            bus_vz_mps: -0.1,
            bus_az_mps2: 1e-7,
            bus_specific_force_z_mps2: 7.01e-5,
            head_z_m: -1e-300,
            head_vz_mps: 0.1,
            thrust_n: 0.0,
            rigid: None,
        };
        let row = csv_row(&s);
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f.len(), CSV_HEADER.split(',').count());
        assert_eq!(f[1].parse::<f64>().unwrap(), s.ground_force_n);
        assert_eq!(f[3].parse::<f64>().unwrap(), s.spring_force_n);
        assert_eq!(f[9].parse::<f64>().unwrap(), s.head_z_m);
    }
}
