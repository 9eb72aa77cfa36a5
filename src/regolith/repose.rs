//! The angle-of-repose test: the bulk friction angle phi of a set of grain
//! parameters, measured on a pile as the study's calibration did
//! (physics.md section 4: phi is a bulk property, measured, never set).
//!
//! The test is a cylinder lift on a rough floor:
//!
//! 1. floor: a hexagonal layer of fixed grains of the largest radius on a
//!    plane, so the base of the pile cannot slide or roll away (with beta = 0
//!    a sphere on a flat plane rolls without loss); a ring under the tube's
//!    wall is left free of floor grains so the tube never touches them;
//! 2. fill: grains drawn from the size distribution are placed at random
//!    without overlap (random sequential addition) inside a thin-walled
//!    smooth (frictionless) tube and settle under gravity, their speed capped at sqrt(g d) so
//!    the loose fill does not crash down, until the kinetic energy is tiny;
//! 3. lift: the tube rises at a slow prescribed speed (default 0.07 m/s, a
//!    column 3.5 radii high: [`DEFAULT_LIFT_SPEED`]); the grains flow out of its
//!    bottom and build a cone around it;
//! 4. rest: when the tube has cleared the pile, the run waits until the
//!    kinetic energy is tiny again; grains that run off the floor are frozen
//!    where they are and left out of the measurement;
//! 5. measure ([`measure_slope`]): in azimuthal sectors about the tube's
//!    axis, the free surface h(r) is the highest grain top in radial bins;
//!    a line fitted to the bins between the crest and the toe (heights
//!    between 25% and 75% of the sector's peak, outwards of the peak) gives
//!    phi = atan(-dh/dr) per sector; phi is their mean, with their spread.
//!
//! Cohesionless phi does not depend on gravity as long as overlaps stay
//! small: the default gravity is 1 g with k_n set by the 1% rule (the
//! largest static load, that of the settled column, overlaps a mean grain by
//! 1% of its radius); both are settings of [`ReposeSetup`].
//!
//! Also owns the study's calibration table (`friction-calibration.csv`,
//! (mu_s, mu_r, mu_t, beta) -> phi), embedded from `src/laws/data/`.
//! No I/O: progress goes to a callback.

use crate::check::{self, FieldError};
use crate::dem::{ContactLaw, DemError, GrainParams, Particles, Shape, Wall, World, WorldParams};
use crate::math::{Real, Vec3};
use crate::regolith::psd::PowerLaw;
use crate::rng::Rng;

/// Embedded `friction-calibration.csv` of the study (a test checks it
/// matches `shared/data/`).
pub const FRICTION_CALIBRATION_CSV: &str = include_str!("../laws/data/friction-calibration.csv");

/// Grain density of the study's beds, kg/m^3 (physics.md section 4: about 2.8 g/cm^3).
pub const STUDY_DENSITY: Real = 2800.0;
/// Restitution of the study's calibration beds (data/README.md).
pub const STUDY_EPS: Real = 0.55;
/// Packing fraction assumed for sizing the settled column.
const COLUMN_PACKING: Real = 0.58;
/// Packing fraction and the lowest angle assumed for sizing the floor.
const PILE_PACKING: Real = 0.6;
const FLOOR_PHI_MIN_DEG: Real = 15.0;

/// Settled column height over its radius of the default protocol.
///
/// A column of height/diameter 1-2 lifted slowly is the usual calibration
/// test (as Zhou et al. 2002); a tall one (6 radii, the first default)
/// empties as a collapse and grains with little rolling resistance run out
/// too flat (beta = 0, row 7: 11.2 deg against the study's 18.8). At
/// 0.05 m/s the angle moves little between 2 and 3.5 radii (row 7: 22.2,
/// 21.6 deg; row 11: 38.8, 36.8 deg), and 3.5 is the least squat of those.
pub const DEFAULT_ASPECT: Real = 3.5;
/// Tube lift speed of the default protocol, m/s.
///
/// The angle is not converged in the lift speed: a slower lift gives a
/// steeper pile, most of all without rolling resistance (row 7, 3.5 radii:
/// 16.3 and 14.2 deg (seeds 1, 2) at 0.1 m/s, 21.6 and 18.0 at 0.05, 25.1 at
/// 0.025;
/// row 11: 34.1 at 0.1, 36.8 at 0.05), so no lift within reach is
/// quasi-static and the speed is part of the protocol. On rows 1, 7, 10, 11
/// (study 23.3, 18.8, 31.1, 34.4 deg; seed 1, 3000 grains): 0.05 m/s gives
/// 27.7, 21.6, 33.3, 36.8 (steep by +2 to +4.5 on all four); 0.1 m/s gives
/// 20.7, 16.3, 29.7, 34.1 (-1.7 on average); 0.07 m/s, between, gives 26.1,
/// 16.8, 33.0, 33.9 (+0.5 on average, at most 2.8 off) and is the default.
/// Seeds differ by 2-4 deg at beta = 0 (row 7 above), so one seed per row
/// cannot settle a 2 deg tolerance there.
pub const DEFAULT_LIFT_SPEED: Real = 0.07;

/// One row of the calibration table: grain friction and the phi the study measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationRow {
    pub mu_s: Real,
    pub mu_r: Real,
    pub mu_t: Real,
    pub beta: Real,
    pub phi_deg: Real,
}

