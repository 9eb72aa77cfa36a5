//! The founding study's DEM campaigns (`twin study`): which runs make up a
//! campaign (its rows, as overrides of one base scenario) and what is made
//! of their outputs (the fits of physics.md section 5).
//!
//! Owns: the campaign grids, the row selection syntax (`1,3,5-8`), and the
//! drag fits of the packing campaign. Does not run anything: the command
//! line runs the rows through the session loop, keeps each finished run and
//! skips it next time.

use crate::math::{fit_power, linear_fit, Real};
use crate::regolith::bed::BedPreset;
use crate::regolith::repose::{study_table, CalibrationRow};
use crate::scenario::Scenario;
use serde_json::{json, Map, Value};

/// A campaign of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Campaign {
    /// the 23 rows of friction-calibration.csv on the settled bed
    Friction,
    /// porous beds across packing, grain density, friction and speed
    Packing,
    /// the cohesive bed across its grain-grain cohesive strength sigma_c
    Cohesion,
}

impl Campaign {
    pub fn name(self) -> &'static str {
        match self {
            Campaign::Friction => "friction",
            Campaign::Packing => "packing",
            Campaign::Cohesion => "cohesion",
        }
    }

    /// The scenario every row overrides, relative to the repository root.
    pub fn base_scenario(self) -> &'static str {
        match self {
            Campaign::Friction => "scenarios/study_friction_high.toml",
            Campaign::Packing => "scenarios/study_porous_p30.toml",
            Campaign::Cohesion => "scenarios/study_cohesive.toml",
        }
    }
}

/// The `[regolith]` keys that describe a bed (its file, how it is built,
/// its packing and typical grain), which `twin study --bed` takes from the
/// study scenario built on that bed; the rows' grains stay the campaign's.
pub const BED_KEYS: [&str; 5] = [
    "bed",
    "build",
    "packing_fraction",
    "grain_density_kg_m3",
    "grain_radius_m",
];

/// The campaign whose base scenario ([`Campaign::base_scenario`]) is
/// built on `preset`: its `[regolith.build]` is the preset's spec (tested).
pub fn bed_campaign(preset: BedPreset) -> Campaign {
    match preset {
        BedPreset::StudySettled => Campaign::Friction,
        BedPreset::StudyPorous => Campaign::Packing,
        BedPreset::StudyCohesive => Campaign::Cohesion,
    }
}

/// The `[regolith]` table of a scenario file, as written.
pub fn regolith_table(scenario: &std::path::Path) -> Result<toml::Table, String> {
    let name = scenario.display();
    let text = std::fs::read_to_string(scenario).map_err(|e| format!("{name}: {e}"))?;
    let mut doc: toml::Table = toml::from_str(&text).map_err(|e| format!("{name}: {e}"))?;
    match doc.remove("regolith") {
        Some(toml::Value::Table(t)) => Ok(t),
        _ => Err(format!("{name}: no [regolith] table")),
    }
}

/// The `[regolith]` bed keys ([`BED_KEYS`]) of `scenario` (a TOML file)
/// as overrides of a scenario in `base_dir`: `regolith.bed` as written
/// when both files sit in one directory, else made absolute. The bed file
/// and its `[regolith.build]` must be there (a bed without its build
/// table would be built from the base's).
pub fn bed_overrides(
    scenario: &std::path::Path,
    base_dir: &std::path::Path,
) -> Result<Vec<(String, toml::Value)>, String> {
    let name = scenario.display();
    let reg = regolith_table(scenario)?;
    let dir = scenario.parent().unwrap_or(std::path::Path::new(""));
    let same_dir = |a: &std::path::Path, b: &std::path::Path| match (
        std::fs::canonicalize(a.join(".")),
        std::fs::canonicalize(b.join(".")),
    ) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    };
    let mut out = vec![];
    for key in BED_KEYS {
        let v = match (key, reg.get(key)) {
            ("bed" | "build", None) => return Err(format!("{name}: regolith.{key}: missing")),
            (_, None) => continue,
            ("bed", Some(toml::Value::String(b))) if !same_dir(dir, base_dir) => {
                let abs = std::path::absolute(dir.join(b)).map_err(|e| format!("{name}: {e}"))?;
                toml::Value::String(abs.display().to_string())
            }
            (_, Some(v)) => v.clone(),
        };
        out.push((format!("regolith.{key}"), v));
    }
    Ok(out)
}

/// One run of a campaign: the base scenario with some keys set.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// 1-based, stable: the row's number in `--rows` and its file names
    pub id: usize,
    /// short, for progress lines and tables
    pub label: String,
    /// scenario overrides (dotted key, TOML value), in order
    pub set: Vec<(String, toml::Value)>,
    /// the inputs the tables and fits read, by name
    pub inputs: Map<String, Value>,
}

