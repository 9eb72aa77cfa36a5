//! Scenario files: the TOML as raw serde structs (unknown keys rejected, with
//! the key named), then a resolved, validated [`Scenario`] in SI units.
//!
//! Owns: the file format, defaults, validation and the embedded default
//! scenario, and what a run tells its observers of it ([`Scenario::header`],
//! [`Scenario::sensed`]). May use: `math`, `check`, `dem`, `lander`,
//! `regolith`, `sensors`, `telemetry`.

use crate::lander::{LanderError, LanderModel, OSIRIS_REX_URDF};
use crate::math::Real;
pub use crate::sensors::Sensors;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The embedded default scenario (`scenarios/bennu_nightingale.toml`).
pub const DEFAULT_SCENARIO: &str = include_str!("../scenarios/bennu_nightingale.toml");
/// How the default scenario is named in messages.
pub const DEFAULT_SCENARIO_NAME: &str = "<embedded>/scenarios/bennu_nightingale.toml";

/// A scenario problem. `Display` names the file and, where there is one, the key.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {err}")]
    Io { file: String, err: std::io::Error },
    #[error("{file}: {msg}")]
    Parse { file: String, msg: String },
    #[error("{file}: `{key}`: {msg}")]
    Invalid {
        file: String,
        key: String,
        msg: String,
    },
    #[error("{file}: `lander.urdf`: {err}")]
    Lander { file: String, err: LanderError },
}

// ---------------------------------------------------------------- raw stage

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    description: Option<String>,
    #[serde(default)]
    model: Model,
    #[serde(default)]
    law: Law,
    duration_s: Real,
    gravity_mps2: Real,
    timestep_s: Option<Real>,
    seed: Option<u64>,
    lander: RawLander,
    approach: RawApproach,
    regolith: RawRegolith,
    #[serde(default)]
    output: RawOutput,
    sensors: Option<RawSensors>,
    grains: Option<RawGrains>,
    dem: Option<RawDem>,
}

/// `[grains]` as written: the stiffness as `k_n` or as `sound_speed_mps`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrains {
    k_n: Option<Real>,
    sound_speed_mps: Option<Real>,
    eps_n: Real,
    eps_t: Real,
    mu_s: Real,
    mu_r: Real,
    mu_t: Real,
    beta: Real,
    #[serde(default)]
    cohesion_pa: Real,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDem {
    steps_per_collision: Option<Real>,
    max_overlap_fraction: Option<Real>,
    #[serde(default)]
    head_only_constant_velocity: bool,
    rest: Option<RawRest>,
    grains_hz: Option<Real>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRest {
    speed_mps: Real,
    steps: u32,
    far_m: Option<Real>,
}

/// `[dem.rest]`: grains at rest are let be (`dem::rest`): a grain calm
/// (speed and spin times radius under `speed_mps`, net force under
/// `speed_mps / (steps dt)` per unit mass) for `steps` steps in a row is
/// held still until a neighbour or a moving wall disturbs it. `far_m`: a
/// rigid far field, grains nearer than this to the head (every wall that has
/// moved) never at rest, grains farther held at rest whatever their load.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RestSetup {
    pub speed_mps: Real,
    pub steps: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub far_m: Option<Real>,
}

/// Grain contact parameters of a DEM run (the pkdgrav law of physics.md
/// 3.1), SI units. The stiffness is given either as `k_n` or as the sound
/// speed of eq. 4, c = (r_p / pi) sqrt(8 k_n / m_p), for the typical grain
/// of `[regolith]` (`grain_radius_m`, `grain_density_kg_m3`); the other is
/// derived and both are recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grains {
    /// the law's parameters (the engine's type; `cohesion_pa` is the
    /// contact cohesion c)
    pub law: crate::dem::GrainParams,
    /// sound speed of the typical grain at `law.k_n`, m/s
    pub sound_speed_mps: Real,
}

