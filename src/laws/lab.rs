//! The lab validation of Ballouz et al. (2021) section 3.4: 2.54 cm spheres
//! dropped at 1 g into glass beads and dry sand, compared with U2003, KD2013
//! (L = D) and two DEM codes, plus the grain-size fit of eq. 10.
//!
//! The reference tables are embedded copies of `shared/data/*.csv` (a test
//! checks they match); [`LabData::parse`] accepts other copies.

use super::{final_depth, u2003_depth, Kd2013};
use crate::math::{linear_fit, mean_sd, Real, G_EARTH};

/// Embedded `lab-impacts.csv`.
pub const LAB_IMPACTS_CSV: &str = include_str!("data/lab-impacts.csv");
/// Embedded `materials.csv`.
pub const MATERIALS_CSV: &str = include_str!("data/materials.csv");
/// Radius of the lab impactors, m (2.54 cm spheres).
pub const IMPACTOR_RADIUS_M: Real = 0.0127;
/// Grain radii of the three dry-sand sources used in the grain-size fit, m:
/// experiment 0.35 mm, PKDGRAV 1 mm, GDC-I 2.5 mm.
pub const SAND_GRAIN_RADII_M: [Real; 3] = [0.35e-3, 1.0e-3, 2.5e-3];

/// Projectile density from its name, kg/m^3.
pub fn projectile_density(name: &str) -> Option<Real> {
    match name {
        "steel" => Some(7600.0),
        "aluminium" => Some(2700.0),
        "nylon" => Some(1150.0),
        _ => None,
    }
}

/// One target material (a row of materials.csv), SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub bulk_density: Real,
    pub friction_angle_deg: Real,
    pub packing_fraction: Real,
    pub grain_radius_mean: Real,
}

/// One lab impact (a row of lab-impacts.csv), depths in m.
#[derive(Debug, Clone, PartialEq)]
pub struct LabCase {
    pub case: u32,
    pub speed: Real,
    pub projectile: String,
    pub target: String,
    pub pkdgrav: Real,
    pub gdci: Real,
    pub experiment: Real,
    pub experiment_sd: Real,
}

/// Both tables.
#[derive(Debug, Clone)]
pub struct LabData {
    pub materials: Vec<Material>,
    pub cases: Vec<LabCase>,
}

/// A parse failure, naming the table, line and column.
#[derive(Debug, thiserror::Error)]
#[error("{table} line {line}: {msg}")]
pub struct LabParseError {
    pub table: String,
    pub line: usize,
    pub msg: String,
}

fn rows<'a>(
    table: &'a str,
    text: &'a str,
) -> Result<(Vec<&'a str>, Vec<(usize, Vec<&'a str>)>), LabParseError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, head) = lines.next().ok_or(LabParseError {
        table: table.into(),
        line: 1,
        msg: "empty table".into(),
    })?;
    let header: Vec<&str> = head.split(',').map(str::trim).collect();
    let mut out = vec![];
    for (i, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != header.len() {
            return Err(LabParseError {
                table: table.into(),
                line: i + 1,
                msg: format!("{} fields, header has {}", f.len(), header.len()),
            });
        }
        out.push((i + 1, f));
    }
    Ok((header, out))
}

fn col(table: &str, header: &[&str], name: &str) -> Result<usize, LabParseError> {
    header.iter().position(|h| *h == name).ok_or(LabParseError {
        table: table.into(),
        line: 1,
        msg: format!("missing column `{name}`"),
    })
}

fn num(table: &str, line: usize, name: &str, s: &str) -> Result<Real, LabParseError> {
    s.parse::<Real>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or(LabParseError {
            table: table.into(),
            line,
            msg: format!("column `{name}`: not a number: `{s}`"),
        })
}

impl LabData {
    /// The embedded reference tables.
    pub fn embedded() -> Self {
        Self::parse(LAB_IMPACTS_CSV, MATERIALS_CSV).expect("embedded lab tables parse")
    }