impl Row {
    /// The command that reruns this row alone (`twin run` with its `--set`).
    pub fn command(&self, base: &str) -> String {
        format!("twin run {base}{}", set_args(&self.set))
    }
}

/// ` --set KEY=VALUE` for each override, quoted for a shell.
pub fn set_args(set: &[(String, toml::Value)]) -> String {
    let mut c = String::new();
    for (k, v) in set {
        c.push_str(&format!(" --set {k}={}", shell_word(&v.to_string())));
    }
    c
}

/// `s` as one shell word: as it is when it has no character a shell
/// reads, else in single quotes (a TOML string, inline table or array of
/// a row's `--set`; a `'` in it closed, escaped and reopened).
pub fn shell_word(s: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "._+-=/:,".contains(c);
    if !s.is_empty() && s.chars().all(plain) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// A list of ids as a flag gives it (`1,3,5-8`: numbers and inclusive
/// ranges, each from 1), its syntax checked when the command line is read
/// (a clap value parser); [`Ids::within`] checks it against how many there are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ids {
    text: String,
    ranges: Vec<(usize, usize)>,
}

impl std::str::FromStr for Ids {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut ranges = vec![];
        for part in s.split(',').map(str::trim) {
            let num = |t: &str| {
                t.trim()
                    .parse::<usize>()
                    .map_err(|_| format!("`{t}` is not a number"))
            };
            let (a, b) = match part.split_once('-') {
                Some((a, b)) => (num(a)?, num(b)?),
                None => {
                    let k = num(part)?;
                    (k, k)
                }
            };
            if a == 0 || a > b {
                return Err(format!("`{part}` is not an id from 1 or a range LO-HI"));
            }
            ranges.push((a, b));
        }
        Ok(Ids {
            text: s.to_string(),
            ranges,
        })
    }
}

impl Ids {
    /// The ids, each within 1..=n (what `flag` gives, `of` saying what
    /// they number), sorted and without repeats.
    pub fn within(&self, n: usize, flag: &str, of: &str) -> Result<Vec<usize>, String> {
        let mut out = vec![];
        for &(a, b) in &self.ranges {
            if b > n {
                let part = if a == b {
                    a.to_string()
                } else {
                    format!("{a}-{b}")
                };
                return Err(format!(
                    "{flag} {}: `{part}` is outside {of} 1-{n}",
                    self.text
                ));
            }
            out.extend(a..=b);
        }
        out.sort_unstable();
        out.dedup();
        Ok(out)
    }
}

fn f(x: Real) -> toml::Value {
    toml::Value::Float(x)
}

/// The calibration row with mu_s 1 nearest to `phi` (the packing study's
/// "phi about 35 and about 19 deg", taken from the table, not invented).
fn calibration_near(table: &[CalibrationRow], phi: Real) -> CalibrationRow {
    *table
        .iter()
        .filter(|r| r.mu_s == 1.0)
        .min_by(|a, b| {
            (a.phi_deg - phi)
                .abs()
                .partial_cmp(&(b.phi_deg - phi).abs())
                .expect("finite table")
        })
        .expect("the calibration table has mu_s = 1 rows")
}

/// A campaign's row writes no grain point clouds: its bag is kept in the
/// repository (docs/study), and a study-size bed's clouds would be tens of
/// megabytes a run. (`dem.grains_hz` is not part of what makes a finished
/// row the same run: `checkpoint::comparable_json`.)
fn without_clouds(mut set: Vec<(String, toml::Value)>) -> Vec<(String, toml::Value)> {
    set.push(("dem.grains_hz".into(), f(0.0)));
    set
}

fn grain_set(set: &mut Vec<(String, toml::Value)>, c: &CalibrationRow) {
    set.push(("grains.mu_s".into(), f(c.mu_s)));
    set.push(("grains.mu_r".into(), f(c.mu_r)));
    set.push(("grains.mu_t".into(), f(c.mu_t)));
    set.push(("grains.beta".into(), f(c.beta)));
    set.push(("regolith.friction_angle_deg".into(), f(c.phi_deg)));
}

/// How far the head goes into a porous bed, m: its runs last until the
/// head, starting `start_height` above the highest grain under it, has
/// moved `start_height` and this much more at the approach speed (the
/// peak comes within the first centimetre: 2 mm after contact on the P
/// 0.30 bed at 0.1 m/s, docs/dem/study_porous_p30.json). Below the bed's
/// nominal surface, which the highest grain stands above, that is about
/// 2.5 cm.
pub const PACKING_TRAVEL_M: Real = 0.04;

/// The packing study's speeds, m/s: 0.1 to 0.5 in steps of 0.05.
pub fn packing_speeds() -> Vec<Real> {
    (0..9).map(|k| (10 + 5 * k) as Real / 100.0).collect()
}