/// Written as `[grains]` is: k_n, sound_speed_mps, then the other law
/// parameters (the resolved scenario in every DEM bag).
impl Serialize for Grains {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let g = &self.law;
        let mut m = s.serialize_struct("Grains", 9)?;
        m.serialize_field("k_n", &g.k_n)?;
        m.serialize_field("sound_speed_mps", &self.sound_speed_mps)?;
        for (k, v) in [
            ("eps_n", g.eps_n),
            ("eps_t", g.eps_t),
            ("mu_s", g.mu_s),
            ("mu_r", g.mu_r),
            ("mu_t", g.mu_t),
            ("beta", g.beta),
            ("cohesion_pa", g.cohesion_pa),
        ] {
            m.serialize_field(k, &v)?;
        }
        m.end()
    }
}

/// The DEM side of a `model = "dem"` scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemSetup {
    /// the bed file (relative paths resolved against the scenario's directory)
    pub bed_path: PathBuf,
    /// how to build the bed when the file is absent (`[regolith.build]`)
    pub bed_build: Option<toml::Value>,
    pub grains: Grains,
    pub steps_per_collision: Real,
    pub max_overlap_fraction: Real,
    /// the head alone at constant velocity (drag experiments)
    pub head_only_constant_velocity: bool,
    /// the step if the file gives one (else the law's rule)
    pub timestep_s: Option<Real>,
    /// grains at rest let be (None: every grain integrated every step)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rest: Option<RestSetup>,
    /// the grains as a point cloud (`/dem/grains`) in bags and from the
    /// node this often, Hz (0: none)
    pub grains_hz: Real,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensors {
    #[serde(default)]
    topics: Topics,
    #[serde(default)]
    velocity_noise_mps: Real,
    #[serde(default)]
    position_noise_m: Real,
    #[serde(default)]
    accel_noise_mps2: Real,
    #[serde(default)]
    accel_bias_mps2: Real,
    #[serde(default)]
    compression_noise_m: Real,
    #[serde(default)]
    force_noise_n: Real,
}

/// Which topics a bag carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
enum Topics {
    /// every topic the twin writes
    #[default]
    All,
    /// what a spacecraft measures: odometry, IMU, arm state
    Flight,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLander {
    urdf: Option<String>,
    sphere: Option<RawSphere>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSphere {
    radius_m: Real,
    density_kg_m3: Real,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawApproach {
    speed_mps: Real,
    start_height_m: Option<Real>,
    backaway_after_s: Option<Real>,
    backaway_accel_mps2: Option<Real>,
    departure_speed_mps: Option<Real>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegolith {
    packing_fraction: Real,
    grain_density_kg_m3: Real,
    friction_angle_deg: Real,
    #[serde(default)]
    cohesion_pa: Real,
    grain_radius_m: Real,
    compressive_ratio: Option<Real>,
    bulk_cohesion_ratio: Option<Real>,
    /// DEM: the bed file
    bed: Option<String>,
    /// DEM: how to build the bed when the file is absent
    build: Option<toml::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    #[serde(default = "default_rate")]
    rate_hz: Real,
}

impl Default for RawOutput {
    fn default() -> Self {
        RawOutput {
            rate_hz: default_rate(),
        }
    }
}

fn default_rate() -> Real {
    100.0
}

// ----------------------------------------------------------- resolved stage

/// Which model of the touchdown runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// The reduced-order model: empirical force laws and the arm spring.
    #[default]
    Rom,
    /// The soft-sphere DEM model.
    Dem,
}

impl Model {
    /// The name a scenario file and a summary give it.
    pub fn name(self) -> &'static str {
        match self {
            Model::Rom => "rom",
            Model::Dem => "dem",
        }
    }
}

/// Which empirical law gives the ground force in the reduced-order model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// Ballouz et al. (2021) eq. 13: U^(4/3) drag, lithostatic, cohesive strength.
    #[default]
    Ballouz2021,
    /// Katsuragi & Durian (2013) with L = D (spheres in 1 g lab beds).
    Kd2013,
}

/// What hits the ground.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Impactor {
    /// The URDF lander (bus, arm spring, head).
    Lander {
        /// where the URDF came from
        urdf_path: String,
        model: LanderModel,
        /// the URDF text (published on /robot_description)
        #[serde(skip)]
        urdf_text: String,
    },
    /// A rigid sphere (lab drops, boulders).
    Sphere { radius_m: Real, density_kg_m3: Real },
}

/// The back-away burn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Backaway {
    /// the burn starts this long after first contact, s
    pub after_s: Real,
    /// net upward acceleration of a free lander during the burn, m/s^2
    pub accel_mps2: Real,
    /// the burn stops at this upward bus speed, m/s (None: burns to the end)
    pub departure_speed_mps: Option<Real>,
}