/// Why a repose test could not be set up, run or measured.
#[derive(Debug, thiserror::Error)]
pub enum ReposeError {
    #[error("line {line}: {msg}")]
    Table { line: usize, msg: String },
    #[error("{0}")]
    Setup(String),
    #[error(transparent)]
    Dem(#[from] DemError),
    #[error("no measurable slope: {0}")]
    Measure(String),
}

/// Parse a calibration table: header `mu_s,mu_r,mu_t,beta,phi_deg` (any
/// column order), one row per line; errors name the line and the column.
pub fn parse_table(text: &str) -> Result<Vec<CalibrationRow>, ReposeError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let (hline, header) = lines.next().ok_or(ReposeError::Table {
        line: 1,
        msg: "empty table".into(),
    })?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let names = ["mu_s", "mu_r", "mu_t", "beta", "phi_deg"];
    let mut idx = [0usize; 5];
    for (k, name) in names.iter().enumerate() {
        idx[k] = cols
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| ReposeError::Table {
                line: hline,
                msg: format!("missing column `{name}` (header: {header})"),
            })?;
    }
    let mut rows = vec![];
    for (line, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(ReposeError::Table {
                line,
                msg: format!("{} fields, the header has {}", f.len(), cols.len()),
            });
        }
        let mut v = [0.0; 5];
        for k in 0..5 {
            let s = f[idx[k]];
            v[k] = s
                .parse::<Real>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| ReposeError::Table {
                    line,
                    msg: format!("`{}`: `{s}` is not a number >= 0", names[k]),
                })?;
        }
        rows.push(CalibrationRow {
            mu_s: v[0],
            mu_r: v[1],
            mu_t: v[2],
            beta: v[3],
            phi_deg: v[4],
        });
    }
    if rows.is_empty() {
        return Err(ReposeError::Table {
            line: hline,
            msg: "no rows".into(),
        });
    }
    Ok(rows)
}

/// The embedded calibration table.
pub fn study_table() -> Vec<CalibrationRow> {
    parse_table(FRICTION_CALIBRATION_CSV).expect("embedded calibration table parses")
}

/// How the slope is read off the free surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlopeFit {
    /// azimuthal sectors about the axis
    pub sectors: usize,
    /// radial bin width, m
    pub bin_width: Real,
    /// the fitted band of heights, as fractions of the sector's peak height:
    /// below `lo` is the foot, above `hi` the top cap
    pub lo: Real,
    pub hi: Real,
    /// fewest bins a sector needs for a fit
    pub min_bins: usize,
}

impl SlopeFit {
    /// Eight sectors, bins of one mean diameter, the band 25-75% of the peak.
    pub fn for_grains(mean_radius: Real) -> Self {
        SlopeFit {
            sectors: 8,
            bin_width: 2.0 * mean_radius,
            lo: 0.25,
            hi: 0.75,
            min_bins: 3,
        }
    }
}

/// A point of the free surface: the highest grain top of one radial bin of one sector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    pub sector: usize,
    /// distance from the axis, m
    pub r: Real,
    /// height above the base, m
    pub h: Real,
    /// inside the fitted band
    pub fitted: bool,
}

/// The line fitted in one sector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectorFit {
    pub sector: usize,
    pub phi_deg: Real,
    /// h = intercept - tan(phi) r, m
    pub intercept: Real,
    pub bins: usize,
    /// the fitted radial range, m
    pub r_from: Real,
    pub r_to: Real,
    /// peak height of the sector, m
    pub peak: Real,
}

/// The slope of a pile's free surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Slope {
    /// mean over the sectors that could be fitted, degrees
    pub phi_deg: Real,
    /// sample standard deviation over those sectors, degrees
    pub phi_sd_deg: Real,
    pub sectors: Vec<SectorFit>,
    pub surface: Vec<SurfacePoint>,
    /// highest point of the pile above the base, m
    pub height: Real,
}