/// The packing campaign (physics.md 4-5, the study's grid): porous beds at
/// P 0.15, 0.20, 0.30, 0.40, grain densities 2.2 and 3.0 g/cm^3, phi about
/// 35 and 19 deg, zero gravity (the base scenario's), the head at 0.1 m/s;
/// and at P 0.30 and 0.40 (2.2 g/cm^3, phi 35) the speeds 0.1-0.5 m/s.
/// The speed series come first, then the packing points at both densities
/// (what the campaign must show), then the rest of the grid. Each bed is
/// built once, from the base scenario's `[regolith.build]` at the row's P
/// and density, beside the base bed (`study-porous-p0.3.bed` gives
/// `study-porous-p0.15-rho2200.bed`), and cached.
pub fn packing_rows(base: &Scenario, base_bed: &str) -> Vec<Row> {
    let table = study_table();
    let (hi, lo) = (
        calibration_near(&table, 35.0),
        calibration_near(&table, 19.0),
    );
    let start = base.approach.start_height_m;
    let mut grid: Vec<(Real, Real, CalibrationRow, Real)> = vec![];
    for p in [0.30, 0.40] {
        for u in packing_speeds() {
            grid.push((p, 2200.0, hi, u));
        }
    }
    for p in [0.15, 0.20] {
        for rho in [2200.0, 3000.0] {
            grid.push((p, rho, hi, 0.1));
        }
    }
    for p in [0.30, 0.40] {
        grid.push((p, 3000.0, hi, 0.1));
    }
    for p in [0.15, 0.20, 0.30, 0.40] {
        for rho in [2200.0, 3000.0] {
            grid.push((p, rho, lo, 0.1));
        }
    }
    grid.iter()
        .enumerate()
        .map(|(k, &(p, rho, c, u))| {
            let bed = bed_for(base_bed, p, rho);
            let mut set = vec![
                ("regolith.packing_fraction".into(), f(p)),
                ("regolith.build.target_packing".into(), f(p)),
                ("regolith.grain_density_kg_m3".into(), f(rho)),
                ("regolith.build.grain_density_kgm3".into(), f(rho)),
                ("regolith.bed".into(), toml::Value::String(bed)),
            ];
            grain_set(&mut set, &c);
            set.push(("approach.speed_mps".into(), f(u)));
            // rounded to the microsecond so the command line reads well
            let dur = ((start + PACKING_TRAVEL_M) / u * 1e6).round() / 1e6;
            set.push(("duration_s".into(), f(dur)));
            let mut inputs = Map::new();
            inputs.insert("packing".into(), json!(p));
            inputs.insert("grain_density_kg_m3".into(), json!(rho));
            inputs.insert("phi_deg".into(), json!(c.phi_deg));
            inputs.insert("mu".into(), json!(c.phi_deg.to_radians().tan()));
            inputs.insert("speed_mps".into(), json!(u));
            inputs.insert("duration_s".into(), json!(dur));
            Row {
                id: k + 1,
                label: format!(
                    "P {p:.2} rho {:.1} phi {:.1} U {u:.2}",
                    rho / 1000.0,
                    c.phi_deg
                ),
                set: without_clouds(set),
                inputs,
            }
        })
        .collect()
}

/// The bed file of a packing row: the base bed's directory and name, its
/// `-p<P>` suffix (if any) replaced by the row's P and density.
fn bed_for(base_bed: &str, p: Real, rho: Real) -> String {
    let (dir, file) = match base_bed.rfind('/') {
        Some(i) => (&base_bed[..=i], &base_bed[i + 1..]),
        None => ("", base_bed),
    };
    let stem = file.strip_suffix(".bed").unwrap_or(file);
    let stem = match stem.rfind("-p") {
        Some(i) if stem[i + 2..].parse::<Real>().is_ok() => &stem[..i],
        _ => stem,
    };
    format!("{dir}{stem}-p{p}-rho{rho}.bed")
}

/// The friction campaign: every row of friction-calibration.csv (the
/// study's phi measured by angle of repose) as the grains of a touchdown on
/// the base scenario's bed (the settled bed, 5 s).
pub fn friction_rows() -> Vec<Row> {
    study_table()
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut set = vec![];
            grain_set(&mut set, c);
            let mut inputs = Map::new();
            inputs.insert("mu_s".into(), json!(c.mu_s));
            inputs.insert("mu_r".into(), json!(c.mu_r));
            inputs.insert("mu_t".into(), json!(c.mu_t));
            inputs.insert("beta".into(), json!(c.beta));
            inputs.insert("phi_deg".into(), json!(c.phi_deg));
            Row {
                id: k + 1,
                label: format!("mu_s {} beta {} (phi {:.1})", c.mu_s, c.beta, c.phi_deg),
                set: without_clouds(set),
                inputs,
            }
        })
        .collect()
}

/// The cohesion campaign's bulk cohesive strengths sigma_c, Pa
/// (physics.md 4, the study's values).
pub const COHESION_SIGMA_C_PA: [Real; 5] = [0.0, 25.0, 50.0, 150.0, 300.0];