/// The approach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Approach {
    /// downward speed at first contact, m/s
    pub speed_mps: Real,
    /// height of the impactor's lowest point above the surface at t = 0, m
    pub start_height_m: Real,
    pub backaway: Option<Backaway>,
}

/// The regolith, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Regolith {
    pub packing_fraction: Real,
    pub grain_density_kg_m3: Real,
    pub friction_angle_deg: Real,
    /// grain-grain cohesive strength sigma_c, Pa
    pub cohesion_pa: Real,
    pub grain_radius_m: Real,
    /// gamma: compressive over cohesive strength
    pub compressive_ratio: Real,
    /// sigma_bulk / sigma_c
    pub bulk_cohesion_ratio: Real,
}

impl Regolith {
    /// mu = tan(phi)
    pub fn mu(&self) -> Real {
        self.friction_angle_deg.to_radians().tan()
    }
    /// bulk density rho = P rho_g, kg/m^3
    pub fn bulk_density(&self) -> Real {
        self.packing_fraction * self.grain_density_kg_m3
    }
    /// bulk cohesive strength sigma_bulk = ratio sigma_c, Pa
    pub fn bulk_cohesion_pa(&self) -> Real {
        self.bulk_cohesion_ratio * self.cohesion_pa
    }
}

/// A resolved, validated scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    pub name: String,
    pub description: Option<String>,
    pub model: Model,
    pub law: Law,
    pub duration_s: Real,
    pub gravity_mps2: Real,
    /// integration step, s (derived when not given)
    pub timestep_s: Real,
    pub seed: u64,
    pub impactor: Impactor,
    pub approach: Approach,
    pub regolith: Regolith,
    pub output_rate_hz: Real,
    /// sensor noise for the bag (None: exact values of the model)
    pub sensors: Option<Sensors>,
    /// the file it came from
    pub source: String,
    /// the DEM side (`model = "dem"`)
    pub dem: Option<DemSetup>,
}

/// The densest packing of equal spheres (FCC/HCP), an upper bound for P.
pub const MAX_PACKING: Real = 0.7405;

impl Scenario {
    /// What the step loop tells observers when a run starts.
    pub fn header(&self) -> crate::telemetry::RunHeader {
        crate::telemetry::RunHeader {
            name: self.name.clone(),
            source: self.source.clone(),
            // strings, numbers, booleans and string-keyed maps only: the
            // serialiser has nothing it could refuse
            resolved_json: serde_json::to_string_pretty(self).expect("a scenario serialises"),
            output_rate_hz: self.output_rate_hz,
            seed: self.seed,
            lander: match &self.impactor {
                Impactor::Lander {
                    urdf_text, model, ..
                } => Some(crate::telemetry::LanderText {
                    urdf_text: urdf_text.clone(),
                    spring_joint: model.spring_joint.clone(),
                }),
                Impactor::Sphere { .. } => None,
            },
            grains_hz: self.dem.as_ref().map(|d| d.grains_hz),
            measured: None,
        }
    }

    /// `o` behind the scenario's sensors (`[sensors]`; none: `o` sees the
    /// truth): the noise seeded by the scenario's seed.
    pub fn sensed<O: crate::telemetry::Observer>(&self, o: O) -> crate::sensors::Noisy<O> {
        crate::sensors::Noisy::new(o, self.sensors, self.seed, self.gravity_mps2)
    }