    /// Parse `lab-impacts.csv` and `materials.csv` text.
    pub fn parse(impacts: &str, materials: &str) -> Result<Self, LabParseError> {
        let t = "materials.csv";
        let (h, rs) = rows(t, materials)?;
        let (cm, cb, cf, cp, clo, chi) = (
            col(t, &h, "material")?,
            col(t, &h, "bulk_density_g_cm3")?,
            col(t, &h, "friction_angle_deg")?,
            col(t, &h, "packing_fraction")?,
            col(t, &h, "grain_radius_min_mm")?,
            col(t, &h, "grain_radius_max_mm")?,
        );
        let mut mats = vec![];
        for (line, f) in rs {
            mats.push(Material {
                name: f[cm].to_string(),
                bulk_density: num(t, line, "bulk_density_g_cm3", f[cb])? * 1000.0,
                friction_angle_deg: num(t, line, "friction_angle_deg", f[cf])?,
                packing_fraction: num(t, line, "packing_fraction", f[cp])?,
                grain_radius_mean: 0.5e-3
                    * (num(t, line, "grain_radius_min_mm", f[clo])?
                        + num(t, line, "grain_radius_max_mm", f[chi])?),
            });
        }
        let t = "lab-impacts.csv";
        let (h, rs) = rows(t, impacts)?;
        let c: Vec<usize> = [
            "case",
            "speed_m_s",
            "projectile",
            "target",
            "pkdgrav_depth_mm",
            "gdci_depth_mm",
            "experiment_depth_mm",
            "experiment_sd_mm",
        ]
        .iter()
        .map(|n| col(t, &h, n))
        .collect::<Result<_, _>>()?;
        let mut cases = vec![];
        for (line, f) in rs {
            let projectile = f[c[2]].to_string();
            if projectile_density(&projectile).is_none() {
                return Err(LabParseError {
                    table: t.into(),
                    line,
                    msg: format!("unknown projectile `{projectile}`"),
                });
            }
            let target = f[c[3]].to_string();
            if !mats.iter().any(|m| m.name == target) {
                return Err(LabParseError {
                    table: t.into(),
                    line,
                    msg: format!("target `{target}` not in materials.csv"),
                });
            }
            cases.push(LabCase {
                case: num(t, line, "case", f[c[0]])? as u32,
                speed: num(t, line, "speed_m_s", f[c[1]])?,
                projectile,
                target,
                pkdgrav: num(t, line, "pkdgrav_depth_mm", f[c[4]])? * 1e-3,
                gdci: num(t, line, "gdci_depth_mm", f[c[5]])? * 1e-3,
                experiment: num(t, line, "experiment_depth_mm", f[c[6]])? * 1e-3,
                experiment_sd: num(t, line, "experiment_sd_mm", f[c[7]])? * 1e-3,
            });
        }
        Ok(LabData {
            materials: mats,
            cases,
        })
    }

    /// The material of a case.
    pub fn material(&self, case: &LabCase) -> &Material {
        self.materials
            .iter()
            .find(|m| m.name == case.target)
            .expect("validated in parse")
    }

    /// Depths predicted by U2003 and KD2013 (L = D) for every case, m.
    pub fn predictions(&self) -> Vec<CasePrediction> {
        self.cases
            .iter()
            .map(|c| {
                let m = self.material(c);
                let mu = m.friction_angle_deg.to_radians().tan();
                let delta = projectile_density(&c.projectile).expect("validated");
                let a = IMPACTOR_RADIUS_M;
                let kd = Kd2013 {
                    mu,
                    rho: m.bulk_density,
                    l: 2.0 * a,
                    g: G_EARTH,
                };
                CasePrediction {
                    case: c.clone(),
                    u2003: u2003_depth(mu, delta, m.bulk_density, a, c.speed, G_EARTH),
                    kd2013: final_depth(&kd, a, delta, c.speed, G_EARTH),
                }
            })
            .collect()
    }