/// Fit the free surface of a pile of grain tops `(x, y, top)` (top = z + r)
/// about the vertical axis through `center` (x, y), heights measured from
/// `base`: per sector, the highest top per radial bin, then a least-squares
/// line through the bins outwards of the peak whose heights lie in
/// [lo, hi] x the peak. Sectors with fewer than `min_bins` such bins, or a
/// rising line, are left out; the error says when none is left.
///
/// The highest top of a bin lies on the surface wherever the surface is
/// covered by grains, and each bin's point keeps its own radius, so a cone
/// is recovered without the bias of bin centres.
pub fn measure_slope(
    tops: &[[Real; 3]],
    center: [Real; 2],
    base: Real,
    fit: &SlopeFit,
) -> Result<Slope, ReposeError> {
    if fit.sectors == 0 || !(fit.bin_width > 0.0) || !(0.0 <= fit.lo && fit.lo < fit.hi) {
        return Err(ReposeError::Setup(format!(
            "bad slope fit settings {fit:?}"
        )));
    }
    let s = fit.sectors;
    // per sector: bin -> (r, h) of the highest top
    let mut bins: Vec<std::collections::BTreeMap<usize, (Real, Real)>> =
        vec![Default::default(); s];
    let mut height: Real = 0.0;
    for t in tops {
        let (dx, dy) = (t[0] - center[0], t[1] - center[1]);
        let r = (dx * dx + dy * dy).sqrt();
        let h = t[2] - base;
        height = height.max(h);
        let a = dy.atan2(dx).rem_euclid(std::f64::consts::TAU);
        let k = ((a / std::f64::consts::TAU * s as Real) as usize).min(s - 1);
        let b = (r / fit.bin_width) as usize;
        let e = bins[k].entry(b).or_insert((r, h));
        if h > e.1 {
            *e = (r, h);
        }
    }
    let mut surface = vec![];
    let mut sectors = vec![];
    for (k, sb) in bins.iter().enumerate() {
        let (peak_bin, peak) =
            sb.iter()
                .fold((0usize, Real::NEG_INFINITY), |acc, (&b, &(_, h))| {
                    if h > acc.1 {
                        (b, h)
                    } else {
                        acc
                    }
                });
        let (mut xs, mut ys) = (vec![], vec![]);
        for (&b, &(r, h)) in sb {
            let used = peak > 0.0 && b > peak_bin && h >= fit.lo * peak && h <= fit.hi * peak;
            if used {
                xs.push(r);
                ys.push(h);
            }
            surface.push(SurfacePoint {
                sector: k,
                r,
                h,
                fitted: used,
            });
        }
        if xs.len() < fit.min_bins.max(2) {
            continue;
        }
        let (slope, intercept, _) = crate::math::linear_fit(&xs, &ys);
        if !(slope < 0.0) {
            continue;
        }
        let r_from = xs.iter().cloned().fold(Real::INFINITY, Real::min);
        let r_to = xs.iter().cloned().fold(0.0, Real::max);
        sectors.push(SectorFit {
            sector: k,
            phi_deg: (-slope).atan().to_degrees(),
            intercept,
            bins: xs.len(),
            r_from,
            r_to,
            peak,
        });
    }
    if sectors.is_empty() {
        return Err(ReposeError::Measure(format!(
            "no sector has {} bins between {:.0}% and {:.0}% of its peak (pile height {:.3} m)",
            fit.min_bins.max(2),
            100.0 * fit.lo,
            100.0 * fit.hi,
            height
        )));
    }
    let n = sectors.len() as Real;
    let mean = sectors.iter().map(|f| f.phi_deg).sum::<Real>() / n;
    let sd = if sectors.len() > 1 {
        (sectors
            .iter()
            .map(|f| (f.phi_deg - mean).powi(2))
            .sum::<Real>()
            / (n - 1.0))
            .sqrt()
    } else {
        0.0
    };
    Ok(Slope {
        phi_deg: mean,
        phi_sd_deg: sd,
        sectors,
        surface,
        height,
    })
}

/// Everything a repose test needs (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReposeSetup {
    /// friction, restitution, k_n (<= 0: the 1% overlap rule, see [`ReposeSetup::k_n_rule`])
    pub grains: GrainParams,
    pub psd: PowerLaw,
    /// grain density, kg/m^3
    pub density: Real,
    /// grains in the pile (the floor comes on top)
    pub count: usize,
    pub seed: u64,
    /// m/s^2, downwards
    pub gravity: Real,
    /// settled column height over its radius
    pub aspect: Real,
    /// tube lift speed, m/s
    pub lift_speed: Real,
    pub steps_per_collision: Real,
    /// "at rest": kinetic energy (translation + rotation) per grain below
    /// this fraction of m g d of a mean grain
    pub rest_energy: Real,
    /// the longest the settling and the rest phase may each last, s
    pub max_phase_time: Real,
    pub sectors: usize,
}

impl ReposeSetup {
    /// The study's beds (physics.md section 4: power-law radii 0.5-1.5 cm,
    /// exponent -2.5, 2.8 g/cm^3, eps_n = eps_t = 0.55) with this friction;
    /// 3000 grains at 1 g in a column 3.5 times as high as wide (its radius),
    /// lifted at 0.07 m/s (see [`DEFAULT_ASPECT`] and [`DEFAULT_LIFT_SPEED`]
    /// for why).
    pub fn study(mu_s: Real, mu_r: Real, mu_t: Real, beta: Real) -> Self {
        ReposeSetup {
            grains: GrainParams {
                k_n: 0.0,
                eps_n: STUDY_EPS,
                eps_t: STUDY_EPS,
                mu_s,
                mu_r,
                mu_t,
                beta,
                cohesion_pa: 0.0,
            },
            psd: PowerLaw::STUDY,
            density: STUDY_DENSITY,
            count: 3000,
            seed: 1,
            gravity: crate::math::G_EARTH,
            aspect: DEFAULT_ASPECT,
            lift_speed: DEFAULT_LIFT_SPEED,
            steps_per_collision: 25.0,
            rest_energy: 1e-5,
            max_phase_time: 4.0,
            sectors: 8,
        }
    }