/// The cohesion campaign: the base scenario (the study's cohesive bed) at
/// each sigma_c of [`COHESION_SIGMA_C_PA`]. sigma_c is the bed's
/// grain-grain cohesive strength as the study defines it (physics.md 3:
/// P N_c f_c / (4 r^2); the bulk strength is about 0.2 sigma_c), not the
/// contact law's parameter c: `sigma_c_per_c` is what `twin calibrate
/// cohesion` measures on the bed (S = sigma_c / c), so each row sets
/// `grains.cohesion_pa` = sigma_c / S, and `regolith.cohesion_pa` (the
/// site as the reduced-order model and the replay describe it) = sigma_c.
pub fn cohesion_rows(sigma_c_per_c: Real) -> Vec<Row> {
    COHESION_SIGMA_C_PA
        .iter()
        .enumerate()
        .map(|(k, &sigma)| {
            let c = sigma / sigma_c_per_c;
            let set = vec![
                ("grains.cohesion_pa".into(), f(c)),
                ("regolith.cohesion_pa".into(), f(sigma)),
            ];
            let mut inputs = Map::new();
            inputs.insert("sigma_c_pa".into(), json!(sigma));
            inputs.insert("cohesion_pa".into(), json!(c));
            inputs.insert("sigma_c_per_cohesion_pa".into(), json!(sigma_c_per_c));
            Row {
                id: k + 1,
                label: format!("sigma_c {sigma} Pa (c {c:.1} Pa)"),
                set: without_clouds(set),
                inputs,
            }
        })
        .collect()
}

/// One finished cohesion run, as the table and figure read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CohesionPoint {
    pub id: usize,
    pub sigma_c_pa: Real,
    pub max_compression_m: Real,
    pub spring_engaged_s: Real,
    pub max_depth_m: Real,
    pub peak_force_n: Real,
}

/// One finished packing run, as the fits read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragPoint {
    pub packing: Real,
    pub grain_density: Real,
    /// tan(phi)
    pub mu: Real,
    pub speed: Real,
    pub peak_force: Real,
}

impl DragPoint {
    /// From a row's `inputs` and its run's peak force.
    pub fn from_inputs(inputs: &Map<String, Value>, peak_force: Real) -> Option<Self> {
        let g = |k: &str| inputs.get(k).and_then(Value::as_f64);
        Some(DragPoint {
            packing: g("packing")?,
            grain_density: g("grain_density_kg_m3")?,
            mu: g("mu")?,
            speed: g("speed_mps")?,
            peak_force,
        })
    }
}

/// A law fitted to a set of runs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fit {
    /// what was fitted, in words and symbols
    pub law: String,
    /// which runs (e.g. "P 0.30 speed series", "all runs")
    pub over: String,
    pub runs: usize,
    /// the law's constants by name
    pub constants: Map<String, Value>,
    /// coefficient of determination of the fitted quantity
    pub r2: Real,
}

/// r^2 of predictions `p` against data `y` (1 - SS_res / SS_tot).
fn r2_of(y: &[Real], p: &[Real]) -> Real {
    let m = y.iter().sum::<Real>() / y.len() as Real;
    let ss_tot: Real = y.iter().map(|v| (v - m).powi(2)).sum();
    let ss_res: Real = y.iter().zip(p).map(|(a, b)| (a - b).powi(2)).sum();
    if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else {
        1.0
    }
}