    /// Every comparison of data/README.md, in its order.
    pub fn comparisons(&self) -> Vec<Comparison> {
        let p = self.predictions();
        let targets = ["glass_beads", "dry_sand"];
        let mut out = vec![];
        type Pick = fn(&CasePrediction) -> Real;
        let sources: [(&str, Pick); 4] = [
            ("U2003", |p| p.u2003),
            ("KD2013 (L = D)", |p| p.kd2013),
            ("PKDGRAV", |p| p.case.pkdgrav),
            ("GDC-I", |p| p.case.gdci),
        ];
        for (name, pick) in sources {
            for t in targets {
                let f: Vec<Real> = p
                    .iter()
                    .filter(|x| x.case.target == t)
                    .map(|x| frac_diff(pick(x), x.case.experiment))
                    .collect();
                let (mean, sd) = mean_sd(&f);
                out.push(Comparison {
                    a: name.into(),
                    b: "experiment".into(),
                    subset: t.into(),
                    mean,
                    sd,
                    n: f.len(),
                });
            }
        }
        let pairs: [(&str, Pick, &str, Pick); 4] = [
            (
                "PKDGRAV",
                |p| p.case.pkdgrav,
                "KD2013 (L = D)",
                |p| p.kd2013,
            ),
            ("GDC-I", |p| p.case.gdci, "KD2013 (L = D)", |p| p.kd2013),
            ("PKDGRAV", |p| p.case.pkdgrav, "U2003", |p| p.u2003),
            ("GDC-I", |p| p.case.gdci, "U2003", |p| p.u2003),
        ];
        for (an, a, bn, b) in pairs {
            let f: Vec<Real> = p.iter().map(|x| frac_diff(a(x), b(x))).collect();
            let (mean, sd) = mean_sd(&f);
            out.push(Comparison {
                a: an.into(),
                b: bn.into(),
                subset: "all".into(),
                mean,
                sd,
                n: f.len(),
            });
        }
        out
    }

    /// The points of the grain-size fit: dry sand from the experiment and both
    /// DEM codes, each with its grain radius. Returns (r, x0, d) where x0 is
    /// the U2003 right-hand side without the 0.175 and without (r/a)^alpha.
    pub fn grain_size_points(&self) -> Vec<(Real, Real, Real)> {
        let mut pts = vec![];
        for c in self.cases.iter().filter(|c| c.target == "dry_sand") {
            let m = self.material(c);
            let mu = m.friction_angle_deg.to_radians().tan();
            let delta = projectile_density(&c.projectile).expect("validated");
            let x0 = u2003_depth(
                mu,
                delta,
                m.bulk_density,
                IMPACTOR_RADIUS_M,
                c.speed,
                G_EARTH,
            ) / super::U2003_COEFF;
            for (r, d) in SAND_GRAIN_RADII_M
                .iter()
                .zip([c.experiment, c.pkdgrav, c.gdci])
            {
                pts.push((*r, x0, d));
            }
        }
        pts
    }

    /// The study's alpha scan: for alpha = 0.01..=1.50 step 0.01, regress the
    /// depth on 0.175 (r/a)^alpha x0 (least squares with intercept) and keep
    /// the alpha of highest R^2.
    pub fn grain_size_fit(&self) -> GrainSizeFit {
        let pts = self.grain_size_points();
        let y: Vec<Real> = pts.iter().map(|p| p.2).collect();
        let mut scan = vec![];
        for i in 1..=150 {
            let alpha = i as Real / 100.0;
            let x: Vec<Real> = pts
                .iter()
                .map(|(r, x0, _)| super::U2003_COEFF * (r / IMPACTOR_RADIUS_M).powf(alpha) * x0)
                .collect();
            let (slope, intercept, r2) = linear_fit(&x, &y);
            scan.push(AlphaPoint {
                alpha,
                slope,
                intercept,
                r2,
            });
        }
        let best = *scan
            .iter()
            .max_by(|a, b| a.r2.total_cmp(&b.r2))
            .expect("non-empty scan");
        GrainSizeFit {
            best,
            scan,
            n: pts.len(),
        }
    }
}

/// Fractional difference f = |a - b| / b.
pub fn frac_diff(a: Real, b: Real) -> Real {
    (a - b).abs() / b
}

/// Law predictions for one case, m.
#[derive(Debug, Clone)]
pub struct CasePrediction {
    pub case: LabCase,
    pub u2003: Real,
    pub kd2013: Real,
}

/// Mean and population sd of the fractional difference of `a` against `b`.
#[derive(Debug, Clone)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub subset: String,
    pub mean: Real,
    pub sd: Real,
    pub n: usize,
}