    /// Load and resolve a scenario file (URDF paths relative to it).
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|err| ScenarioError::Io {
            file: file.clone(),
            err,
        })?;
        let dir = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Self::from_str_in(&text, &file, UrdfSource::Dir(&dir))
    }

    /// Load a scenario file with some keys replaced first (`--set
    /// approach.speed_mps=0.2`): each override is a dotted key path and a
    /// TOML value; tables on the path are created when missing.
    pub fn from_file_with(
        path: &Path,
        overrides: &[(String, toml::Value)],
    ) -> Result<Self, ScenarioError> {
        if overrides.is_empty() {
            return Self::from_file(path);
        }
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|err| ScenarioError::Io {
            file: file.clone(),
            err,
        })?;
        let mut doc: toml::Table = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            file: file.clone(),
            msg: e.to_string().trim_end().to_string(),
        })?;
        for (key, value) in overrides {
            let parts: Vec<&str> = key.split('.').collect();
            let mut t = &mut doc;
            for part in &parts[..parts.len() - 1] {
                let entry = t
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                t = entry.as_table_mut().ok_or_else(|| ScenarioError::Invalid {
                    file: file.clone(),
                    key: key.clone(),
                    msg: format!("`{part}` is not a table"),
                })?;
            }
            t.insert(parts[parts.len() - 1].to_string(), value.clone());
        }
        let text = toml::to_string(&doc).expect("a table serialises");
        let dir = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Self::from_str_in(&text, &file, UrdfSource::Dir(&dir))
    }

    /// The embedded default scenario (with the embedded URDF).
    pub fn default_embedded() -> Self {
        Self::from_str_in(
            DEFAULT_SCENARIO,
            DEFAULT_SCENARIO_NAME,
            UrdfSource::Embedded,
        )
        .expect("embedded scenario is valid")
    }

    /// Parse and resolve scenario text; `file` names it in errors.
    pub fn from_str_in(
        text: &str,
        file: &str,
        urdf: UrdfSource<'_>,
    ) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.into(),
            msg: e.to_string().trim_end().to_string(),
        })?;
        resolve(raw, file, urdf)
    }
}

/// Where relative URDF paths are looked up.
#[derive(Debug, Clone, Copy)]
pub enum UrdfSource<'a> {
    /// relative to this directory (the scenario file's)
    Dir(&'a Path),
    /// the embedded scenario: `osiris_rex.urdf` is the embedded copy
    Embedded,
}

/// The checks every section's values go through; each error names the
/// file and the key.
struct Check<'a> {
    file: &'a str,
}

impl Check<'_> {
    fn bad(&self, key: &str, msg: String) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.into(),
            key: key.into(),
            msg,
        }
    }

    /// A shared field check's error, in this file.
    fn field(&self, e: crate::check::FieldError) -> ScenarioError {
        self.bad(&e.key, e.msg)
    }

    fn finite(&self, key: &str, v: Real) -> Result<Real, ScenarioError> {
        crate::check::finite(key, v).map_err(|e| self.field(e))
    }

    fn positive(&self, key: &str, v: Real) -> Result<Real, ScenarioError> {
        crate::check::positive(key, v).map_err(|e| self.field(e))
    }

    fn non_negative(&self, key: &str, v: Real) -> Result<Real, ScenarioError> {
        crate::check::non_negative(key, v).map_err(|e| self.field(e))
    }
}

fn resolve(raw: RawScenario, file: &str, urdf: UrdfSource<'_>) -> Result<Scenario, ScenarioError> {
    let ck = Check { file };
    if raw.name.trim().is_empty() {
        return Err(ck.bad("name", "must not be empty".into()));
    }
    let duration_s = ck.positive("duration_s", raw.duration_s)?;
    if duration_s > 1.0e5 {
        return Err(ck.bad(
            "duration_s",
            format!("{duration_s} s is beyond what a touchdown needs (max 1e5 s)"),
        ));
    }
    let gravity = ck.non_negative("gravity_mps2", raw.gravity_mps2)?;
    let regolith = resolve_regolith(&ck, &raw.regolith)?;
    let impactor = resolve_lander(&ck, &raw.lander, urdf)?;
    let approach = resolve_approach(&ck, &raw.approach, raw.model, gravity)?;
    let rate = ck.positive("output.rate_hz", raw.output.rate_hz)?;
    if rate > 10_000.0 {
        return Err(ck.bad(
            "output.rate_hz",
            format!("must be at most 10000 Hz (got {rate})"),
        ));
    }
    let timestep_s = resolve_timestep(&ck, raw.timestep_s, &impactor, approach.speed_mps, rate)?;
    let sensors = raw
        .sensors
        .as_ref()
        .map(|r| resolve_sensors(&ck, r))
        .transpose()?;
    let dem = match raw.model {
        Model::Rom => {
            for (key, given) in [
                ("regolith.bed", raw.regolith.bed.is_some()),
                ("regolith.build", raw.regolith.build.is_some()),
                ("grains", raw.grains.is_some()),
                ("dem", raw.dem.is_some()),
            ] {
                if given {
                    return Err(ck.bad(key, "only used by model = \"dem\"".into()));
                }
            }
            None
        }
        Model::Dem => Some(resolve_dem(&ck, &raw, &regolith, &impactor, urdf)?),
    };
    Ok(Scenario {
        dem,
        name: raw.name,
        description: raw.description,
        model: raw.model,
        law: raw.law,
        duration_s,
        gravity_mps2: gravity,
        timestep_s,
        seed: raw.seed.unwrap_or(0),
        impactor,
        approach,
        regolith,
        output_rate_hz: rate,
        sensors,
        source: file.into(),
    })
}