/// The packing campaign's fits (physics.md 5, law 4, in zero gravity: no
/// depth term). Over all runs: F = K mu P rho_g A U^n with K and n free (a
/// line in log-log of F / (mu P rho_g A) against U), and with n = 4/3 (K
/// the geometric mean, r^2 of log F). Per speed series (one P, density
/// and phi): F = c U^n, and the two laws with an intercept, F = F0 + c U^2
/// and F = F0 + c U^(4/3) (the study: the U^2 fit needs a non-zero F0).
/// `area` is the head's contact area A, m^2. Series and fits need at
/// least three runs.
pub fn drag_fits(points: &[DragPoint], area: Real) -> Vec<Fit> {
    let mut fits = vec![];
    let norm = |p: &DragPoint| p.peak_force / (p.mu * p.packing * p.grain_density * area);
    let ok: Vec<&DragPoint> = points.iter().filter(|p| p.peak_force > 0.0).collect();
    if ok.len() >= 3 {
        let u: Vec<Real> = ok.iter().map(|p| p.speed).collect();
        let y: Vec<Real> = ok.iter().map(|p| norm(p)).collect();
        if let Some((n, k, r2)) = fit_power(&u, &y) {
            let mut c = Map::new();
            c.insert("K".into(), json!(k));
            c.insert("exponent".into(), json!(n));
            fits.push(Fit {
                law: "F = K mu P rho_g A U^n (law 4, K and n fitted; r2 of ln F/(mu P rho_g A))"
                    .into(),
                over: "all runs".into(),
                runs: ok.len(),
                constants: c,
                r2,
            });
        }
        // n = 4/3: ln K = mean(ln y - 4/3 ln U); r^2 on ln F
        let lnk = ok
            .iter()
            .map(|p| norm(p).ln() - 4.0 / 3.0 * p.speed.ln())
            .sum::<Real>()
            / ok.len() as Real;
        let k = lnk.exp();
        let lnf: Vec<Real> = ok.iter().map(|p| p.peak_force.ln()).collect();
        let pred: Vec<Real> = ok
            .iter()
            .map(|p| (k * p.mu * p.packing * p.grain_density * area * p.speed.powf(4.0 / 3.0)).ln())
            .collect();
        let mut c = Map::new();
        c.insert("K".into(), json!(k));
        c.insert("exponent".into(), json!(4.0 / 3.0));
        c.insert("study_K".into(), json!(crate::laws::TAGSAM_DRAG_COEFF));
        fits.push(Fit {
            law: "F = K mu P rho_g A U^(4/3) (law 4, K fitted; r2 of ln F)".into(),
            over: "all runs".into(),
            runs: ok.len(),
            constants: c,
            r2: r2_of(&lnf, &pred),
        });
    }
    // speed series: runs that share P, density and mu
    let mut keys: Vec<(Real, Real, Real)> = vec![];
    for p in &ok {
        let k = (p.packing, p.grain_density, p.mu);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (pk, rho, mu) in keys {
        let s: Vec<&&DragPoint> = ok
            .iter()
            .filter(|p| (p.packing, p.grain_density, p.mu) == (pk, rho, mu))
            .collect();
        let u: Vec<Real> = s.iter().map(|p| p.speed).collect();
        let mut distinct = u.clone();
        distinct.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
        distinct.dedup();
        if distinct.len() < 3 {
            continue;
        }
        let y: Vec<Real> = s.iter().map(|p| p.peak_force).collect();
        let over = format!(
            "P {pk:.2}, rho_g {rho:.0} kg/m^3, phi {:.1} deg: speed series",
            mu.atan().to_degrees()
        );
        if let Some((n, c, r2)) = fit_power(&u, &y) {
            let mut m = Map::new();
            m.insert("c".into(), json!(c));
            m.insert("exponent".into(), json!(n));
            fits.push(Fit {
                law: "F = c U^n (r2 of ln F)".into(),
                over: over.clone(),
                runs: s.len(),
                constants: m,
                r2,
            });
        }
        for (name, e) in [("U^2", 2.0), ("U^(4/3)", 4.0 / 3.0)] {
            let x: Vec<Real> = u.iter().map(|v| v.powf(e)).collect();
            let (c, f0, r2) = linear_fit(&x, &y);
            let mut m = Map::new();
            m.insert("F0_n".into(), json!(f0));
            m.insert("c".into(), json!(c));
            m.insert(
                "F0_over_F_at_0.1".into(),
                json!(f0 / (f0 + c * 0.1f64.powf(e))),
            );
            fits.push(Fit {
                law: format!("F = F0 + c {name}"),
                over: over.clone(),
                runs: s.len(),
                constants: m,
                r2,
            });
        }
    }
    fits
}

/// One finished friction run, as the fits and figures read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionPoint {
    pub id: usize,
    /// the table's phi (the study's angle of repose), deg
    pub phi_deg: Real,
    pub mu_s: Real,
    pub beta: Real,
    pub peak_force: Real,
    /// when the peak force came, s after first contact
    pub peak_after_contact_s: Option<Real>,
    pub depth_at_1s: Option<Real>,
    /// the angle of repose the twin measured for the row's grains (mean,
    /// sd over the pile's sectors), deg
    pub repose: Option<(Real, Real)>,
}

impl FrictionPoint {
    /// Whether the peak force came more than [`FRICTION_LATE_PEAK_S`]
    /// after first contact (not known: no).
    pub fn late_peak(&self) -> bool {
        self.peak_after_contact_s
            .is_some_and(|t| t > FRICTION_LATE_PEAK_S)
    }
}

/// The friction figure marks a peak force that came later than this after
/// first contact, s: the head still ploughing deep in the bed (the study's
/// depth is read at 1 s after contact too).
pub const FRICTION_LATE_PEAK_S: Real = 1.0;

/// The smallest phi of the friction fit: above it the spring triggers and
/// the peak force grows like a power of phi (physics.md, regimes: "peak
/// force grows like phi^(3/2) once the spring threshold is exceeded", for
/// phi >= ~28 deg).
pub const FRICTION_FIT_MIN_PHI_DEG: Real = 28.0;

/// The least spread in phi of the runs a friction fit is made over: the
/// exponent k is a slope in ln phi, so a scatter e in the peak force (about
/// 3% on `dem_quick`'s ensemble) puts an error of about e phi / span on k:
/// 0.25 over 4 deg at phi 34, 2 over 0.5 deg (rows 7, 12 and 21 gave k =
/// -0.83, R^2 0.43).
pub const FRICTION_FIT_MIN_SPAN_DEG: Real = 4.0;