/// One alpha of the scan.
#[derive(Debug, Clone, Copy)]
pub struct AlphaPoint {
    pub alpha: Real,
    pub slope: Real,
    pub intercept: Real,
    pub r2: Real,
}

/// Result of the alpha scan.
#[derive(Debug, Clone)]
pub struct GrainSizeFit {
    pub best: AlphaPoint,
    pub scan: Vec<AlphaPoint>,
    pub n: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The numbers of shared/data/README.md, each to +-0.01.
    #[test]
    fn reproduces_the_reference_statistics() {
        let c = LabData::embedded().comparisons();
        let expect = [
            ("U2003", "experiment", "glass_beads", 0.15, 0.11),
            ("U2003", "experiment", "dry_sand", 0.39, 0.17),
            ("KD2013 (L = D)", "experiment", "glass_beads", 0.16, 0.13),
            ("KD2013 (L = D)", "experiment", "dry_sand", 0.54, 0.26),
            ("PKDGRAV", "experiment", "glass_beads", 0.17, 0.12),
            ("PKDGRAV", "experiment", "dry_sand", 0.26, 0.11),
            ("GDC-I", "experiment", "glass_beads", 0.15, 0.13),
            ("GDC-I", "experiment", "dry_sand", 0.55, 0.22),
            ("PKDGRAV", "KD2013 (L = D)", "all", 0.21, 0.17),
            ("GDC-I", "KD2013 (L = D)", "all", 0.08, 0.06),
            ("PKDGRAV", "U2003", "all", 0.17, 0.09),
            ("GDC-I", "U2003", "all", 0.17, 0.12),
        ];
        assert_eq!(c.len(), expect.len());
        for (got, (a, b, s, m, sd)) in c.iter().zip(expect) {
            assert_eq!(
                (got.a.as_str(), got.b.as_str(), got.subset.as_str()),
                (a, b, s)
            );
            assert!(
                (got.mean - m).abs() <= 0.01 + 1e-12,
                "{a} vs {b} on {s}: mean {} != {m}",
                got.mean
            );
            assert!(
                (got.sd - sd).abs() <= 0.01 + 1e-12,
                "{a} vs {b} on {s}: sd {} != {sd}",
                got.sd
            );
        }
    }

    #[test]
    fn reproduces_the_alpha_scan() {
        let fit = LabData::embedded().grain_size_fit();
        assert_eq!(fit.n, 21);
        assert!(
            (fit.best.alpha - 0.26).abs() < 0.005,
            "best alpha {}",
            fit.best.alpha
        );
        assert!(
            (fit.best.slope - 1.67).abs() <= 0.01,
            "slope {}",
            fit.best.slope
        );
        assert!((fit.best.r2 - 0.984).abs() <= 0.001, "R^2 {}", fit.best.r2);
        // the scan peaks inside the range, not at an edge
        assert!(
            fit.scan.first().unwrap().r2 < fit.best.r2 && fit.scan.last().unwrap().r2 < fit.best.r2
        );
    }

    #[test]
    fn embedded_tables_match_shared_data() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
        if !dir.exists() {
            eprintln!("shared/data not beside the checkout; skipping the copy check");
            return;
        }
        let norm = |s: String| s.replace("\r\n", "\n").trim().to_string();
        let lab = std::fs::read_to_string(dir.join("lab-impacts.csv")).unwrap();
        let mat = std::fs::read_to_string(dir.join("materials.csv")).unwrap();
        assert_eq!(norm(lab), LAB_IMPACTS_CSV.trim());
        assert_eq!(norm(mat), MATERIALS_CSV.trim());
    }

    #[test]
    fn bad_tables_name_line_and_column() {
        let e = LabData::parse("case,speed_m_s\n1,2\n", MATERIALS_CSV).unwrap_err();
        assert!(e.to_string().contains("missing column `projectile`"), "{e}");
        let bad = LAB_IMPACTS_CSV.replacen("1.37", "fast", 1);
        let e = LabData::parse(&bad, MATERIALS_CSV).unwrap_err();
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("speed_m_s"),
            "{e}"
        );
    }
}