    /// Checks every setting; the error is keyed by the setting's field
    /// (a command line names its flag for it: `mu_s` is `--mu-s`).
    pub fn validate(&self) -> Result<(), FieldError> {
        let g = &self.grains;
        for (k, v) in [
            ("mu_s", g.mu_s),
            ("mu_r", g.mu_r),
            ("mu_t", g.mu_t),
            ("beta", g.beta),
        ] {
            check::non_negative(k, v)?;
        }
        for (k, v) in [("eps_n", g.eps_n), ("eps_t", g.eps_t)] {
            if !(v > 0.0 && v < 1.0) {
                return Err(FieldError::new(k, format!("must be in (0, 1) (got {v})")));
            }
        }
        check::non_negative("k_n", g.k_n).map_err(|e| FieldError {
            msg: format!("{} (0: the 1% overlap rule)", e.msg),
            ..e
        })?;
        if g.cohesion_pa != 0.0 {
            return Err(FieldError::new(
                "cohesion_pa",
                "must be 0: the repose test is for cohesionless grains".into(),
            ));
        }
        self.psd.validate()?;
        for (k, v) in [
            ("density", self.density),
            ("gravity", self.gravity),
            ("aspect", self.aspect),
            ("lift_speed", self.lift_speed),
            ("steps_per_collision", self.steps_per_collision),
            ("rest_energy", self.rest_energy),
            ("max_phase_time", self.max_phase_time),
        ] {
            check::positive(k, v)?;
        }
        if !(50..=1_000_000).contains(&self.count) {
            return Err(FieldError::new(
                "count",
                format!("must be 50 to 1e6 grains (got {})", self.count),
            ));
        }
        if self.sectors == 0 || self.sectors > 360 {
            return Err(FieldError::new(
                "sectors",
                format!("must be in 1..=360 (got {})", self.sectors),
            ));
        }
        Ok(())
    }

    /// k_n of the 1% rule: a 35 deg cone of the grains at packing 0.6 (height
    /// h) loads a mean grain at its base with F = 0.6 rho g h (2 <r>)^2, and
    /// k_n = F / (0.01 <r>). (The settled column, taller, overlaps more while
    /// it stands; the measured pile is the cone.)
    pub fn k_n_rule(&self, solid_volume: Real) -> Real {
        let r = self.psd.moment(1.0);
        let t = (35.0 as Real).to_radians().tan();
        let v = solid_volume / PILE_PACKING;
        let radius = (3.0 * v / (std::f64::consts::PI * t)).cbrt();
        let f = PILE_PACKING * self.density * self.gravity * radius * t * 4.0 * r * r;
        f / (0.01 * r)
    }
}

/// The run's stages, in order: the fill settles frictionless in the tube,
/// the tube lifts off, the pile comes to rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Settle,
    Lift,
    Rest,
}

impl Stage {
    pub const ALL: [Stage; 3] = [Stage::Settle, Stage::Lift, Stage::Rest];

    /// As progress lines and the JSON name it.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Settle => "settle",
            Stage::Lift => "lift",
            Stage::Rest => "rest",
        }
    }
}

/// Where the run is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub phase: Stage,
    /// simulated time, s
    pub time: Real,
    pub steps: u64,
    /// kinetic energy per grain over m g d of a mean grain
    pub energy: Real,
    /// the tube's bottom above the floor, m
    pub tube_bottom: Real,
    /// the fastest grain's speed, m/s, and where it is
    pub max_speed: Real,
    pub fastest_at: Vec3,
}

/// One phase of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    pub name: &'static str,
    pub steps: u64,
    /// simulated, s
    pub time: Real,
    /// wall clock, s
    pub wall_s: Real,
    /// ended at rest (settle, rest) or with the tube clear (lift); false: cut at the time limit
    pub completed: bool,
}

/// The outcome of a repose test.
#[derive(Debug, Clone, PartialEq)]
pub struct Repose {
    pub setup: ReposeSetup,
    /// the k_n used, N/m
    pub k_n: Real,
    pub dt: Real,
    pub slope: Slope,
    pub grains: usize,
    pub floor_grains: usize,
    /// grains that ran off the floor (frozen, not measured)
    pub lost: usize,
    pub column_radius: Real,
    pub column_height: Real,
    pub floor_radius: Real,
    pub steps: u64,
    /// simulated, s
    pub time: Real,
    pub wall_s: Real,
    pub phases: Vec<Phase>,
    /// the largest overlap over the smaller radius seen in the run
    pub max_overlap_fraction: Real,
    /// kinetic energy per grain over m g d of a mean grain at the end
    pub final_energy: Real,
    /// the pile's toe: the farthest fitted radius in any sector, m
    pub pile_radius: Real,
}

impl Repose {
    /// Every phase completed (at rest at the end).
    pub fn settled(&self) -> bool {
        self.phases.iter().all(|p| p.completed)
    }
}

/// The built test: particles (floor first, ids 0..floor), walls (plane, tube).
struct Built {
    particles: Particles,
    walls: Vec<Wall>,
    floor: usize,
    column_radius: Real,
    column_height: Real,
    solid_volume: Real,
    fill_top: Real,
    floor_radius: Real,
    floor_top: Real,
}

const TUBE: usize = 1;