/// `[regolith]`: the site as the force laws describe it.
fn resolve_regolith(ck: &Check, r: &RawRegolith) -> Result<Regolith, ScenarioError> {
    let p = ck.positive("regolith.packing_fraction", r.packing_fraction)?;
    if p > MAX_PACKING {
        return Err(ck.bad(
            "regolith.packing_fraction",
            format!("{p} is above {MAX_PACKING}, the densest packing of equal spheres"),
        ));
    }
    let grain_density_kg_m3 = ck.positive("regolith.grain_density_kg_m3", r.grain_density_kg_m3)?;
    let friction_angle_deg = ck.positive("regolith.friction_angle_deg", r.friction_angle_deg)?;
    if friction_angle_deg >= 90.0 {
        return Err(ck.bad(
            "regolith.friction_angle_deg",
            format!("must be below 90 degrees (got {friction_angle_deg})"),
        ));
    }
    Ok(Regolith {
        packing_fraction: p,
        grain_density_kg_m3,
        friction_angle_deg,
        cohesion_pa: ck.non_negative("regolith.cohesion_pa", r.cohesion_pa)?,
        grain_radius_m: ck.positive("regolith.grain_radius_m", r.grain_radius_m)?,
        compressive_ratio: ck.positive(
            "regolith.compressive_ratio",
            r.compressive_ratio.unwrap_or(10.0),
        )?,
        bulk_cohesion_ratio: ck.non_negative(
            "regolith.bulk_cohesion_ratio",
            r.bulk_cohesion_ratio.unwrap_or(0.2),
        )?,
    })
}

/// `[lander]`: the URDF spacecraft (read and parsed here) or a sphere.
fn resolve_lander(
    ck: &Check,
    l: &RawLander,
    urdf: UrdfSource<'_>,
) -> Result<Impactor, ScenarioError> {
    let u = match (&l.urdf, &l.sphere) {
        (Some(_), Some(_)) => {
            return Err(ck.bad("lander", "give either `urdf` or `sphere`, not both".into()))
        }
        (None, None) => {
            return Err(ck.bad(
                "lander",
                "needs `urdf = \"...\"` or `sphere = { radius_m, density_kg_m3 }`".into(),
            ))
        }
        (None, Some(s)) => {
            return Ok(Impactor::Sphere {
                radius_m: ck.positive("lander.sphere.radius_m", s.radius_m)?,
                density_kg_m3: ck.positive("lander.sphere.density_kg_m3", s.density_kg_m3)?,
            })
        }
        (Some(u), None) => u,
    };
    let (path, text, dir) = match urdf {
        UrdfSource::Embedded if Path::new(u).file_name() == Some("osiris_rex.urdf".as_ref()) => (
            "<embedded>/urdf/osiris_rex.urdf".to_string(),
            OSIRIS_REX_URDF.to_string(),
            None,
        ),
        UrdfSource::Embedded => {
            return Err(ck.bad(
                "lander.urdf",
                format!("the embedded scenario can only use osiris_rex.urdf (got {u})"),
            ))
        }
        UrdfSource::Dir(d) => {
            let p = crate::lander::resolve_relative(d, u);
            let text = std::fs::read_to_string(&p).map_err(|e| {
                ck.bad(
                    "lander.urdf",
                    format!(
                        "cannot read {} ({e}; the path is relative to the scenario file)",
                        p.display()
                    ),
                )
            })?;
            let dir = p.parent().map(Path::to_path_buf);
            (p.display().to_string(), text, dir)
        }
    };
    let model = LanderModel::from_urdf_in(&text, &path, dir.as_deref()).map_err(|err| {
        ScenarioError::Lander {
            file: ck.file.into(),
            err,
        }
    })?;
    Ok(Impactor::Lander {
        urdf_path: path,
        model,
        urdf_text: text,
    })
}