/// F_peak = a phi^k over the runs with phi >= [`FRICTION_FIT_MIN_PHI_DEG`]
/// (phi in degrees); needs three runs spread over at least
/// [`FRICTION_FIT_MIN_SPAN_DEG`]; else why not (none above the least phi:
/// `None`).
pub fn friction_fit(points: &[FrictionPoint]) -> Option<Result<Fit, String>> {
    let sel: Vec<&FrictionPoint> = points
        .iter()
        .filter(|p| p.phi_deg >= FRICTION_FIT_MIN_PHI_DEG && p.peak_force > 0.0)
        .collect();
    if sel.is_empty() {
        return None;
    }
    let x: Vec<Real> = sel.iter().map(|p| p.phi_deg).collect();
    let span =
        x.iter().cloned().fold(Real::MIN, Real::max) - x.iter().cloned().fold(Real::MAX, Real::min);
    if sel.len() < 3 || span < FRICTION_FIT_MIN_SPAN_DEG {
        return Some(Err(format!(
            "no fit of F_peak = a phi^k yet: {} rows at phi >= {FRICTION_FIT_MIN_PHI_DEG} deg \
             spanning {span:.1} deg; it needs 3 spanning {FRICTION_FIT_MIN_SPAN_DEG} deg or more",
            sel.len()
        )));
    }
    let y: Vec<Real> = sel.iter().map(|p| p.peak_force).collect();
    let Some((k, a, r2)) = fit_power(&x, &y) else {
        return Some(Err(
            "no fit of F_peak = a phi^k: the least-squares fit failed".into(),
        ));
    };
    let mut c = Map::new();
    c.insert("a".into(), json!(a));
    c.insert("k".into(), json!(k));
    c.insert("study_k".into(), json!(1.5));
    Some(Ok(Fit {
        law: "F_peak = a phi^k (phi in deg; r2 of ln F)".into(),
        over: format!("phi >= {FRICTION_FIT_MIN_PHI_DEG} deg"),
        runs: sel.len(),
        constants: c,
        r2,
    }))
}