fn build(s: &ReposeSetup) -> Result<Built, ReposeError> {
    let mut rng = Rng::new(s.seed);
    let psd = s.psd;
    let mut radii: Vec<Real> = (0..s.count).map(|_| psd.sample(&mut rng)).collect();
    // largest first: the big grains find room in the open fill, the small ones fill in
    radii.sort_by(|a, b| b.total_cmp(a));
    let v_solid: Real = radii
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
        .sum();
    let rc = (v_solid / COLUMN_PACKING / (std::f64::consts::PI * s.aspect)).cbrt();
    let (r_min, r_max) = (psd.r_min, psd.r_max);
    if rc < 4.0 * r_max {
        return Err(ReposeError::Setup(format!(
            "the column ({:.3} m radius) is narrower than 4 grains: use more grains or a lower aspect",
            rc
        )));
    }
    // floor: hexagonal layer of the largest grains on the plane z = 0
    let rf = r_max;
    let r_pile = (3.0 * v_solid
        / PILE_PACKING
        / (std::f64::consts::PI * FLOOR_PHI_MIN_DEG.to_radians().tan()))
    .cbrt();
    let floor_radius = (1.15 * r_pile).max(rc + 6.0 * rf);
    let a = 2.0 * rf * 1.01;
    let dy = a * (3.0 as Real).sqrt() / 2.0;
    let rows = (floor_radius / dy).ceil() as i64;
    let cols = (floor_radius / a).ceil() as i64 + 1;
    let mut p = Particles::with_capacity(s.count + (4 * rows * cols) as usize);
    let floor_rho = s.density;
    for j in -rows..=rows {
        for i in -cols..=cols {
            let x = i as Real * a + if j.rem_euclid(2) == 1 { 0.5 * a } else { 0.0 };
            let y = j as Real * dy;
            let rho = (x * x + y * y).sqrt();
            // keep clear of the tube wall (its gap is filled by the first grains)
            if rho > floor_radius || (rho - rc).abs() < rf + 0.2 * r_min {
                continue;
            }
            let k = p.push_sphere(Vec3::new(x, y, rf), rf, floor_rho);
            p.inv_mass[k] = 0.0;
            p.inv_inertia[k] = 0.0;
        }
    }
    let floor = p.len();
    let floor_top = 2.0 * rf;
    // fill: random sequential addition inside the tube, layer by layer
    let cell = 2.0 * r_max;
    let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> = Default::default();
    let key = |q: &Vec3| {
        (
            (q.x / cell).floor() as i64,
            (q.y / cell).floor() as i64,
            (q.z / cell).floor() as i64,
        )
    };
    let mut placed: Vec<(Vec3, Real)> = Vec::with_capacity(s.count);
    let mut z_lo = floor_top + r_max;
    let mut fill_top: Real = floor_top;
    for &r in &radii {
        let mut tries = 0;
        let pos = loop {
            let rr = rc - r - 0.1 * r_min;
            let (x, y) = loop {
                let (x, y) = (rng.range(-rr, rr), rng.range(-rr, rr));
                if x * x + y * y <= rr * rr {
                    break (x, y);
                }
            };
            let q = Vec3::new(x, y, rng.range(z_lo, z_lo + 2.0 * r_max));
            let (cx, cy, cz) = key(&q);
            let mut ok = true;
            'check: for ix in cx - 1..=cx + 1 {
                for iy in cy - 1..=cy + 1 {
                    for iz in cz - 1..=cz + 1 {
                        if let Some(v) = grid.get(&(ix, iy, iz)) {
                            for &o in v {
                                let (po, ro) = placed[o];
                                if (po - q).norm() < ro + r + 0.01 * r_min {
                                    ok = false;
                                    break 'check;
                                }
                            }
                        }
                    }
                }
            }
            if ok {
                break q;
            }
            tries += 1;
            if tries % 40 == 0 {
                z_lo += 0.25 * r_max;
            }
        };
        grid.entry(key(&pos)).or_default().push(placed.len());
        placed.push((pos, r));
        fill_top = fill_top.max(pos.z + r);
    }
    for (q, r) in placed {
        p.push_sphere(q, r, s.density);
    }
    let hl = 0.5 * (fill_top + 2.0 * r_max);
    let walls = vec![
        Wall::fixed(Shape::Plane {
            point: Vec3::zeros(),
            normal: Vec3::z(),
        }),
        // smooth, as the polished tubes of lab tests: a rough tube carries
        // most of the column's weight (Janssen) and lifts it as a plug
        Wall::fixed(Shape::Tube {
            center: Vec3::new(0.0, 0.0, hl),
            axis: Vec3::z(),
            radius: rc,
            half_length: hl,
        })
        .smooth(),
    ];
    Ok(Built {
        particles: p,
        walls,
        floor,
        column_radius: rc,
        column_height: s.aspect * rc,
        solid_volume: v_solid,
        fill_top,
        floor_radius,
        floor_top,
    })
}

/// The contact laws and the world's parameters of a test: the grains (k_n
/// by the 1% rule when not set), their law, the frictionless law the fill
/// settles with, the time step (s) and the world parameters.
struct Laws {
    grains: GrainParams,
    law: ContactLaw,
    settle_law: ContactLaw,
    dt: Real,
    params: WorldParams,
}

fn laws(setup: &ReposeSetup, b: &Built) -> Laws {
    let mut grains = setup.grains;
    if grains.k_n <= 0.0 {
        grains.k_n = setup.k_n_rule(b.solid_volume);
    }
    let law = ContactLaw::pkdgrav(&grains);
    // the fill settles frictionless (a dense column, quickly), then the
    // grains get their friction: same k_n, restitution and time step
    let settle_law = ContactLaw::pkdgrav(&GrainParams {
        mu_s: 0.0,
        mu_r: 0.0,
        mu_t: 0.0,
        beta: 0.0,
        ..grains
    });
    let (m_min, r_min) = (0..b.particles.len()).fold((Real::INFINITY, Real::INFINITY), |a, i| {
        (a.0.min(b.particles.mass[i]), a.1.min(b.particles.radius[i]))
    });
    let dt = law.time_step(m_min, r_min, setup.steps_per_collision);
    let params = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -setup.gravity),
        dt: Some(dt),
        steps_per_collision: setup.steps_per_collision,
        skin: None,
        // a safety stop only: the largest overlap is reported
        max_overlap_fraction: 0.4,
        rest: None,
    };
    Laws {
        grains,
        law,
        settle_law,
        dt,
        params,
    }
}