/// `[approach]`: the speed, the start height and an optional back-away burn.
fn resolve_approach(
    ck: &Check,
    a: &RawApproach,
    model: Model,
    gravity: Real,
) -> Result<Approach, ScenarioError> {
    let speed = ck.positive("approach.speed_mps", a.speed_mps)?;
    let any_burn = a.backaway_after_s.is_some()
        || a.backaway_accel_mps2.is_some()
        || a.departure_speed_mps.is_some();
    let backaway = if any_burn {
        let required = |key: &str, v: Option<Real>| {
            v.ok_or_else(|| ck.bad(key, "required when a back-away burn is configured".into()))
        };
        let after = required("approach.backaway_after_s", a.backaway_after_s)?;
        let accel = required("approach.backaway_accel_mps2", a.backaway_accel_mps2)?;
        Some(Backaway {
            after_s: ck.non_negative("approach.backaway_after_s", after)?,
            accel_mps2: ck.positive("approach.backaway_accel_mps2", accel)?,
            departure_speed_mps: a
                .departure_speed_mps
                .map(|v| ck.positive("approach.departure_speed_mps", v))
                .transpose()?,
        })
    } else {
        None
    };
    // Start a short way above the surface: 0.5 s of travel, at most 5 cm, and
    // never so high that gravity would add more than a quarter of U^2 on the way.
    // (DEM: 5 mm, the grains are paid for every step of the approach)
    let mut start = if model == Model::Dem {
        0.005
    } else {
        (0.5 * speed).min(0.05)
    };
    if gravity > 0.0 {
        start = start.min(speed * speed / (4.0 * gravity));
    }
    if let Some(h) = a.start_height_m {
        start = ck.non_negative("approach.start_height_m", h)?;
        if gravity > 0.0 && 2.0 * gravity * start >= speed * speed {
            return Err(ck.bad(
                "approach.start_height_m",
                format!("{start} m is too high: falling from it under {gravity} m/s^2 already exceeds {speed} m/s"),
            ));
        }
    }
    Ok(Approach {
        speed_mps: speed,
        start_height_m: start,
        backaway,
    })
}

/// `timestep_s`, or the default: 1/2000 of the time to cross the
/// impactor's radius at the approach speed, at most 1e-4 s and at most a
/// tenth of the output interval.
fn resolve_timestep(
    ck: &Check,
    given: Option<Real>,
    impactor: &Impactor,
    speed: Real,
    rate: Real,
) -> Result<Real, ScenarioError> {
    let length = match impactor {
        Impactor::Lander { model, .. } => model.head_radius,
        Impactor::Sphere { radius_m, .. } => *radius_m,
    };
    let Some(v) = given else {
        return Ok((5e-4 * length / speed).min(1e-4).min(0.1 / rate));
    };
    let v = ck.positive("timestep_s", v)?;
    if v > 0.1 / rate {
        return Err(ck.bad(
            "timestep_s",
            format!(
                "{v} s must be at most a tenth of the output interval ({} s)",
                0.1 / rate
            ),
        ));
    }
    Ok(v)
}

/// `[sensors]`: flight-like topics and their noise.
fn resolve_sensors(ck: &Check, r: &RawSensors) -> Result<Sensors, ScenarioError> {
    Ok(Sensors {
        flight_like: r.topics == Topics::Flight,
        velocity_noise_mps: ck.non_negative("sensors.velocity_noise_mps", r.velocity_noise_mps)?,
        position_noise_m: ck.non_negative("sensors.position_noise_m", r.position_noise_m)?,
        accel_noise_mps2: ck.non_negative("sensors.accel_noise_mps2", r.accel_noise_mps2)?,
        accel_bias_mps2: ck.finite("sensors.accel_bias_mps2", r.accel_bias_mps2)?,
        compression_noise_m: ck
            .non_negative("sensors.compression_noise_m", r.compression_noise_m)?,
        force_noise_n: ck.non_negative("sensors.force_noise_n", r.force_noise_n)?,
    })
}