/// Pairs of runs whose phi differ by at most `tol` deg while their grain
/// friction (mu_s, beta) differs: does phi alone decide the outcome?
pub fn same_phi_pairs(points: &[FrictionPoint], tol: Real) -> Vec<(FrictionPoint, FrictionPoint)> {
    let mut out = vec![];
    for (k, a) in points.iter().enumerate() {
        for b in &points[k + 1..] {
            if (a.phi_deg - b.phi_deg).abs() <= tol && (a.mu_s, a.beta) != (b.mu_s, b.beta) {
                out.push((*a, *b));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bed_overrides_keep_or_absolutise_the_bed_path_and_need_its_build() {
        let d = tempfile::tempdir().unwrap();
        let scen = d.path().join("scen");
        std::fs::create_dir(&scen).unwrap();
        let f = scen.join("s.toml");
        std::fs::write(
            &f,
            "[regolith]\nbed = \"../beds/b.bed\"\npacking_fraction = 0.6\n[regolith.build]\nkind = \"settled\"\n",
        )
        .unwrap();
        let bed = |base_dir: &std::path::Path| {
            let o = bed_overrides(&f, base_dir).unwrap();
            let keys: Vec<&str> = o.iter().map(|k| k.0.as_str()).collect();
            assert_eq!(
                keys,
                [
                    "regolith.bed",
                    "regolith.build",
                    "regolith.packing_fraction"
                ]
            );
            o[0].1.as_str().unwrap().to_string()
        };
        // the same directory, however it is spelled: as written
        assert_eq!(bed(&scen), "../beds/b.bed");
        assert_eq!(bed(&scen.join("..").join("scen")), "../beds/b.bed");
        // another: absolute, the same file
        let other = bed(d.path());
        assert!(std::path::Path::new(&other).is_absolute(), "{other}");
        assert_eq!(
            std::path::Path::new(&other),
            std::path::absolute(scen.join("../beds/b.bed")).unwrap()
        );
        std::fs::write(&f, "[regolith]\nbed = \"b.bed\"\n").unwrap();
        let e = bed_overrides(&f, &scen).unwrap_err();
        assert!(e.contains("regolith.build: missing"), "{e}");
    }

    #[test]
    fn shell_words_come_back_as_they_were() {
        for s in [
            "0.5",
            "\"../beds/x.bed\"",
            "{ a = 1 }",
            "it's",
            "[1.6, 1.6]",
            "",
        ] {
            let w = shell_word(s);
            let o = std::process::Command::new("sh")
                .arg("-c")
                .arg(format!("printf '%s' {w}"))
                .output()
                .unwrap();
            assert_eq!(String::from_utf8(o.stdout).unwrap(), s, "{w}");
        }
        assert_eq!(shell_word("0.5"), "0.5");
    }

    #[test]
    fn rows_parse_lists_and_ranges() {
        let rows = |s: &str, n: usize| {
            s.parse::<Ids>()
                .and_then(|ids| ids.within(n, "--rows", "the campaign's rows"))
        };
        assert_eq!(rows("1,3,5-7", 10).unwrap(), vec![1, 3, 5, 6, 7]);
        assert_eq!(rows("2, 2,1", 3).unwrap(), vec![1, 2]);
        assert!(rows("0", 3)
            .unwrap_err()
            .contains("`0` is not an id from 1"));
        assert_eq!(
            rows("5", 3).unwrap_err(),
            "--rows 5: `5` is outside the campaign's rows 1-3"
        );
        assert!(rows("2-4", 3).unwrap_err().contains("`2-4` is outside"));
        assert!(rows("3-1", 3).is_err());
        assert!(rows("x", 3).unwrap_err().contains("`x`"));
    }

    #[test]
    fn drag_fits_recover_law_4() {
        // F = 5.2 mu P rho A U^(4/3) exactly: the free fit gives K = 5.2,
        // n = 4/3; the U^(4/3) series fit has no intercept, the U^2 one has
        let area = 0.13;
        let mut pts = vec![];
        for (p, rho, phi) in [
            (0.3, 2200.0, 35.2f64),
            (0.4, 2200.0, 35.2),
            (0.15, 3000.0, 18.8),
        ] {
            let mu = phi.to_radians().tan();
            let us: &[Real] = if p == 0.15 {
                &[0.1]
            } else {
                &[0.1, 0.2, 0.3, 0.5]
            };
            for &u in us {
                let f = 5.2 * mu * p * rho * area * u.powf(4.0 / 3.0);
                pts.push(DragPoint {
                    packing: p,
                    grain_density: rho,
                    mu,
                    speed: u,
                    peak_force: f,
                });
            }
        }
        let fits = drag_fits(&pts, area);
        let free = &fits[0];
        assert!((free.constants["K"].as_f64().unwrap() - 5.2).abs() < 1e-9);
        assert!((free.constants["exponent"].as_f64().unwrap() - 4.0 / 3.0).abs() < 1e-12);
        assert!((fits[1].constants["K"].as_f64().unwrap() - 5.2).abs() < 1e-9);
        assert!((fits[1].r2 - 1.0).abs() < 1e-12);
        // two series of four speeds (the P 0.15 point is no series)
        let series: Vec<&Fit> = fits.iter().filter(|f| f.over.contains("series")).collect();
        assert_eq!(series.len(), 6);
        let u43 = series
            .iter()
            .find(|f| f.law == "F = F0 + c U^(4/3)")
            .unwrap();
        let u2 = series.iter().find(|f| f.law == "F = F0 + c U^2").unwrap();
        assert!(u43.constants["F0_n"].as_f64().unwrap().abs() < 1e-9);
        assert!(u2.constants["F0_n"].as_f64().unwrap() > 0.5);
    }

    #[test]
    fn packing_grid_is_the_studys() {
        let base = Scenario::default_embedded();
        let rows = packing_rows(&base, "../beds/study-porous-p0.3.bed");
        // 2 speed series of 9, 4 + 2 more at phi 35, 8 at phi 19
        assert_eq!(rows.len(), 32);
        let ids: Vec<usize> = rows.iter().map(|r| r.id).collect();
        assert_eq!(ids, (1..=32).collect::<Vec<_>>());
        let phis: Vec<Real> = rows
            .iter()
            .map(|r| r.inputs["phi_deg"].as_f64().unwrap())
            .collect();
        assert!(phis.iter().all(|p| *p == 35.2 || *p == 18.8));
        // every (P, rho, phi) of the grid at 0.1 m/s once
        let mut at01: Vec<String> = rows
            .iter()
            .filter(|r| r.inputs["speed_mps"].as_f64() == Some(0.1))
            .map(|r| r.label.clone())
            .collect();
        at01.sort();
        at01.dedup();
        assert_eq!(at01.len(), 16);
        // the duration takes the head 4 cm past the first grain at every speed
        for r in &rows {
            let u = r.inputs["speed_mps"].as_f64().unwrap();
            let d = r.inputs["duration_s"].as_f64().unwrap();
            assert!((d * u - base.approach.start_height_m - PACKING_TRAVEL_M).abs() < 1e-6);
        }
        assert!(rows[0]
            .command("scenarios/study_porous_p30.toml")
            .contains("--set regolith.bed='\"../beds/study-porous-p0.3-rho2200.bed\"'"));
    }

    #[test]
    fn packing_beds_sit_beside_the_base_bed() {
        assert_eq!(
            bed_for("../beds/study-porous-p0.3.bed", 0.15, 2200.0),
            "../beds/study-porous-p0.15-rho2200.bed"
        );
        assert_eq!(bed_for("small.bed", 0.4, 3000.0), "small-p0.4-rho3000.bed");
        assert_eq!(
            bed_for("a/b-pore.bed", 0.2, 2200.0),
            "a/b-pore-p0.2-rho2200.bed"
        );
    }

    #[test]
    fn friction_fit_and_pairs() {
        // F = 2 phi^1.5 above 28 deg, flat below: the fit sees only the top
        let pts: Vec<FrictionPoint> = friction_rows()
            .iter()
            .map(|r| {
                let phi = r.inputs["phi_deg"].as_f64().unwrap();
                FrictionPoint {
                    id: r.id,
                    phi_deg: phi,
                    mu_s: r.inputs["mu_s"].as_f64().unwrap(),
                    beta: r.inputs["beta"].as_f64().unwrap(),
                    peak_force: if phi >= 28.0 {
                        2.0 * phi.powf(1.5)
                    } else {
                        20.0
                    },
                    peak_after_contact_s: None,
                    depth_at_1s: None,
                    repose: None,
                }
            })
            .collect();
        let f = friction_fit(&pts).unwrap().unwrap();
        // row 9's peak came 4.18 s after contact, row 10's 0.63 s
        let at = |t| FrictionPoint {
            peak_after_contact_s: t,
            ..pts[0]
        };
        assert!(at(Some(4.18)).late_peak());
        assert!(!at(Some(0.63)).late_peak() && !at(None).late_peak());
        assert!((f.constants["k"].as_f64().unwrap() - 1.5).abs() < 1e-12);
        assert!((f.constants["a"].as_f64().unwrap() - 2.0).abs() < 1e-9);
        assert_eq!(f.runs, pts.iter().filter(|p| p.phi_deg >= 28.0).count());
        // three rows within 0.5 deg (7, 12, 21): no fit, however exact
        let close: Vec<FrictionPoint> = pts
            .iter()
            .filter(|p| [7, 12, 21].contains(&p.id))
            .copied()
            .collect();
        assert_eq!(close.len(), 3);
        let why = friction_fit(&close).unwrap().unwrap_err();
        assert!(
            why.contains("3 rows") && why.contains("spanning 0.5 deg"),
            "{why}"
        );
        // and with row 15 (38.5 deg) they span 4.6 deg: fitted
        let four: Vec<FrictionPoint> = pts
            .iter()
            .filter(|p| [7, 12, 15, 21].contains(&p.id))
            .copied()
            .collect();
        let k = friction_fit(&four).unwrap().unwrap().constants["k"]
            .as_f64()
            .unwrap();
        assert!((k - 1.5).abs() < 1e-9);
        // below 28 deg only: nothing to say
        let low: Vec<FrictionPoint> = pts.iter().filter(|p| p.phi_deg < 28.0).copied().collect();
        assert!(friction_fit(&low).is_none());
        // the table has 25.2 twice (mu_s 1 and 1.31 at beta 0.1) and 34.4 twice
        let pairs = same_phi_pairs(&pts, 0.0);
        let phis: Vec<Real> = pairs.iter().map(|(a, _)| a.phi_deg).collect();
        assert_eq!(phis, vec![25.2, 34.4]);
    }

    #[test]
    fn cohesion_rows_set_the_contact_cohesion_for_each_sigma_c() {
        let rows = cohesion_rows(0.2);
        assert_eq!(rows.len(), 5);
        let sigma: Vec<Real> = rows
            .iter()
            .map(|r| r.inputs["sigma_c_pa"].as_f64().unwrap())
            .collect();
        assert_eq!(sigma, [0.0, 25.0, 50.0, 150.0, 300.0]);
        // c = sigma_c / S, and the site's sigma_c beside it
        let r = &rows[3];
        assert_eq!(r.id, 4);
        assert_eq!(r.set[0], ("grains.cohesion_pa".into(), f(150.0 / 0.2)));
        assert_eq!(r.set[1], ("regolith.cohesion_pa".into(), f(150.0)));
        assert_eq!(r.label, "sigma_c 150 Pa (c 750.0 Pa)");
        assert_eq!(rows[0].set[0].1, f(0.0));
        assert!(
            r.command("scenarios/study_cohesive.toml")
                .ends_with(
                    "--set grains.cohesion_pa=750.0 --set regolith.cohesion_pa=150.0 --set dem.grains_hz=0.0"
                ),
            "{}",
            r.command("b")
        );
    }

    #[test]
    fn friction_rows_are_the_calibration_table() {
        let rows = friction_rows();
        assert_eq!(rows.len(), 23);
        assert_eq!(rows[0].inputs["phi_deg"].as_f64(), Some(17.8));
        assert_eq!(rows[22].inputs["beta"].as_f64(), Some(0.7));
    }
}