/// The height of the tube's bottom edge, m.
fn tube_bottom(w: &World) -> Real {
    match w.walls[TUBE].shape {
        Shape::Tube {
            center,
            half_length,
            ..
        } => center.z - half_length,
        _ => unreachable!("wall 1 is the tube"),
    }
}

/// Freeze the moving grains that ran off the floor (farther than `off` from
/// the axis, m, or fallen below z = -1 m) and mark them lost (by id; ids
/// below `floor` are the floor's).
fn freeze_runaways(w: &mut World, lost: &mut [bool], floor: usize, off: Real) {
    let p = &mut w.particles;
    for i in 0..p.len() {
        let id = p.id[i] as usize;
        if id < floor || lost[id] {
            continue;
        }
        let q = p.pos[i];
        if (q.x * q.x + q.y * q.y).sqrt() > off || q.z < -1.0 {
            lost[id] = true;
            p.vel[i] = Vec3::zeros();
            p.omega[i] = Vec3::zeros();
            p.inv_mass[i] = 0.0;
            p.inv_inertia[i] = 0.0;
        }
    }
}

/// The top of the highest moving grain, m.
fn pile_top(w: &World, lost: &[bool], floor: usize) -> Real {
    let p = &w.particles;
    (0..p.len())
        .filter(|&i| {
            let id = p.id[i] as usize;
            id >= floor && !lost[id]
        })
        .map(|i| p.pos[i].z + p.radius[i])
        .fold(0.0, Real::max)
}

/// The tops (x, y, z + r) of the grains not of the floor nor lost, m.
fn grain_tops(w: &World, lost: &[bool], floor: usize) -> Vec<[Real; 3]> {
    let p = &w.particles;
    (0..p.len())
        .filter(|&i| {
            let id = p.id[i] as usize;
            id >= floor && !lost[id]
        })
        .map(|i| [p.pos[i].x, p.pos[i].y, p.pos[i].z + p.radius[i]])
        .collect()
}

/// The fill falls at a limited speed (LIGGGHTS `nve/limit` style): a free
/// fall of half the column would hit at several m/s and overlap far beyond
/// 1%. Speeds above `v_cap` (m/s) are scaled down to it.
fn cap_speed(w: &mut World, v_cap: Real) {
    for v in w.particles.vel.iter_mut() {
        let s2 = v.norm_squared();
        if s2 > v_cap * v_cap {
            *v *= v_cap / s2.sqrt();
        }
    }
}

/// The index and speed (m/s) of the fastest grain (the first of equals).
fn fastest(w: &World) -> (usize, Real) {
    w.particles
        .vel
        .iter()
        .enumerate()
        .map(|(k, v)| (k, v.norm()))
        .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
}

/// The settled fill at rest, then friction on: a new world of the same
/// grains and walls, with the grains' own law.
fn at_rest_with_friction(
    mut w: World,
    law: ContactLaw,
    params: WorldParams,
) -> Result<World, ReposeError> {
    let mut p = std::mem::take(&mut w.particles);
    p.vel.iter_mut().for_each(|v| *v = Vec3::zeros());
    p.omega.iter_mut().for_each(|v| *v = Vec3::zeros());
    let walls = w.walls.clone();
    Ok(World::new(p, walls, law, params)?)
}