/// `model = "dem"`: the bed, `[grains]` and `[dem]`.
fn resolve_dem(
    ck: &Check,
    raw: &RawScenario,
    regolith: &Regolith,
    impactor: &Impactor,
    urdf: UrdfSource<'_>,
) -> Result<DemSetup, ScenarioError> {
    let bed = raw.regolith.bed.as_ref().ok_or_else(|| {
        ck.bad(
            "regolith.bed",
            "model = \"dem\" needs a bed file (built on first use from [regolith.build])".into(),
        )
    })?;
    let bed_path = match urdf {
        UrdfSource::Dir(d) => crate::lander::resolve_relative(d, bed),
        UrdfSource::Embedded => PathBuf::from(bed),
    };
    let rg = raw.grains.as_ref().ok_or_else(|| {
        ck.bad(
            "grains",
            "model = \"dem\" needs the [grains] contact parameters".into(),
        )
    })?;
    let grains = resolve_grains(ck, rg, regolith)?;
    let d = raw.dem.as_ref();
    let spc = ck.positive(
        "dem.steps_per_collision",
        d.and_then(|d| d.steps_per_collision).unwrap_or(20.0),
    )?;
    let mof = ck.positive(
        "dem.max_overlap_fraction",
        d.and_then(|d| d.max_overlap_fraction).unwrap_or(0.3),
    )?;
    if !matches!(impactor, Impactor::Lander { .. }) {
        return Err(ck.bad("lander", "model = \"dem\" needs the URDF lander".into()));
    }
    let rest = match d.and_then(|d| d.rest.as_ref()) {
        None => None,
        Some(r) => {
            let speed_mps = ck.positive("dem.rest.speed_mps", r.speed_mps)?;
            if r.steps < 2 {
                return Err(ck.bad(
                    "dem.rest.steps",
                    format!("must be at least 2 (got {})", r.steps),
                ));
            }
            let far_m = match r.far_m {
                Some(f) => Some(ck.positive("dem.rest.far_m", f)?),
                None => None,
            };
            Some(RestSetup {
                speed_mps,
                steps: r.steps,
                far_m,
            })
        }
    };
    let grains_hz = ck.non_negative(
        "dem.grains_hz",
        d.and_then(|d| d.grains_hz).unwrap_or(DEFAULT_GRAINS_HZ),
    )?;
    if let Some(v) = &raw.regolith.build {
        crate::regolith::BedSpec::from_toml(v.clone()).map_err(|e| match e {
            crate::regolith::BedError::Spec { key, msg } if key.starts_with("regolith.") => {
                ck.bad(&key, msg)
            }
            crate::regolith::BedError::Spec { key, msg } => {
                ck.bad(&format!("regolith.build.{key}"), msg)
            }
            other => ck.bad("regolith.build", other.to_string()),
        })?;
    }
    Ok(DemSetup {
        bed_path,
        bed_build: raw.regolith.build.clone(),
        grains,
        steps_per_collision: spc,
        max_overlap_fraction: mof,
        head_only_constant_velocity: d.is_some_and(|d| d.head_only_constant_velocity),
        timestep_s: raw.timestep_s,
        rest,
        grains_hz,
    })
}

/// The grains' point cloud rate of DEM runs unless `[dem] grains_hz` says
/// otherwise, Hz: enough to watch a touchdown in Foxglove (a 25 000-grain
/// cloud is 500 kB).
pub const DEFAULT_GRAINS_HZ: Real = 5.0;