/// Run a repose test: build, settle, lift, rest, measure. `progress` is
/// called about every 0.01 s of simulated time. Uses rayon's current pool.
pub fn run(
    setup: &ReposeSetup,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Repose, ReposeError> {
    setup
        .validate()
        .map_err(|e| ReposeError::Setup(e.to_string()))?;
    let t_wall = std::time::Instant::now();
    let b = build(setup)?;
    let Laws {
        grains,
        law,
        settle_law,
        dt,
        params,
    } = laws(setup, &b);
    let floor = b.floor;
    let mut w = World::new(b.particles, b.walls, settle_law, params)?;
    let (mut steps_before, mut time_before) = (0u64, 0.0);
    let n_mov = setup.count;
    // energy scale: m g d of a mean grain, times the grains
    let r_mean = setup.psd.moment(1.0);
    let m_mean = setup.density * 4.0 / 3.0 * std::f64::consts::PI * setup.psd.moment(3.0);
    let e_ref = n_mov as Real * m_mean * setup.gravity * 2.0 * r_mean;
    let energy =
        |w: &World| (w.particles.kinetic_energy() + w.particles.rotational_energy()) / e_ref;
    let check = ((0.01 / dt).round() as u64).max(1);
    let mut lost = vec![false; w.particles.len()]; // by id
    let mut max_overlap: Real = 0.0;
    let mut phases = vec![];
    // grains beyond this distance from the axis ran off the floor, m
    let off = b.floor_radius - 2.0 * setup.psd.r_max;
    // settling speed limit: 2.5 sqrt(g d) (1 m/s at 1 g for the study's
    // grains: collisions overlap by about 5% of the smallest radius)
    let v_cap = 2.5 * (setup.gravity * 2.0 * r_mean).sqrt();
    for stage in Stage::ALL {
        let t0 = std::time::Instant::now();
        let (s0, time0) = (w.steps(), w.time());
        if stage == Stage::Lift {
            w.walls[TUBE].velocity = Vec3::new(0.0, 0.0, setup.lift_speed);
        }
        let max_time = match stage {
            Stage::Lift => {
                (b.fill_top + 4.0 * setup.psd.r_max) / setup.lift_speed + setup.max_phase_time
            }
            _ => setup.max_phase_time,
        };
        // the fill starts at rest: settled means moving first, then at rest
        let mut moved = stage != Stage::Settle;
        let completed = loop {
            for _ in 0..check {
                let r = w.step()?;
                max_overlap = max_overlap.max(r.max_overlap_fraction);
                if stage == Stage::Settle {
                    cap_speed(&mut w, v_cap);
                }
            }
            if stage != Stage::Settle {
                freeze_runaways(&mut w, &mut lost, floor, off);
            }
            let e = energy(&w);
            let tb = tube_bottom(&w);
            let (k, vmax) = fastest(&w);
            progress(&Progress {
                max_speed: vmax,
                fastest_at: w.particles.pos[k],
                phase: stage,
                time: time_before + w.time(),
                steps: steps_before + w.steps(),
                energy: e,
                tube_bottom: tb,
            });
            let elapsed = w.time() - time0;
            moved |= e > 100.0 * setup.rest_energy;
            let done = match stage {
                Stage::Lift => tb > pile_top(&w, &lost, floor) + setup.psd.r_max,
                // the frictionless fill rattles long before it is still; it
                // is stopped anyway, so nearly at rest is enough
                Stage::Settle => moved && e < 100.0 * setup.rest_energy,
                Stage::Rest => moved && elapsed >= 0.05 && e < setup.rest_energy,
            };
            if done {
                break true;
            }
            if elapsed >= max_time {
                break false;
            }
        };
        if stage == Stage::Lift {
            w.walls[TUBE].velocity = Vec3::zeros();
        }
        phases.push(Phase {
            name: stage.name(),
            steps: w.steps() - s0,
            time: w.time() - time0,
            wall_s: t0.elapsed().as_secs_f64(),
            completed,
        });
        if stage == Stage::Settle {
            steps_before += w.steps();
            time_before += w.time();
            w = at_rest_with_friction(w, law, params)?;
        }
    }
    let tops = grain_tops(&w, &lost, floor);
    let mut fit = SlopeFit::for_grains(r_mean);
    fit.sectors = setup.sectors;
    let slope = measure_slope(&tops, [0.0, 0.0], b.floor_top, &fit)?;
    let pile_radius = slope.sectors.iter().map(|f| f.r_to).fold(0.0, Real::max);
    Ok(Repose {
        setup: *setup,
        k_n: grains.k_n,
        dt,
        grains: n_mov,
        floor_grains: floor,
        lost: lost.iter().filter(|l| **l).count(),
        column_radius: b.column_radius,
        column_height: b.column_height,
        floor_radius: b.floor_radius,
        steps: steps_before + w.steps(),
        time: time_before + w.time(),
        wall_s: t_wall.elapsed().as_secs_f64(),
        phases,
        max_overlap_fraction: max_overlap,
        final_energy: energy(&w),
        pile_radius,
        slope,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each bad setting is refused under its own field (the key a command
    /// line turns into its flag); 0 for k_n (the 1% rule) is accepted.
    #[test]
    fn each_bad_setting_names_its_field() {
        let ok = ReposeSetup::study(1.0, 1.05, 1.3, 0.5);
        assert_eq!(ok.validate(), Ok(()));
        let mut zero_k = ok;
        zero_k.grains.k_n = 0.0;
        assert_eq!(zero_k.validate(), Ok(()));
        let bad: [(&str, fn(&mut ReposeSetup)); 10] = [
            ("mu_s", |s| s.grains.mu_s = -1.0),
            ("beta", |s| s.grains.beta = Real::NAN),
            ("eps_n", |s| s.grains.eps_n = 1.0),
            ("k_n", |s| s.grains.k_n = -1.0),
            ("r_min", |s| s.psd.r_min = 0.02),
            ("r_max", |s| s.psd.r_max = Real::INFINITY),
            ("r_min", |s| s.psd.r_min = 0.0),
            ("lift_speed", |s| s.lift_speed = 0.0),
            ("count", |s| s.count = 10),
            ("sectors", |s| s.sectors = 0),
        ];
        for (key, spoil) in bad {
            let mut s = ok;
            spoil(&mut s);
            assert_eq!(s.validate().unwrap_err().key, key);
        }
    }

    /// Grain tops on a cone of angle `phi` (apex height h0) with a flat cap
    /// of radius `cap`, a foot of loose grains and a far stray grain.
    fn cone(phi_deg: Real, h0: Real, cap: Real, n: usize, rng: &mut Rng) -> Vec<[Real; 3]> {
        let t = phi_deg.to_radians().tan();
        let r_toe = h0 / t;
        let mut v = vec![];
        for _ in 0..n {
            let r = r_toe * rng.uniform().sqrt();
            let a = rng.range(0.0, std::f64::consts::TAU);
            let h = h0 - t * r.max(cap);
            v.push([r * a.cos(), r * a.sin(), h]);
        }
        // a foot: a thin skirt of grains beyond the toe, and a stray far out
        for _ in 0..n / 10 {
            let r = r_toe * rng.range(1.0, 1.3);
            let a = rng.range(0.0, std::f64::consts::TAU);
            v.push([r * a.cos(), r * a.sin(), 0.01 * h0]);
        }
        v.push([3.0 * r_toe, 0.0, 0.02 * h0]);
        v
    }

    /// Points exactly on the surface: the fit is exact (rounding only), for
    /// any angle, with the cap, the foot and the stray left out.
    #[test]
    fn the_fit_recovers_a_cone_exactly() {
        let mut rng = Rng::new(3);
        for phi in [12.0, 20.0, 31.1, 38.5, 45.0] {
            let base = 0.03;
            let mut tops = cone(phi, 0.2, 0.03, 20_000, &mut rng);
            for t in &mut tops {
                t[2] += base;
            }
            let fit = SlopeFit::for_grains(0.0078);
            let s = measure_slope(&tops, [0.0, 0.0], base, &fit).unwrap();
            assert_eq!(s.sectors.len(), 8, "phi {phi}");
            assert!((s.phi_deg - phi).abs() < 1e-9, "phi {phi}: {}", s.phi_deg);
            assert!(s.phi_sd_deg < 1e-9);
            // the fitted band: only between 25% and 75% of the peak (the cap's height)
            let peak = s.sectors[0].peak;
            assert!((peak - (0.2 - 0.03 * phi.to_radians().tan())).abs() < 1e-12);
            for p in s.surface.iter().filter(|p| p.fitted) {
                assert!(p.h >= 0.25 * peak - 1e-12 && p.h <= 0.75 * peak + 1e-12);
            }
        }
    }

    /// Grains below the surface (as in a real pile, where the highest top of
    /// a bin lies up to a grain below the surface): with 50+ grains per bin,
    /// the bin maximum is within about d/50 of the surface, which over a
    /// fitted run of 0.1 h / tan(phi) moves the angle by well under 0.3 deg.
    #[test]
    fn the_fit_is_insensitive_to_grains_below_the_surface() {
        let mut rng = Rng::new(5);
        let phi: Real = 33.0;
        let d = 0.0157;
        let mut tops = cone(phi, 0.2, 0.0, 60_000, &mut rng);
        for t in &mut tops {
            t[2] -= d * rng.uniform();
        }
        let s = measure_slope(&tops, [0.0, 0.0], 0.0, &SlopeFit::for_grains(d / 2.0)).unwrap();
        assert!((s.phi_deg - phi).abs() < 0.3, "{}", s.phi_deg);
    }

    #[test]
    fn a_flat_layer_has_no_slope() {
        let mut rng = Rng::new(1);
        let tops: Vec<[Real; 3]> = (0..2000)
            .map(|_| [rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 0.01])
            .collect();
        let e = measure_slope(&tops, [0.0, 0.0], 0.0, &SlopeFit::for_grains(0.0078));
        assert!(matches!(e, Err(ReposeError::Measure(_))), "{e:?}");
    }

    #[test]
    fn the_embedded_table_is_the_study_table() {
        let t = study_table();
        assert_eq!(t.len(), 23);
        assert_eq!(
            t[10],
            CalibrationRow {
                mu_s: 1.0,
                mu_r: 1.05,
                mu_t: 1.3,
                beta: 0.3,
                phi_deg: 31.1
            }
        );
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
        if let Ok(s) = std::fs::read_to_string(dir.join("friction-calibration.csv")) {
            assert_eq!(
                s.replace("\r\n", "\n").trim(),
                FRICTION_CALIBRATION_CSV.trim()
            );
        }
    }

    #[test]
    fn bad_tables_name_line_and_column() {
        let e = parse_table("mu_s,mu_r,beta,phi_deg\n1,1,1,1\n").unwrap_err();
        assert!(e.to_string().contains("missing column `mu_t`"), "{e}");
        let bad = FRICTION_CALIBRATION_CSV.replacen("17.8", "steep", 1);
        let e = parse_table(&bad).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("phi_deg"), "{e}");
        let e = parse_table("mu_s,mu_r,mu_t,beta,phi_deg\n1,2\n").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
    }

    /// A tiny pile (500 grains of 5-6 mm, soft springs, a squat column lifted
    /// at 0.05 m/s): frictionless grains spread flat, rough ones with rolling
    /// resistance stand steep (26 and 9 deg here). The margin is wide on
    /// purpose: a pile a few grains high only ranks them.
    #[test]
    fn friction_raises_the_angle_of_a_tiny_pile() {
        let tiny = |mu_s: Real, beta: Real| {
            let mut s = ReposeSetup::study(mu_s, 1.05, 1.3, beta);
            s.psd = PowerLaw {
                r_min: 0.005,
                r_max: 0.006,
                exponent: -2.5,
            };
            s.count = 500;
            s.aspect = 1.0;
            s.grains.k_n = 2000.0;
            s.lift_speed = 0.05;
            s.steps_per_collision = 15.0;
            s.max_phase_time = 1.5;
            s.rest_energy = 1e-4;
            s.sectors = 4;
            run(&s, &mut |_| {})
        };
        let rough = tiny(1.0, 0.5).unwrap();
        let rough_phi = rough.slope.phi_deg;
        // frictionless grains may spread too flat to have a slope at all
        let smooth_phi = match tiny(0.0, 0.0) {
            Ok(r) => r.slope.phi_deg,
            Err(ReposeError::Measure(_)) => 0.0,
            Err(e) => panic!("{e}"),
        };
        eprintln!("tiny piles: rough {rough_phi:.1} deg, smooth {smooth_phi:.1} deg");
        assert!(
            rough_phi > smooth_phi + 10.0 && rough_phi > 15.0,
            "rough {rough_phi:.1} deg, smooth {smooth_phi:.1} deg"
        );
    }
}