/// `[grains]`: the contact parameters, the stiffness given as `k_n` or as
/// `sound_speed_mps` (eq. 4 for the typical grain of `[regolith]`,
/// k_n = m c^2 pi^2 / (8 r^2)), the other derived.
fn resolve_grains(
    ck: &Check,
    rg: &RawGrains,
    regolith: &Regolith,
) -> Result<Grains, ScenarioError> {
    let (r_p, rho) = (regolith.grain_radius_m, regolith.grain_density_kg_m3);
    let m_p = 4.0 / 3.0 * std::f64::consts::PI * rho * r_p.powi(3);
    let (k_n, c) = match (rg.k_n, rg.sound_speed_mps) {
        (Some(k), None) => {
            let k = ck.positive("grains.k_n", k)?;
            (k, r_p / std::f64::consts::PI * (8.0 * k / m_p).sqrt())
        }
        (None, Some(c)) => {
            let c = ck.positive("grains.sound_speed_mps", c)?;
            let k = m_p * (c * std::f64::consts::PI / r_p).powi(2) / 8.0;
            (k, c)
        }
        (Some(_), Some(_)) => {
            return Err(ck.bad(
                "grains.sound_speed_mps",
                "give the stiffness once: `k_n` or `sound_speed_mps`, not both".into(),
            ))
        }
        (None, None) => return Err(ck.bad(
            "grains.k_n",
            "missing: give `k_n` (N/m) or `sound_speed_mps` (eq. 4, for the grain of [regolith])"
                .into(),
        )),
    };
    let law = crate::dem::GrainParams {
        k_n,
        eps_n: rg.eps_n,
        eps_t: rg.eps_t,
        mu_s: rg.mu_s,
        mu_r: rg.mu_r,
        mu_t: rg.mu_t,
        beta: rg.beta,
        cohesion_pa: rg.cohesion_pa,
    };
    crate::regolith::grains::check(&law, "grains").map_err(|e| ck.field(e))?;
    Ok(Grains {
        law,
        sound_speed_mps: c,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_default_resolves() {
        let s = Scenario::default_embedded();
        assert_eq!(s.name, "bennu-nightingale");
        assert_eq!(s.model, Model::Rom);
        assert_eq!(s.law, Law::Ballouz2021);
        assert!((s.regolith.bulk_density() - 700.0).abs() < 1e-9);
        assert!(matches!(s.impactor, Impactor::Lander { .. }));
        assert_eq!(s.approach.backaway.unwrap().after_s, 6.0);
    }

    fn err(text: &str) -> String {
        Scenario::from_str_in(text, "t.toml", UrdfSource::Embedded)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn errors_name_the_key() {
        let e = err(&DEFAULT_SCENARIO.replace("friction_angle_deg", "friction_angel_deg"));
        assert!(
            e.contains("t.toml") && e.contains("friction_angel_deg"),
            "{e}"
        );
        let e =
            err(&DEFAULT_SCENARIO
                .replace("grain_density_kg_m3 = 2000", "grain_density_kg_m3 = -2000"));
        assert!(
            e.contains("`regolith.grain_density_kg_m3`") && e.contains("> 0"),
            "{e}"
        );
        let e = err(&DEFAULT_SCENARIO.replace("packing_fraction = 0.35", "packing_fraction = 0.8"));
        assert!(
            e.contains("`regolith.packing_fraction`") && e.contains("0.7405"),
            "{e}"
        );
        let e = err(&DEFAULT_SCENARIO.replace("model = \"rom\"", "model = \"fem\""));
        assert!(e.contains("model") && e.contains("fem"), "{e}");
    }

    /// `[grains]` stiffness as the sound speed of eq. 4 gives k_n =
    /// m_p (pi c / r_p)^2 / 8 for the grain of `[regolith]`; given as k_n,
    /// the sound speed is derived the other way: the two round-trip.
    #[test]
    fn stiffness_from_the_sound_speed_and_back() {
        let text = include_str!("../scenarios/dem_quick.toml");
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let load = |t: &str| {
            Scenario::from_str_in(t, "q.toml", UrdfSource::Dir(&dir))
                .unwrap()
                .dem
                .unwrap()
                .grains
        };
        let k_line = text.lines().find(|l| l.starts_with("k_n =")).unwrap();
        let g = load(&text.replace(k_line, "sound_speed_mps = 100.0"));
        // r_p 0.0075 m, 2800 kg/m^3
        let m_p = 4.0 / 3.0 * std::f64::consts::PI * 2800.0 * 0.0075_f64.powi(3);
        let k = m_p * (std::f64::consts::PI * 100.0 / 0.0075).powi(2) / 8.0;
        assert!((g.law.k_n / k - 1.0).abs() < 1e-14, "{} vs {k}", g.law.k_n);
        assert!((g.law.k_n - 1.0855e6).abs() < 1e3, "{}", g.law.k_n);
        assert_eq!(g.sound_speed_mps, 100.0);
        let back = load(&text.replace(k_line, &format!("k_n = {}", g.law.k_n)));
        assert!(
            (back.sound_speed_mps - 100.0).abs() < 1e-12,
            "{}",
            back.sound_speed_mps
        );
    }
}
